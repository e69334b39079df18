#pragma once
/// Cyclic buddy assignment (thesis 3.4, step 2): peers in running order, each monitors the next,
/// the last monitors the first.

#include <cstdint>
#include <vector>

namespace ecove::geometry {

/// buddy[i] is the peer that peer running_order[i] monitors. One peer monitors itself (no buddy
/// to watch); none gives an empty ring.
inline std::vector<std::uint64_t> assign_buddies(const std::vector<std::uint64_t>& running_order) {
  std::vector<std::uint64_t> buddy(running_order.size());
  for (std::size_t i = 0; i < running_order.size(); ++i) buddy[i] = running_order[(i + 1) % running_order.size()];
  return buddy;
}

} // namespace ecove::geometry
