// NTP-style offset estimation over the gossip's round trips (clock_offset.hpp).
#include "actors/gossip/clock_offset.hpp"

#include <cmath>
#include <limits>

namespace ecove::gossip {

std::optional<round_trip> measure(const clock_sample& s) {
  // In __int128: stamps are arbitrary i64 (a time namespace may put a clock anywhere).
  using wide = __int128;
  const wide out = wide(s.t2) - s.t1, back = wide(s.t3) - s.t4;
  const wide rtt = (wide(s.t4) - s.t1) - (wide(s.t3) - s.t2);
  if (s.t4 < s.t1 || s.t3 < s.t2 || rtt < 0) return std::nullopt;
  const wide sum = out + back; // floor((out + back) / 2), exact
  const wide offset = sum >= 0 ? sum / 2 : -((-sum + 1) / 2);
  constexpr wide lo = std::numeric_limits<std::int64_t>::min(), hi = std::numeric_limits<std::int64_t>::max();
  if (offset < lo || offset > hi || rtt > hi) return std::nullopt;
  return round_trip{static_cast<std::int64_t>(offset), static_cast<std::int64_t>(rtt)};
}

bool clock_offsets::add(std::uint64_t member, const clock_sample& s) {
  const auto rt = measure(s);
  if (!rt) return false;
  auto& q = by_member_[member];
  // Intervals of one clock must overlap; one that does not is another clock (a restart): gone.
  const auto disjoint = [&](const kept& k) {
    const double gap = std::abs(double(k.rt.offset_ns) - double(rt->offset_ns));
    return gap > double(k.rt.rtt_ns) / 2 + double(rt->rtt_ns) / 2 + drift_ * double(s.t4 - k.t4) + 1;
  };
  std::erase_if(q, disjoint);
  q.push_back({*rt, s.t4});
  while (q.size() > keep_) q.pop_front();
  return true;
}

std::optional<clock_estimate> clock_offsets::estimate(std::uint64_t member, std::int64_t now_ns) const {
  const auto it = by_member_.find(member);
  if (it == by_member_.end() || it->second.empty()) return std::nullopt;
  std::optional<clock_estimate> best;
  for (const kept& k : it->second) {
    const std::int64_t age = std::max<std::int64_t>(0, now_ns - k.t4);
    // Rounded up: the bound must hold, so rtt/2 and the drift never round down.
    const auto error = static_cast<std::int64_t>((k.rt.rtt_ns + 1) / 2 + std::ceil(drift_ * double(age)));
    if (!best || error < best->error_ns) best = clock_estimate{k.rt.offset_ns, error, k.rt.rtt_ns, age, it->second.size()};
  }
  return best;
}

} // namespace ecove::gossip
