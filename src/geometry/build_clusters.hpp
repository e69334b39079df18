#pragma once
/// Triangles regrouped into clusters that a view can skip whole (issue 12): each cluster has a
/// bounding sphere (frustum and coarse depth tests) and a normal cone (back-face test).

#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/enum_names.hpp"

namespace ecove::geometry {

struct cluster {
  std::uint32_t first = 0, count = 0; ///< triangles [first, first + count) of clustered_triangles
  glm::vec3 center{0.0f};             ///< bounding sphere, same frame as the positions given
  float radius = 0.0f;
  /// Normal cone (meshopt_computeMeshletBounds): seen from an eye E, every triangle of the
  /// cluster faces away when dot(normalize(apex - E), axis) >= cutoff. cutoff 1: never.
  glm::vec3 apex{0.0f}, axis{0.0f, 0.0f, 1.0f};
  float cutoff = 1.0f;
  /// Axis-aligned box of the cluster's vertices (tighter than the sphere for a flat patch: the
  /// occlusion test's); lo > hi when unknown (then the sphere is used).
  glm::vec3 lo{std::numeric_limits<float>::infinity()}, hi{-std::numeric_limits<float>::infinity()};
  bool has_box() const { return lo.x <= hi.x; }
  /// Slab holding every vertex: slab_lo <= dot(slab_normal, p) <= slab_hi, slab_normal the unit
  /// area-weighted normal (thin for a flat patch: the occlusion test's depth bound per pixel).
  /// slab_lo > slab_hi when unknown.
  glm::vec3 slab_normal{0.0f};
  float slab_lo = 1.0f, slab_hi = -1.0f;
  bool has_slab() const { return slab_lo <= slab_hi; }
};

struct clustered_triangles {
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< every input triangle once (winding kept), cluster by cluster
  std::vector<cluster> clusters;
};

/// How triangles are grouped. meshlets: meshoptimizer's builder (connected, compact, cone
/// aware; about 0.7 M triangles a second on one core here). grid: triangles binned by a cell of
/// a uniform grid and one of 64 directions of their normal, then packed in list order to the
/// limits (O(n), a few per cent of the meshlet builder's time; see docs/large_meshes.md).
enum class cluster_builder { meshlets, grid };

struct cluster_options {
  cluster_builder builder = cluster_builder::grid;
  std::size_t max_vertices = 255; ///< per cluster, 3..255 (clamped to meshoptimizer's limits)
  std::size_t max_triangles = 512; ///< per cluster, 4..512, rounded down to a multiple of 4
  float cone_weight = 0.5f;       ///< 0: compact spheres only; toward 1: tighter normal cones
  bool optimize_vertex_cache = false; ///< meshopt_optimizeVertexCache first (no gain measured on llvmpipe: docs/masks.md)
  /// Longer lists are clustered in pieces of this many triangles, on `threads` threads (0: the
  /// machine's cores); the clusters do not depend on the thread count.
  std::size_t chunk_triangles = std::size_t{1} << 18;
  unsigned threads = 0;
};

/// Clusters with meshoptimizer's meshlet builder (about 0.7 M triangles a second on one core
/// here). Positions are float, relative to the scene's centre. Zero-area triangles are kept but do not widen a cone (they rasterize nothing).
/// Empty input: no clusters.
clustered_triangles build_clusters(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                                   const cluster_options& o = {});

} // namespace ecove::geometry

template <> struct ecove::enum_table<ecove::geometry::cluster_builder> {
  static constexpr std::string_view what = "cluster builder";
  static constexpr enum_names_of<geometry::cluster_builder, 2> names{
      {{geometry::cluster_builder::meshlets, "meshlets"}, {geometry::cluster_builder::grid, "grid"}}};
};
