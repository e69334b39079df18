#pragma once
/// The thesis's own test model: a Gaea-N sphere as a triangle mesh (Gaea-5 has 300 triangles).

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// The cube [-1,1]^3 with each face cut into n x n squares, its vertices projected onto the
/// unit sphere, each square split into two triangles along the diagonal from its (u0, v0)
/// corner to its (u1, v1) corner. 6 n^2 quads, 12 n^2 triangles, 6 n^2 + 2 vertices, closed,
/// outward winding. n >= 1; throws std::invalid_argument otherwise or beyond n = 2048.
triangle_mesh gaea_sphere_mesh(int n);

} // namespace ecove::geometry
