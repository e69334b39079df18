#pragma once
/// `ecove render`: every role in one process (data server, P agents, compositor), jigsaw or
/// classical sort-last, PNG frames, accuracy against the single-node reference, timings.

#include <string>

#include <CLI/CLI.hpp>

#include "actors/modes.hpp"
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
  CLI::App* cmd_;
  std::string input_, mesh_, out_, schema_ = "gaea-3";
  actors::render_mode mode_ = actors::render_mode::jigsaw;
  actors::mask_mode masks_ = actors::mask_mode::complement;
  actors::split_mode split_ = actors::split_mode::random;
  actors::owner_mode owners_ = actors::owner_mode::camp;
  actors::cull_mode cull_ = actors::cull_mode::automatic;
  geometry::mask_simplifier simplifier_ = geometry::mask_simplifier::meshopt;
  index_order index_order_ = index_order::none;
  geometry::cluster_builder cluster_builder_ = geometry::cluster_builder::grid;
  on_off depth_cull_ = on_off::off;
  on_off occlusion_ = on_off::on;
  actors::lod_mode lod_ = actors::lod_mode::automatic;
  double lod_error_ = 0.25; ///< render.lod_error's default (cluster_config.hpp)
  unsigned agents_ = 4, frames_ = 8;
  int width_ = 1024, height_ = 768;
  double mask_tolerance_ = 0.005, mask_budget_ = 0.15, mask_error_ = 0.01, pitch_ = 15.0;
  bool no_png_ = false, no_reference_ = false, no_scissor_ = false, no_clusters_ = false, visibility_ = false;
  unsigned cluster_triangles_ = 512;
};

} // namespace ecove::app
