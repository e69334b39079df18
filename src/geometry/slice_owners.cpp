#include "geometry/slice_owners.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace ecove::geometry {

std::vector<std::uint32_t> slice_owners(std::span<const glm::dvec3> centroids, std::span<const std::uint32_t> faces,
                                        std::uint32_t agents, int axis) {
  if (agents == 0) throw std::invalid_argument("slice_owners: at least one agent");
  std::vector<std::uint32_t> order(centroids.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return centroids[a][axis] < centroids[b][axis]; });
  const double total = std::accumulate(faces.begin(), faces.end(), 0.0);
  std::vector<std::uint32_t> owner(centroids.size(), 0);
  double before = 0.0;
  for (std::uint32_t k : order) {
    // The slice a fragment's middle face falls in.
    const double middle = before + 0.5 * faces[k];
    owner[k] = std::min(agents - 1, static_cast<std::uint32_t>(middle / total * agents));
    before += faces[k];
  }
  return owner;
}

} // namespace ecove::geometry
