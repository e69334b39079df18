#pragma once
/// `ecove cluster`: a whole cluster of one config in one process (the embedded default).
/// `ecove node`: one node of a config in this process, over CAF's middleman.

#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "actors/modes.hpp"
#include "app/camera_options.hpp"

namespace ecove::app {

/// Command-line settings that override the config file's.
struct config_overrides {
  std::string config, mesh, out;
  std::optional<actors::render_mode> mode;
  std::optional<actors::mask_mode> masks;
  std::optional<actors::token_mode> token;
  std::optional<actors::owner_mode> owners;
  std::optional<actors::cull_mode> cull;
  std::optional<actors::lod_mode> lod;
  std::optional<double> lod_error;
  camera_overrides camera_view; ///< render.yaw, pitch, distance, fov, up
  std::optional<unsigned> agents;
  std::optional<std::uint64_t> frames;
  std::optional<int> width, height;
  bool no_png = false, no_reference = false, no_scissor = false;
  std::optional<std::string> serve, view_token;
  std::optional<actors::camera_mode> camera;
  std::optional<actors::image_format> image;
  std::optional<int> jpeg_quality;
  void add_to(CLI::App& cmd, bool with_agents);
};

class cluster_command {
public:
  explicit cluster_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  int run() const;

private:
  CLI::App* cmd_;
  config_overrides o_;
};

class node_command {
public:
  explicit node_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  int run() const;

private:
  CLI::App* cmd_;
  config_overrides o_;
  std::string id_, join_, listen_, key_;
  bool list_ = false, list_nodes_ = false, list_standbys_ = false, list_compositor_ = false, key_path_ = false;
};

} // namespace ecove::app
