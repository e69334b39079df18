#pragma once
/// Merging neighbouring fragments by least distortion, down to K fragments: the way to reach
/// an exact region count with the lowest L2,1 distortion (for comparison with CGAL's VSA).

#include <cstddef>
#include <span>

#include <glm/vec3.hpp>

#include "geometry/group_polygons.hpp"
#include "geometry/triangle_mesh.hpp"
#include "geometry/vertex_faces.hpp"

namespace ecove::geometry {

/// Greedy pairwise merging of edge-adjacent fragments. A region R with face areas a_f and unit
/// normals n_f has L2,1 error 2 (A_R - |S_R|), S_R = sum a_f n_f, so merging A and B costs
/// 2 (|S_A| + |S_B| - |S_A + S_B|) >= 0, in O(1). The cheapest merge is taken until `target`
/// fragments remain (or no two touch: separate pieces never merge). Ties go to the lower pair
/// of fragment numbers; the result is numbered by lowest face, like group_polygons.
fragmentation merge_fragments(const triangle_mesh& mesh, const vertex_faces& incidence, const fragmentation& fragments,
                              std::span<const glm::dvec3> normals, std::span<const double> areas, std::size_t target);

} // namespace ecove::geometry
