#pragma once
/// View-dependent level of detail for one owner set (issue 27): its triangles split into
/// spatially compact groups, each simplified a few times over with its border locked, each
/// level clustered for culling. A view takes, per group, the coarsest level whose error projects
/// to at most render.lod_error pixels.
///
/// Watertight at every cut: a group's border (its edges that no other triangle of the group
/// shares: the edges it has with other groups, with other owner sets and the mesh's own
/// boundary) keeps its vertices and edges at every level, so neighbouring groups at different
/// levels still meet edge to edge. Levels reuse the input's vertices (meshopt_simplify picks a
/// subset), so they index the vertex buffer already uploaded.
///
/// Not a Nanite-style DAG: with borders locked per group, a group cannot get coarser than its
/// border. Measured in docs/lod.md.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/build_clusters.hpp"

namespace ecove::geometry {

struct lod_options {
  /// The most per group (median splits of the centroids); 0: max(16,384, triangles / 256): above
  /// 4 M triangles a set keeps about 256 groups, so its locked border grows slower than it.
  std::size_t group_triangles = 0;
  std::size_t max_levels = 9;         ///< level 0 (the input) included
  float ratio = 0.5f;                 ///< each level aims at this share of the one before
  /// A level that keeps more than this share of the one before is the group's last: its border
  /// holds the rest.
  float least_gain = 0.8f;
  cluster_options clusters;           ///< each level's clusters (threads ignored: groups run in parallel)
  unsigned threads = 0;               ///< 0: the machine's cores; the result does not depend on it
};

struct lod_level {
  std::uint32_t first_cluster = 0, clusters = 0; ///< clusters [first_cluster, first_cluster + clusters)
  std::uint32_t triangles = 0;
  /// Deviation from the group's full detail, in position units: the sum over the levels so far
  /// of meshopt_simplify's error (each against the level before), 0 at level 0. An estimate:
  /// full-detail vertices lay up to 1.63x as far from the level's surface (build_lod_test).
  float error = 0.0f;
};

struct lod_group {
  glm::vec3 lo{0.0f}, hi{0.0f};    ///< box of the group's vertices at full detail (every level lies in it)
  std::uint32_t first_level = 0, levels = 0; ///< levels [first_level, first_level + levels), finest first
};

struct lod_hierarchy {
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< every level's, cluster by cluster
  std::vector<cluster> clusters;                       ///< every level's
  std::vector<lod_level> levels;
  std::vector<lod_group> groups;
  std::size_t full_triangles = 0; ///< the input's: the levels 0 together
};

/// The hierarchy of `triangles` (indices into `positions`, in render space). Degenerate input
/// (no triangles) gives no groups. Each input triangle is in exactly one level 0.
lod_hierarchy build_lod(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                        const lod_options& o = {});

/// Per group, the coarsest level whose error projects to at most `max_pixels`: error *
/// pixels_per_unit / depth, where pixels_per_unit is height / 2 * projection[1][1] and depth is
/// the least of the group's box along the view direction `forward` (unit) from `eye`, at least
/// `near` (an eye in the box takes `near`). max_pixels <= 0: level 0 everywhere. Returns indices
/// into h.levels, one per group.
std::vector<std::uint32_t> choose_levels(const lod_hierarchy& h, const glm::dvec3& eye, const glm::dvec3& forward,
                                         double pixels_per_unit, double near, double max_pixels);

} // namespace ecove::geometry
