// NTP-style offset estimation over the gossip's round trips (clock_offset.hpp).
#include "actors/gossip/clock_offset.hpp"

#include <algorithm>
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
  const auto disjoint = [&](const kept& k) { // in double: stamps are arbitrary i64, no overflow
    const double gap = std::abs(double(k.rt.offset_ns) - double(rt->offset_ns));
    return gap > double(k.rt.rtt_ns) / 2 + double(rt->rtt_ns) / 2 + drift_ * std::abs(double(s.t4) - double(k.t4)) + 1;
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
  constexpr std::int64_t top = std::numeric_limits<std::int64_t>::max();
  for (const kept& k : it->second) {
    // In double: now and t4 are arbitrary i64. 9.2e18 is below INT64_MAX: far ages saturate.
    const double age = std::min(9.2e18, std::max(0.0, double(now_ns) - double(k.t4)));
    // Rounded up, exactly: the bound must hold, so neither rtt/2 nor the drift rounds down.
    const std::int64_t half = k.rt.rtt_ns / 2 + (k.rt.rtt_ns & 1);
    const double drift = std::ceil(drift_ * age);
    const std::int64_t e = drift >= double(top - half) ? top : half + static_cast<std::int64_t>(drift);
    if (!best || e < best->error_ns)
      best = clock_estimate{k.rt.offset_ns, e, k.rt.rtt_ns, static_cast<std::int64_t>(age), it->second.size()};
  }
  return best;
}

} // namespace ecove::gossip
