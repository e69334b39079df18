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

/// Triangles over the mesh's own vertex indices. A flattened mask uses only the fragment's
/// boundary vertices; an exact one is the fragment's faces themselves.
struct fragment_mask {
  std::vector<std::array<std::uint32_t, 3>> triangles;
  bool flattened = false;
};

enum class mask_fallback_reason : std::uint8_t {
  none,           ///< flattened
  too_curved,     ///< deviates from its plane by more than the tolerance
  not_a_disk,     ///< no boundary, several boundary loops (holes), or a pinched boundary
  folded,         ///< the boundary, projected onto the fragment's plane, crosses itself or turns backwards
};

struct mask_options {
  /// Largest distance of any fragment vertex from the fragment's plane (through its
  /// area-weighted centroid, along its area-weighted normal) that still allows flattening, as
  /// a fraction of the mesh's bounding-box diagonal. 0 keeps every mask exact; infinity
  /// flattens whatever can be flattened.
  double tolerance = 0.002;
};

/// The mask of one fragment (its faces, ascending or not). Never fails: a fragment that
/// cannot be flattened validly gets an exact mask (its own faces), with the reason.
fragment_mask flatten_fragment(const triangle_mesh& mesh, std::span<const std::uint32_t> faces,
                               const mask_options& options, double mesh_diagonal,
                               mask_fallback_reason* why = nullptr);

struct mask_set {
  std::vector<fragment_mask> masks;          ///< one per fragment
  std::array<std::size_t, 4> reasons{};      ///< count per mask_fallback_reason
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
