#pragma once
/// Per-face unit normals and areas, computed stably in double precision.

#include <cstddef>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// Unit normal of triangle (a, b, c) by the right-hand rule, or the zero vector when the
/// triangle is degenerate (its corners collinear or coincident to within rounding).
/// Stable for slivers and at any scale: the cross product is taken of the two shortest
/// edges (the pair meeting opposite the longest edge), after dividing both by their largest
/// component, so it neither overflows, underflows nor cancels needlessly.
glm::dvec3 triangle_normal(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c);

/// Area of triangle (a, b, c) in squared mesh units.
double triangle_area(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c);

/// One entry per face of `mesh`.
struct face_normals {
  std::vector<glm::dvec3> normals; ///< unit length, or exactly zero for a degenerate face
  std::size_t degenerate = 0;      ///< count of zero normals
};

face_normals compute_face_normals(const triangle_mesh& mesh);

} // namespace ecove::geometry
