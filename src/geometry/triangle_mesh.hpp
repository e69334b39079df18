#pragma once
/// The mesh type the whole of ecove sees: an indexed triangle list in double precision.
/// No OpenMesh type appears outside mesh_io.cpp.

#include <array>
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

namespace ecove::geometry {

/// Indexed triangles. Invariants after read_mesh: every index < vertices.size(), every
/// vertex is referenced by at least one face, every coordinate is finite. Coordinates are held
/// in double; read from files they are float-exact (OpenMesh's readers parse into float).
struct triangle_mesh {
  std::vector<glm::dvec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> faces;
};

} // namespace ecove::geometry
