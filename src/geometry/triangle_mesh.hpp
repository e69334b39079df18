#pragma once
/// The mesh type the whole of ecove sees: an indexed triangle list in double precision.
/// No OpenMesh type appears outside decimate_openmesh.cpp.

#include <array>
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

namespace ecove::geometry {

/// Indexed triangles. Invariants after read_mesh: every index < vertices.size(), every
/// vertex is referenced by at least one face, every coordinate is finite, the extent along each
/// axis is at most 1e30. Coordinates are doubles, read from files without passing through float.
struct triangle_mesh {
  std::vector<glm::dvec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> faces;
  /// Per vertex, sRGB bytes (a PLY's colours), or empty: every face in the default material.
  std::vector<std::array<std::uint8_t, 3>> colors;
};

} // namespace ecove::geometry
