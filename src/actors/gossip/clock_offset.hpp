#pragma once
/// Clock offsets between members, estimated NTP-style from the gossip's ping/ack round trips
/// (issue 14: "one clock per measurement"). CAF-free, no clock of its own: the caller passes
/// every time, in nanoseconds of the clock each stamp was read on.
///
/// One round trip: the prober stamps t1 (its clock) as the ping leaves; the responder stamps t2
/// (its clock) when the ping arrives and t3 as the ack leaves; the prober stamps t4 when the ack
/// arrives. With the responder's clock = the prober's + theta and one-way delays d1, d2 >= 0:
///   offset = ((t2 - t1) + (t3 - t4)) / 2 = theta + (d1 - d2) / 2
///   rtt    = (t4 - t1) - (t3 - t2)       = d1 + d2
/// so |offset - theta| <= rtt / 2 whatever the asymmetry: rtt / 2 is a hard error bound, as long
/// as neither clock drifts during the exchange. Per member the estimator keeps the last `keep`
/// samples and answers with the one whose bound is smallest, the bound grown by max_drift_ppm
/// per ns of the sample's age (a steady clock slewed by NTP runs at most 500 ppm off; that is
/// the default). A sample whose interval [offset - rtt/2, offset + rtt/2] does not meet an older
/// one's means the remote clock jumped (the member restarted with another clock): the older
/// ones are dropped.

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <unordered_map>

namespace ecove::gossip {

/// The four stamps of one round trip, ns: t1, t4 on the prober's clock, t2, t3 on the responder's.
struct clock_sample {
  std::int64_t t1 = 0, t2 = 0, t3 = 0, t4 = 0;
};

/// What the prober knows of one member's clock: remote = local + offset_ns, within error_ns.
struct clock_estimate {
  std::int64_t offset_ns = 0; ///< the member's clock minus ours
  std::int64_t error_ns = 0;  ///< |true offset - offset_ns| <= error_ns (rtt/2 + drift since)
  std::int64_t rtt_ns = 0;    ///< of the sample used
  std::int64_t age_ns = 0;    ///< since that sample's t4, on our clock
  std::size_t samples = 0;    ///< kept for the member
  /// A remote stamp, read on the member's clock, on ours.
  std::int64_t to_local(std::int64_t remote_ns) const { return remote_ns - offset_ns; }
};

/// offset and rtt of one round trip; nullopt when its stamps are impossible (t4 < t1, t3 < t2,
/// or rtt negative), e.g. an ack echoing a ping time we never sent.
struct round_trip {
  std::int64_t offset_ns, rtt_ns;
};
std::optional<round_trip> measure(const clock_sample& s);

class clock_offsets {
public:
  explicit clock_offsets(std::size_t keep = 8, double max_drift_ppm = 500.0) : keep_(keep ? keep : 1), drift_(max_drift_ppm * 1e-6) {}
  /// Adds one round trip with `member`; false (and nothing kept) when measure() refuses it.
  bool add(std::uint64_t member, const clock_sample& s);
  /// The best estimate at `now_ns` (our clock); nullopt before the first sample.
  std::optional<clock_estimate> estimate(std::uint64_t member, std::int64_t now_ns) const;
  void forget(std::uint64_t member) { by_member_.erase(member); }

private:
  struct kept {
    round_trip rt;
    std::int64_t t4;
  };
  std::size_t keep_;
  double drift_;
  std::unordered_map<std::uint64_t, std::deque<kept>> by_member_;
};

} // namespace ecove::gossip
