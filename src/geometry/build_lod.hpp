#pragma once
/// View-dependent level of detail for one owner set (issue 27): a binary tree of spatially
/// compact groups (median splits). Each leaf is simplified a few times over with its border
/// locked; each inner node simplifies its two children's coarsest levels together, so the
/// border the two shared is no longer locked, and goes on coarser. Every level is clustered
/// for culling. A view takes a cut of the tree: per node reached from the root, the coarsest
/// of its levels whose error projects to at most render.lod_error pixels, or else its children.
///
/// Watertight at every cut: a node's border (its edges that no other triangle of the node
/// shares: edges to the rest of the tree, to other owner sets and the mesh's own boundary)
/// keeps its vertices and edges at every level of the node and of the nodes below it, so nodes
/// of a cut at different levels still meet edge to edge. Levels reuse the input's vertices
/// (meshopt_simplify picks a subset), so they index the vertex buffer already uploaded.
///
/// A tree, not a Nanite-style DAG: siblings merge, but groups are never re-split across the
/// tree, so a node's border is fixed by the median splits. Measured in docs/lod.md.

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
  std::size_t max_levels = 9;         ///< per leaf, level 0 (the input) included; per inner node, its own
  bool merge = true;                  ///< false: leaves only, each stopped by its locked border
  float ratio = 0.5f;                 ///< each level aims at this share of the one before
  /// A level that keeps more than this share of the one before is the group's last: its border
  /// holds the rest.
  float least_gain = 0.8f;
  /// A level whose error would grow past this multiple of the one before is not made (from a
  /// node's second level on): the border has taken over, and the parent goes on instead. A
  /// smooth surface's error about doubles with each halving; a border-bound collapse jumps 50x.
  /// 3 against 4 on x16 at 0.25 px: 4% fewer triangles cut, no more pixels wrong (docs/lod.md).
  float max_error_growth = 3.0f;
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
  std::uint32_t rank = 0; ///< simplifications from full detail, along the longest path (level 0: 0)
};

inline constexpr std::uint32_t no_group = 0xffffffffu;

/// A node of the tree. A leaf's levels start with level 0, its input; an inner node's are its
/// own only (maybe none), each coarser, and with more error, than its children's coarsest.
struct lod_group {
  glm::vec3 lo{0.0f}, hi{0.0f};    ///< box of the node's vertices at full detail (every level lies in it)
  std::uint32_t first_level = 0, levels = 0; ///< levels [first_level, first_level + levels), finest first
  std::uint32_t child[2] = {no_group, no_group}; ///< inner nodes: both; leaves: neither
  bool leaf() const { return child[0] == no_group; }
};

struct lod_hierarchy {
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< every level's, cluster by cluster
  std::vector<cluster> clusters;                       ///< every level's
  std::vector<lod_level> levels;
  std::vector<lod_group> groups;   ///< the leaves first, then inner nodes, each after its children
  std::uint32_t root = no_group;   ///< the last group; none without triangles
  std::size_t leaves = 0;
  std::size_t full_triangles = 0;  ///< the input's: the leaves' levels 0 together
};

/// The hierarchy of `triangles` (indices into `positions`, in render space). Degenerate input
/// (no triangles) gives no groups. Each input triangle is in exactly one leaf's level 0.
lod_hierarchy build_lod(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                        const lod_options& o = {});

/// A cut of the tree, from the root down: a node with a level whose error projects to at most
/// `max_pixels` is drawn at the coarsest such level, otherwise its children are visited; a leaf with none is drawn at level 0. A level's error in
/// pixels is error * pixels_per_unit / depth, where pixels_per_unit is height / 2 *
/// projection[1][1] and depth is the least of the node's box along the view direction `forward`
/// (unit) from `eye`, at least `near` (an eye in the box takes `near`). max_pixels <= 0: every
/// leaf's level 0. Returns indices into h.levels, at most one a node, together covering every
/// leaf once.
std::vector<std::uint32_t> choose_levels(const lod_hierarchy& h, const glm::dvec3& eye, const glm::dvec3& forward,
                                         double pixels_per_unit, double near, double max_pixels);

} // namespace ecove::geometry
