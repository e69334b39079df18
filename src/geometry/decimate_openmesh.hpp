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
};

/// Collapses edges of `triangles` (ModQuadricT, collapses onto existing vertices; ModNormalFlippingT
/// refuses collapses that flip a face) until `target` triangles remain or the next collapse would
/// cost more than max_error^2. Positions are first mapped to (p - centre) / extent, so the result
/// does not depend on the model's scale or place. OpenMesh weighs each plane's quadric by its
/// triangle's area, so the cost is an area-weighted squared distance in those units, not a
/// distance bound. Vertices on the border (an edge one triangle uses) are locked. Faces OpenMesh
/// cannot take as manifold are kept as they are.
decimated decimate_openmesh(std::span<const glm::dvec3> vertices, std::span<const std::array<std::uint32_t, 3>> triangles,
                            std::size_t target, double max_error, const glm::dvec3& centre, double extent);

} // namespace ecove::geometry
