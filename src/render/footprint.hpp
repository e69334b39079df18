#pragma once
/// Footprints (thesis 3.2.2): the grid cells of a coarse W x H viewport grid that a fragment's
/// tight bounding box covers when projected.

#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/choose_owner_sets.hpp"
#include "geometry/group_polygons.hpp"
#include "render/camera.hpp"

namespace ecove::render {

struct footprint_grid {
  int width = 10;  ///< W: cells across (the thesis's 10 x 8 for 640 x 512: 64-pixel cells)
  int height = 8;  ///< H
};

/// Cells y * W + x (y from the top) covered by the projection of the box [lo, hi] (mesh units)
/// seen through `cam` (positions relative to `bounds.center`, as gl_renderer draws them).
/// A box reaching behind the eye covers the whole grid; one outside the view covers none.
std::vector<std::uint16_t> footprint_cells(const glm::dvec3& lo, const glm::dvec3& hi, const camera& cam,
                                           const bounding_sphere& bounds, const footprint_grid& grid);

/// CAMP's inputs for one view: per fragment its centroid (mean of its faces' corners), a render
/// time of `face_ms` per polygon (the estimate before any frame), and the footprint of its tight
/// bounding box. Masks are left out (mask_ms 0).
std::vector<geometry::camp_fragment> camp_fragments_for_view(const geometry::triangle_mesh& mesh,
                                                             const geometry::fragmentation& fragments, double face_ms,
                                                             const camera& cam, const bounding_sphere& bounds,
                                                             const footprint_grid& grid);

} // namespace ecove::render
