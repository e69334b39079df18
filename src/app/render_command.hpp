#pragma once
/// `ecove render`: every role in one process (data server, P agents, compositor), jigsaw or
/// classical sort-last, PNG frames, accuracy against the single-node reference, timings.

#include <string>

#include <CLI/CLI.hpp>

#include "actors/cluster_config.hpp"
#include "actors/modes.hpp"
#include "app/camera_options.hpp"
#include "geometry/build_clusters.hpp"
#include "geometry/complement_mask.hpp"

namespace ecove::app {

/// --index-order: triangles as the mesh gives them, or in meshoptimizer's vertex-cache order.
enum class index_order { none, cache };
/// --depth-cull.
enum class on_off { off, on };

} // namespace ecove::app

template <> struct ecove::enum_table<ecove::app::index_order> {
  static constexpr std::string_view what = "index order";
  static constexpr enum_names_of<app::index_order, 2> names{{{app::index_order::none, "none"}, {app::index_order::cache, "cache"}}};
};
template <> struct ecove::enum_table<ecove::app::on_off> {
  static constexpr std::string_view what = "switch";
  static constexpr enum_names_of<app::on_off, 2> names{{{app::on_off::off, "off"}, {app::on_off::on, "on"}}};
};

namespace ecove::app {

class render_command {
public:
  explicit render_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  int run() const;

private:
  /// The cluster's built-in defaults (config/defaults.toml) are this command's too.
  static inline const actors::cluster_config defaults_{};
  CLI::App* cmd_;
  std::string input_, mesh_, out_, schema_ = defaults_.schema;
  actors::render_mode mode_ = defaults_.mode;
  actors::mask_mode masks_ = defaults_.masks;
  actors::split_mode split_ = defaults_.split;
  actors::owner_mode owners_ = defaults_.owners;
  actors::cull_mode cull_ = defaults_.cull;
  geometry::mask_simplifier simplifier_ = defaults_.mask_simplifier;
  index_order index_order_ = index_order::none;
  geometry::cluster_builder cluster_builder_ = defaults_.clusters;
  on_off depth_cull_ = defaults_.depth_cull ? on_off::on : on_off::off;
  on_off occlusion_ = defaults_.occlusion ? on_off::on : on_off::off;
  actors::lod_mode lod_ = defaults_.lod;
  double lod_error_ = defaults_.lod_error;
  unsigned agents_ = 4, frames_ = unsigned(defaults_.frames);
  int width_ = defaults_.width, height_ = defaults_.height;
  double mask_tolerance_ = defaults_.mask_tolerance, mask_budget_ = defaults_.mask_budget, mask_error_ = defaults_.mask_error;
  std::uint64_t mask_exact_faces_ = defaults_.mask_exact_faces;
  camera_overrides camera_;
  bool no_png_ = false, no_reference_ = false, no_scissor_ = false, no_clusters_ = false, visibility_ = false;
  unsigned cluster_triangles_ = 512;
};

} // namespace ecove::app
