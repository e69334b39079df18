#pragma once
/// Fragment masks (thesis 2.2.1.3): a fragment flattened to its boundary, re-triangulated.
/// Every agent renders masks in place of the fragments it does not own.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "geometry/group_polygons.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// How a mask was made, best first.
enum class mask_kind : std::uint8_t {
  flattened,    ///< a disk: its boundary loop re-triangulated in the fragment's plane (no interior vertex)
  simplified,   ///< holes, a pinched boundary or a folded projection: interior vertices collapsed
                ///< onto neighbours while no triangle flips, the boundary kept exactly
  exact_curved, ///< farther from its plane than the tolerance: the fragment itself
  exact,        ///< nothing could be removed: the fragment itself
};
inline constexpr std::size_t mask_kind_count = 4;

/// Triangles over the mesh's own vertex indices: a subset of the fragment's vertices, always
/// including every boundary vertex, with the fragment's boundary edges as the mask's boundary.
struct fragment_mask {
  std::vector<std::array<std::uint32_t, 3>> triangles;
  mask_kind kind = mask_kind::exact;
  bool is_exact() const { return kind == mask_kind::exact_curved || kind == mask_kind::exact; }
};

struct mask_options {
  /// Largest distance of any fragment vertex from the fragment's plane (through its
  /// area-weighted centroid, along its area-weighted normal) that still allows flattening, as
  /// a fraction of the mesh's bounding-box diagonal. 0 keeps every mask exact; infinity
  /// flattens whatever can be flattened.
  double tolerance = 0.002;
};

/// The mask of one fragment (its faces, ascending or not). Never fails and never returns a
/// broken mask: a fragment that cannot be flattened is simplified with its boundary locked,
/// and one that cannot be simplified either keeps its own faces.
fragment_mask flatten_fragment(const triangle_mesh& mesh, std::span<const std::uint32_t> faces,
                               const mask_options& options, double mesh_diagonal);

struct mask_set {
  std::vector<fragment_mask> masks;          ///< one per fragment
  std::array<std::size_t, mask_kind_count> kinds{}; ///< masks of each mask_kind
  std::size_t fragment_triangles = 0, mask_triangles = 0;
};

/// Masks of every fragment.
mask_set flatten_fragments(const triangle_mesh& mesh, const fragmentation& fragments, const mask_options& options);

/// Length of the diagonal of the mesh's axis-aligned bounding box.
double bounding_diagonal(const triangle_mesh& mesh);

struct mask_error {
  double max = 0.0;  ///< largest distance, as a fraction of the mesh diagonal
  double mean = 0.0; ///< mean distance, same unit
  std::size_t samples = 0;
};

/// Two-sided distance between each fragment and its mask: points on the fragment (corners,
/// edge midpoints, centroids) to the nearest mask triangle, and the same from the mask to the
/// fragment. Exact masks give 0.
mask_error measure_mask_error(const triangle_mesh& mesh, const fragmentation& fragments, const mask_set& masks);

} // namespace ecove::geometry
