/// The gossip codec (gossip/membership.hpp): decode() on arbitrary bytes. decode reports bad
/// input as nullopt and does not throw, so any exception crashes the fuzzer. Checked: whatever
/// decode accepts re-encodes to exactly the input (and encoded_size agrees). Then the accepted
/// message is delivered to a member_list (a few members already alive) and its replies, which
/// are the library's own output, must survive encode -> decode unchanged. An ack's clock stamps
/// also go through the offset estimator (clock_offset.hpp).

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "actors/gossip/clock_offset.hpp"
#include "actors/gossip/membership.hpp"
#include "fuzz_common.hpp"

namespace g = ecove::gossip;

namespace {

void check_replies(const std::vector<g::outgoing>& out) {
  for (const auto& o : out) {
    const auto bytes = g::encode(o.msg);
    FUZZ_CHECK(bytes.size() == g::encoded_size(o.msg));
    const auto back = g::decode(bytes);
    FUZZ_CHECK(back && *back == o.msg);
  }
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  const std::optional<g::message> m = g::decode(in);
  if (!m) return 0;
  const std::vector<std::uint8_t> again = g::encode(*m);
  FUZZ_CHECK(again.size() == size && std::equal(again.begin(), again.end(), data));
  FUZZ_CHECK(g::encoded_size(*m) == size);

  // Self is member 1 (the corpus addresses it); 2..4 are alive, everything else is news.
  constexpr g::node_id self = 1;
  const std::array<g::node_id, 3> others{2, 3, 4};
  g::member_list list(self, g::options::fast(), 42);
  list.assume_alive(others, 0);
  g::time_ms now = 1000;
  check_replies(list.receive(*m, now));
  for (int step = 0; step < 4; ++step) {
    now = std::clamp(list.next_deadline(), now + 1, now + 60000); // a deadline far off (or none): a minute on
    check_replies(list.tick(now));
  }
  (void)list.take_events();
  (void)list.members();

  // An ack's stamps, as udp_node hands them to the offset estimator (t4 = t1 + (t3 - t2) +
  // target, wrapping: an rtt of `target` ns, mostly a possible one): no overflow whatever the
  // values; an accepted sample has rtt >= 0 and a bound of at least rtt/2.
  if (m->type == g::message_type::ack) {
    g::clock_offsets offsets;
    const auto u = [](std::int64_t v) { return static_cast<std::uint64_t>(v); };
    const auto t4 = static_cast<std::int64_t>(u(m->t1) + (u(m->t3) - u(m->t2)) + m->target);
    const g::clock_sample s{m->t1, m->t2, m->t3, t4};
    const bool added = offsets.add(m->from, s);
    FUZZ_CHECK(added == g::measure(s).has_value());
    const auto e = offsets.estimate(m->from, static_cast<std::int64_t>(m->seq) * 1'000'000'007LL + s.t4 / 2);
    FUZZ_CHECK(added == e.has_value());
    if (e) FUZZ_CHECK(e->rtt_ns >= 0 && e->error_ns >= e->rtt_ns / 2 && e->error_ns >= 0);
    (void)offsets.add(m->from, {s.t4, s.t3, s.t2, s.t1}); // reversed: mostly impossible
    (void)offsets.estimate(m->from, s.t1);
  }
  return 0;
}
