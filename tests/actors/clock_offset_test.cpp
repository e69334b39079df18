// Clock offsets from the gossip's round trips (gossip/clock_offset.hpp), and the stamps' wire
// format. The true offset is known by construction; the reference for the chosen sample is
// recomputed here in long double from the raw stamps.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "actors/gossip/clock_offset.hpp"
#include "actors/gossip/membership.hpp"

using namespace ecove::gossip;

namespace {

// One round trip against a responder whose clock reads ours + theta: d1 out, p in the
// responder, d2 back (ns, all >= 0).
clock_sample trip(std::int64_t t1, std::int64_t theta, std::int64_t d1, std::int64_t p, std::int64_t d2) {
  clock_sample s;
  s.t1 = t1;
  s.t2 = t1 + d1 + theta;
  s.t3 = s.t2 + p;
  s.t4 = s.t3 - theta + d2;
  return s;
}

} // namespace

TEST_CASE("clock offsets: a known offset through asymmetric, jittered delays, within the bound, from the lowest-RTT sample",
          "[gossip][clock]") {
  const std::int64_t theta = 1'000'041'000'007; // 1000.041 s and 7 ns: the responder's clock minus ours
  std::mt19937_64 rng(2026);
  // Asymmetric: the way out is slower and far more jittery than the way back.
  std::exponential_distribution<double> out_jitter(1.0 / 2e6), back_jitter(1.0 / 1e5);
  std::uniform_int_distribution<std::int64_t> processing(5'000, 50'000);
  clock_offsets lowest_rtt(8, 0.0); // no drift term: the pick is purely the lowest RTT
  clock_offsets with_drift(8);      // the default 500 ppm
  std::vector<clock_sample> all;
  std::int64_t now = 5'000'000'000;
  for (int k = 0; k < 40; ++k) {
    now += 100'000'000 + static_cast<std::int64_t>(rng() % 1'000'000);
    const clock_sample s = trip(now, theta, 200'000 + std::llround(out_jitter(rng)), processing(rng), 50'000 + std::llround(back_jitter(rng)));
    all.push_back(s);
    REQUIRE(lowest_rtt.add(7, s));
    REQUIRE(with_drift.add(7, s));
    now = s.t4;

    // Reference: among the last 8 samples, the one with the lowest rtt, in long double.
    long double best_rtt = std::numeric_limits<long double>::infinity(), best_offset = 0;
    for (std::size_t i = all.size() > 8 ? all.size() - 8 : 0; i < all.size(); ++i) {
      const auto& q = all[i];
      const long double rtt = ((long double)q.t4 - q.t1) - ((long double)q.t3 - q.t2);
      if (rtt < best_rtt) {
        best_rtt = rtt;
        best_offset = (((long double)q.t2 - q.t1) + ((long double)q.t3 - q.t4)) / 2;
      }
    }
    const auto e = lowest_rtt.estimate(7, now);
    REQUIRE(e);
    CHECK(std::fabs((long double)e->offset_ns - best_offset) <= 0.5L); // ns: the estimator floors halves
    CHECK((long double)e->rtt_ns == best_rtt);
    CHECK(e->samples == std::min<std::size_t>(all.size(), 8));
    // The bound holds against the truth, whatever the asymmetry.
    CHECK(std::llabs(e->offset_ns - theta) <= e->error_ns);
    const auto d = with_drift.estimate(7, now + 1'000'000'000); // 1 s later: the bound grew by 0.5 ms
    REQUIRE(d);
    CHECK(std::llabs(d->offset_ns - theta) <= d->error_ns);
    CHECK(d->error_ns >= 500'000);
  }
  // The mean one-way asymmetry is ~1 ms; the lowest-RTT pick lands far closer than that.
  const auto e = lowest_rtt.estimate(7, now);
  REQUIRE(e);
  CHECK(std::llabs(e->offset_ns - theta) < 400'000);
  CHECK(!lowest_rtt.estimate(8, now)); // another member: nothing known
}

TEST_CASE("clock offsets: impossible stamps are refused, extreme clocks do not overflow, a jumped clock replaces the old samples",
          "[gossip][clock]") {
  clock_offsets c;
  clock_sample s = trip(1'000, 0, 10, 5, 10);
  s.t4 = s.t1 - 1; // the ack came back before the ping left
  CHECK(!c.add(1, s));
  s = trip(1'000, 0, 10, 5, 10);
  s.t3 = s.t2 - 1; // the responder answered before it was asked
  CHECK(!c.add(1, s));
  s = trip(1'000, 0, 10, 5, 10);
  s.t3 = s.t2 + 100; // it took longer to answer than the whole round trip
  CHECK(!c.add(1, s));
  CHECK(!c.estimate(1, 2'000));

  // Our clock near -4.6e18 ns, the responder's near +4.6e18: the difference needs 64 bits.
  const std::int64_t theta = 9'000'000'000'000'000'000;
  const std::int64_t t1 = -4'600'000'000'000'000'000;
  REQUIRE(c.add(2, trip(t1, theta, 300, 20, 100)));
  auto e = c.estimate(2, t1 + 420);
  REQUIRE(e);
  CHECK(e->offset_ns == theta + 100); // (300 - 100) / 2
  CHECK(e->rtt_ns == 400);
  CHECK(e->error_ns == 200);
  const auto m = measure({std::numeric_limits<std::int64_t>::min(), std::numeric_limits<std::int64_t>::max(),
                          std::numeric_limits<std::int64_t>::max(), std::numeric_limits<std::int64_t>::min()});
  CHECK(!m); // t4 < t1 no, equal; but an offset of 2^64 is not representable

  // Eight samples of one clock, then the member restarts with a clock 8 s away.
  std::int64_t now = 0;
  for (int k = 0; k < 8; ++k) REQUIRE(c.add(3, trip(now += 1'000'000, 5'000'000'000, 1'000, 10, 1'000)));
  e = c.estimate(3, now);
  REQUIRE(e);
  CHECK(e->offset_ns == 5'000'000'000);
  CHECK(e->samples == 8);
  REQUIRE(c.add(3, trip(now += 1'000'000, -3'000'000'000, 50'000, 10, 50'000))); // slower, but another clock
  e = c.estimate(3, now);
  REQUIRE(e);
  CHECK(e->offset_ns == -3'000'000'000);
  CHECK(e->samples == 1);
}

TEST_CASE("gossip wire: clock stamps round-trip on ping and ack, and are refused elsewhere with a reason", "[gossip][clock]") {
  message ack;
  ack.type = message_type::ack;
  ack.from = 3, ack.to = 1, ack.target = 3, ack.seq = 9;
  ack.t1 = -5, ack.t2 = std::numeric_limits<std::int64_t>::max(), ack.t3 = 0x0102030405060708;
  const auto bytes = encode(ack);
  REQUIRE(bytes.size() == header_bytes);
  CHECK(bytes[stamps_at + 16] == 0x08); // t3, little-endian
  const auto back = decode(bytes);
  REQUIRE(back);
  CHECK(*back == ack);

  std::string why;
  message g;
  g.type = message_type::gossip;
  g.t1 = 1;
  CHECK(!decode(encode(g), &why));
  CHECK(why == "clock stamps on a gossip");
  message ping;
  ping.type = message_type::ping;
  ping.t1 = 11;
  CHECK(decode(encode(ping)));
  ping.t2 = 12; // only the receiver sets t2, and only in memory
  CHECK(!decode(encode(ping), &why));
  CHECK(why == "clock stamps on a ping");
  auto old = bytes;
  old[0] = 2; // the format before the stamps
  CHECK(!decode(old, &why));
  CHECK(why == "wire version 2, expected 3");
  CHECK(!decode(std::span(bytes.data(), 42), &why));
  CHECK(why == "42 bytes, shorter than the 66-byte header");

  // The member list answers a ping with an ack that echoes the ping's t1 and t2.
  member_list list(1, options::fast(), 5);
  message p;
  p.type = message_type::ping;
  p.from = 2, p.to = 1, p.target = 1, p.seq = 4, p.t1 = 1234, p.t2 = 99'000;
  const auto out = list.receive(p, 10);
  REQUIRE(out.size() == 1);
  CHECK(out[0].msg.type == message_type::ack);
  CHECK(out[0].msg.t1 == 1234);
  CHECK(out[0].msg.t2 == 99'000);
  CHECK(out[0].msg.t3 == 0); // the transport stamps it as it leaves
}
