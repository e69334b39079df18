#pragma once
/// OpenMesh's decimater on a triangle subset, its border vertices locked (the second
/// complement-mask simplifier, measured against meshoptimizer in bench/masks).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

namespace ecove::geometry {

struct decimated {
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< into the given vertices
  double error = 0.0; ///< bound on the error of every collapse made, as a distance (scene units)
};

/// Collapses edges of `triangles` (ModQuadricT, collapses onto existing vertices) until
/// `target` triangles remain or the next collapse would cost more than `max_error` (a distance).
/// Vertices on the border (an edge one triangle uses) are locked. Faces OpenMesh cannot take as
/// manifold are kept as they are.
decimated decimate_openmesh(std::span<const glm::dvec3> vertices, std::span<const std::array<std::uint32_t, 3>> triangles,
                            std::size_t target, double max_error);

} // namespace ecove::geometry
