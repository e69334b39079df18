#pragma once
/// A stand-in for CAMP (thesis 3.2, issue 5): owner sets as contiguous spatial slices.

#include <cstdint>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

namespace ecove::geometry {

/// Agent (0..agents-1) of each fragment: fragments sorted by centroid along `axis`, cut into
/// `agents` runs of about equal face counts. Deterministic; agents > fragments leaves some idle.
std::vector<std::uint32_t> slice_owners(std::span<const glm::dvec3> centroids, std::span<const std::uint32_t> faces,
                                        std::uint32_t agents, int axis);

} // namespace ecove::geometry
