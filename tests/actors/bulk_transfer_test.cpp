// Bulk transfers: bounded chunks, a bounded window, exact reassembly, refusals, block round trips.
#include <catch2/catch.hpp>

#include <atomic>
#include <deque>
#include <map>
#include <random>

#include <caf/io/all.hpp>

#include "actors/bulk_transfer.hpp"
#include "actors/packed_block.hpp"

using namespace ecove::actors;

namespace {

std::vector<std::uint8_t> random_bytes(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  std::vector<std::uint8_t> b(n);
  for (auto& x : b) x = static_cast<std::uint8_t>(g());
  return b;
}

face_block some_block(std::uint32_t faces, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  face_block b;
  for (std::uint32_t f = 0; f < faces; ++f) {
    b.face_ids.push_back(3 * f + 1);
    for (int k = 0; k < 3; ++k) b.triangles.push_back(3 * f + k);
  }
  for (std::uint32_t v = 0; v < 3 * faces; ++v)
    for (int k = 0; k < 3; ++k) {
      b.positions.push_back(double(g() % 100000) * 1e-3);
      b.normals.push_back(float(g() % 1000) * 1e-3f);
    }
  b.fragments = {2, 5, 9};
  return b;
}

} // namespace

TEST_CASE("bulk transfer: 9.3 MB arrive exact in chunks of at most 64 KB, and with acks that never queue the window "
          "grows to its bound and is used", "[bulk]") {
  const auto data = random_bytes(9'300'001, 1);
  bulk_out out([] { return 0.0; }); // every ack at once: no queueing delay
  bulk_in in(64u << 20);
  std::deque<bulk_chunk> wire; // sent, not yet received: the window's contents
  std::size_t in_flight_max = 0, chunks = 0, finished_at_chunk = 0;
  std::uint64_t finished_id = 0;
  const auto id = out.start(7, data, [&](bulk_chunk c) { wire.push_back(std::move(c)); },
                            [&](std::uint64_t i) { finished_id = i, finished_at_chunk = chunks + wire.size(); });
  CHECK(id != 0);
  while (!wire.empty()) {
    std::size_t flying = 0;
    for (const auto& c : wire) flying += c.bytes.size();
    CHECK(flying == out.in_flight());
    in_flight_max = std::max(in_flight_max, flying);
    bulk_chunk c = std::move(wire.front());
    wire.pop_front();
    ++chunks;
    REQUIRE(c.transfer == id);
    REQUIRE(c.total == data.size());
    REQUIRE(c.bytes.size() <= bulk_out::chunk_bytes);
    std::string why;
    const auto ack = in.add(c, why);
    REQUIRE(ack);
    out.on_ack(*ack);
  }
  CHECK(out.window() == bulk_out::max_window_bytes); // grown by every byte acked, to its bound
  CHECK(in_flight_max <= bulk_out::max_window_bytes);
  CHECK(in_flight_max >= 8 * bulk_out::initial_window_bytes); // and used
  CHECK(chunks >= (data.size() + bulk_out::chunk_bytes - 1) / bulk_out::chunk_bytes);
  CHECK(chunks < (data.size() + bulk_out::chunk_bytes - 1) / bulk_out::chunk_bytes + 40); // small only while the window is
  CHECK(finished_id == id);
  CHECK(finished_at_chunk == chunks); // finish came right after the last chunk was sent
  CHECK(out.transfers() == 0);        // acknowledged in full: forgotten
  std::string why;
  const auto got = in.take(id, why);
  REQUIRE(got);
  CHECK((*got == data));
  CHECK(in.pending_bytes() == 0);
  CHECK_FALSE(in.take(id, why)); // taken once
  CHECK(why.find("never arrived") != std::string::npos);
}

namespace {

// Four transfers from one sender through one bottleneck (a FIFO drained at `mbit`, then
// `delay_ms` each way), simulated in ms. A share `late` of the chunks is acknowledged a round
// trip late, holding up the acks behind it in its transfer (a lost segment's retransmission:
// TCP delivers in order). Returns the longest a chunk queued after the first second, and when
// the last byte was acknowledged.
struct link_run {
  double worst_queue_ms = 0, done_ms = 0;
  bool exact = true;
};
link_run through_bottleneck(double mbit, double delay_ms, std::size_t bytes_each, double late = 0) {
  double now = 0;
  std::mt19937_64 coin(42);
  std::map<std::uint64_t, double> last_ack; // per transfer: acks come in order
  bulk_out out([&] { return now; });
  bulk_in in(256u << 20);
  const double bytes_per_ms = mbit * 1e6 / 8 / 1000;
  struct flight {
    double acked_at;
    bulk_chunk c;
  };
  std::vector<flight> flights; // each chunk's ack time, computed as it is sent
  double link_free_at = 0;
  auto send = [&](bulk_chunk c) {
    const double start = std::max(now, link_free_at);
    link_free_at = start + double(c.bytes.size()) / bytes_per_ms;
    double acked_at = link_free_at + 2 * delay_ms + (double(coin() % 1000) < late * 1000 ? 2 * delay_ms : 0.0);
    acked_at = std::max(acked_at, last_ack[c.transfer]);
    last_ack[c.transfer] = acked_at;
    flights.push_back({acked_at, std::move(c)});
    return start - now; // time queued
  };
  link_run r;
  std::vector<std::vector<std::uint8_t>> data;
  std::vector<std::uint64_t> ids;
  for (int k = 0; k < 4; ++k) {
    data.push_back(random_bytes(bytes_each, 10 + k));
    ids.push_back(out.start(k, data.back(), [&](bulk_chunk c) {
      const double q = send(std::move(c));
      if (now > 1000) r.worst_queue_ms = std::max(r.worst_queue_ms, q);
    }, [](std::uint64_t) {}));
  }
  while (!flights.empty()) {
    auto next = std::min_element(flights.begin(), flights.end(), [](auto& a, auto& b) { return a.acked_at < b.acked_at; });
    flight f = std::move(*next);
    flights.erase(next);
    now = f.acked_at;
    std::string why;
    const auto ack = in.add(f.c, why);
    if (!ack) return r.exact = false, r;
    out.on_ack(*ack);
  }
  r.done_ms = now;
  for (int k = 0; k < 4; ++k) {
    std::string why;
    const auto got = in.take(ids[k], why);
    r.exact &= got && *got == data[k];
  }
  return r;
}

} // namespace

TEST_CASE("bulk transfer: through a slow link the shared window keeps the queue shallower than a switch's buffer "
          "and the link busy", "[bulk]") {
  // 4 x 6 MB at 10 Mbit/s, 1 ms each way: 19.3 s at the link's rate. Four fixed 2 MB windows
  // queued 6.4 s here, past any link's silence bound.
  const auto slow = through_bottleneck(10, 1, 6'000'000);
  CHECK(slow.exact);
  // Under the test LAN's tbf depth (50 ms): a deeper queue overflows there and drops the
  // sender's gossip with it. One chunk (at most a quarter window) over the target at most.
  CHECK(slow.worst_queue_ms < 50);
  CHECK(slow.done_ms < 1.15 * 4 * 6e6 / (10e6 / 8 / 1000));
  // 100 Mbit/s and 20 ms each way: the window must reach the bandwidth-delay product (500 KB).
  const auto far = through_bottleneck(100, 20, 6'000'000);
  CHECK(far.exact);
  CHECK(far.worst_queue_ms < 50);
  CHECK(far.done_ms < 1.3 * 4 * 6e6 / (100e6 / 8 / 1000) + 1000);
  // The same with a fifth of the chunks held up a round trip (0.5% segment loss): the link
  // stays busy enough.
  const auto lossy = through_bottleneck(100, 20, 6'000'000, 0.2);
  CHECK(lossy.exact);
  CHECK(lossy.done_ms < 1.5 * 4 * 6e6 / (100e6 / 8 / 1000) + 1000);
  // 50 ms each way with held-up acks: those hold-ups are a round trip long, longer than the
  // 20 ms target, and must not keep the window small (the queue may grow to a round trip).
  const auto distant = through_bottleneck(100, 50, 6'000'000, 0.2);
  CHECK(distant.exact);
  CHECK(distant.done_ms < 1.5 * 4 * 6e6 / (100e6 / 8 / 1000) + 1000);
  CHECK(distant.worst_queue_ms < 150);
}

TEST_CASE("bulk transfer: refusals name what is wrong and forget the transfer", "[bulk]") {
  bulk_in in(1000);
  std::string why;
  CHECK_FALSE(in.add(bulk_chunk{0, 10, std::vector<std::uint8_t>(10)}, why));
  CHECK(why.find("id 0") != std::string::npos);
  CHECK(in.add(bulk_chunk{5, 20, std::vector<std::uint8_t>(10)}, why));
  CHECK_FALSE(in.add(bulk_chunk{5, 30, std::vector<std::uint8_t>(10)}, why));
  CHECK(why.find("total changed from 20 to 30") != std::string::npos);
  CHECK(in.pending_bytes() == 0);
  CHECK(in.add(bulk_chunk{6, 15, std::vector<std::uint8_t>(10)}, why));
  CHECK_FALSE(in.add(bulk_chunk{6, 15, std::vector<std::uint8_t>(10)}, why));
  CHECK(why.find("beyond its total of 15") != std::string::npos);
  CHECK_FALSE(in.add(bulk_chunk{8, 5000, std::vector<std::uint8_t>(bulk_out::chunk_bytes + 1)}, why));
  CHECK(why.find("expected 1.." + std::to_string(bulk_out::chunk_bytes)) != std::string::npos);
  CHECK_FALSE(in.add(bulk_chunk{9, 5000, {}}, why));
  CHECK(in.add(bulk_chunk{10, 5000, std::vector<std::uint8_t>(600)}, why));
  CHECK_FALSE(in.add(bulk_chunk{11, 5000, std::vector<std::uint8_t>(600)}, why)); // 1200 > 1000 pending
  CHECK(why.find("more than 1000 bytes pending") != std::string::npos);
  CHECK(in.pending_bytes() == 600);
  CHECK_FALSE(in.take(10, why)); // incomplete: refused and forgotten
  CHECK(why.find("600 of 5000 bytes") != std::string::npos);
  CHECK(in.pending_bytes() == 0);
  // Senders: one cannot add to another's transfer, and a gone sender's partial transfers go.
  CHECK(in.add(bulk_chunk{20, 900, std::vector<std::uint8_t>(300)}, why, 1));
  CHECK(in.add(bulk_chunk{21, 900, std::vector<std::uint8_t>(300)}, why, 2));
  CHECK_FALSE(in.add(bulk_chunk{20, 900, std::vector<std::uint8_t>(300)}, why, 2));
  CHECK(why.find("another sender's") != std::string::npos);
  CHECK(in.pending_bytes() == 300);
  in.drop(2);
  CHECK(in.pending_bytes() == 0);
  CHECK_FALSE(in.take(21, why));
  CHECK(why.find("never arrived") != std::string::npos);
}

TEST_CASE("bulk transfer: transfers share one window, and dropping a destination frees its share, others go on", "[bulk]") {
  bulk_out out([] { return 0.0; });
  int to_a = 0, to_b = 0, finished = 0;
  constexpr int first = int(bulk_out::initial_window_bytes / bulk_out::min_chunk_bytes); // 4
  out.start(1, random_bytes(5u << 20, 2), [&](bulk_chunk) { ++to_a; }, [&](std::uint64_t) { ++finished; });
  const auto b = out.start(2, random_bytes(5u << 20, 3), [&](bulk_chunk) { ++to_b; }, [&](std::uint64_t) { ++finished; });
  CHECK(to_a == first); // the window is full: b waits
  CHECK(to_b == 0);
  out.drop(1);
  CHECK(out.transfers() == 1);
  CHECK(to_b == first); // a's share went to b
  out.on_ack(bulk_ack{b, first * bulk_out::min_chunk_bytes});
  CHECK(out.window() == 2 * bulk_out::initial_window_bytes); // acked at once: grown by what was acked
  CHECK(out.chunk() == 2 * bulk_out::min_chunk_bytes);          // a quarter of it
  CHECK(to_b == 2 * first);
  CHECK(to_a == first);
  CHECK(finished == 0);
  out.on_ack(bulk_ack{12345, 1}); // unknown: ignored
  CHECK(out.transfers() == 1);
}

TEST_CASE("bulk transfer: actors with one id on two nodes are two destinations, and dropping one keeps the other's",
          "[bulk]") {
  // Each node spawns its actors in the same order, so the agent on every node had the same id:
  // std::hash<caf::actor_addr> (the id alone) made them one destination.
  caf::actor_system_config cfg_a, cfg_b;
  cfg_a.load<caf::io::middleman>();
  cfg_b.load<caf::io::middleman>();
  caf::actor_system node_a{cfg_a}, node_b{cfg_b};
  const auto idle = [] { return caf::behavior{[](int) {}}; };
  const caf::actor a = node_a.spawn(idle), b = node_b.spawn(idle);
  REQUIRE(a.id() == b.id());
  REQUIRE(a.node() != b.node());
  CHECK(std::hash<caf::actor_addr>{}(a.address()) == std::hash<caf::actor_addr>{}(b.address())); // the collision
  CHECK(actor_key(a.address()) != actor_key(b.address()));
  CHECK(actor_key(a.address()) == actor_key(caf::actor_cast<caf::actor_addr>(a)));
  CHECK(actor_key(caf::actor_addr{}) == 0);

  bulk_out out([] { return 0.0; });
  int to_a = 0, to_b = 0, finished_b = 0;
  out.start(actor_key(a.address()), random_bytes(1u << 20, 4), [&](bulk_chunk) { ++to_a; }, [](std::uint64_t) {});
  const auto tb = out.start(actor_key(b.address()), random_bytes(1u << 20, 5), [&](bulk_chunk) { ++to_b; },
                            [&](std::uint64_t) { ++finished_b; });
  out.drop(actor_key(a.address())); // a is lost
  CHECK(out.transfers() == 1);
  CHECK(out.sending_to(actor_key(b.address())));
  for (int round = 0; finished_b == 0 && round < 1000; ++round) out.on_ack(bulk_ack{tb, 1u << 20}); // all that was sent
  CHECK(finished_b == 1); // b's goes on to its end
  anon_send_exit(a, caf::exit_reason::user_shutdown);
  anon_send_exit(b, caf::exit_reason::user_shutdown);
}

TEST_CASE("bulk transfer: a scene part's, ring update's and buddy set's blocks round trip through bytes", "[bulk]") {
  scene_part p;
  p.own = some_block(5000, 4);
  p.exact_masks = some_block(3000, 5);
  p.masks.positions = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  p.masks.triangles = {0, 1, 2};
  p.masks.fragments = {4};
  p.masks.offsets = {0, 1};
  const scene_part copy = p;
  const auto bytes = take_blocks(p);
  CHECK(p.own.face_ids.empty());
  CHECK(p.exact_masks.positions.empty());
  CHECK(p.masks.triangles.empty());
  CHECK(bytes.size() > bulk_out::chunk_bytes);
  REQUIRE(restore_blocks(p, bytes));
  CHECK(p.own.face_ids == copy.own.face_ids);
  CHECK(p.own.positions == copy.own.positions);
  CHECK(p.own.normals == copy.own.normals);
  CHECK(p.own.triangles == copy.own.triangles);
  CHECK(p.own.fragments == copy.own.fragments);
  CHECK(p.exact_masks.positions == copy.exact_masks.positions);
  CHECK(p.masks.positions == copy.masks.positions);
  CHECK(p.masks.offsets == copy.masks.offsets);
  auto cut = bytes;
  cut.pop_back();
  CHECK_FALSE(restore_blocks(p, cut));
  auto more = bytes;
  more.push_back(0);
  CHECK_FALSE(restore_blocks(p, more));

  buddy_set b; // travels packed: its bytes are the packed block's, moved out and back
  b.block = pack_block(some_block(100, 6));
  const auto packed = b.block.bytes;
  const auto bb = take_blocks(b);
  CHECK(bb == packed);
  CHECK(b.block.bytes.empty());
  REQUIRE(restore_blocks(b, bb));
  CHECK(unpack_block(b.block).positions == some_block(100, 6).positions);
  ring_update u;
  u.extra = some_block(10, 7);
  const auto ub = take_blocks(u);
  REQUIRE(restore_blocks(u, ub));
  CHECK(u.extra.triangles == some_block(10, 7).triangles);
  CHECK_FALSE(restore_blocks(u, bb)); // a buddy set's bytes are not a ring update's
}

TEST_CASE("bulk transfer: one destination's transfers go out in the order started, an empty one waits its turn, "
          "other destinations are not held up", "[bulk]") {
  bulk_out out([] { return 0.0; });
  bulk_in in(64u << 20);
  std::deque<bulk_chunk> wire;        // sent, not yet received
  std::vector<std::string> log;        // what was sent, in order
  auto sender = [&](std::string name) { return [&, name](bulk_chunk c) { log.push_back(name + " chunk"), wire.push_back(std::move(c)); }; };
  auto finisher = [&](std::string name) { return [&log, name](std::uint64_t) { log.push_back(name + " message"); }; };
  // An empty transfer to an idle destination finishes at once.
  out.start(9, {}, sender("idle"), finisher("idle"));
  REQUIRE(log == std::vector<std::string>{"idle message"});
  CHECK(out.transfers() == 0);
  CHECK_FALSE(out.sending_to(9));
  log.clear();
  out.start(1, random_bytes(600'000, 4), sender("big"), finisher("big"));
  out.start(1, random_bytes(20'000, 5), sender("second"), finisher("second"));
  out.start(1, {}, sender("small"), finisher("small"));
  out.start(2, random_bytes(300'000, 6), sender("other"), finisher("other"));
  CHECK(out.sending_to(1));
  CHECK(out.sending_to(2));
  while (!wire.empty()) { // deliver and acknowledge each chunk
    bulk_chunk c = std::move(wire.front());
    wire.pop_front();
    std::string why;
    const auto ack = in.add(c, why);
    REQUIRE(ack);
    out.on_ack(*ack);
  }
  CHECK_FALSE(out.sending_to(1));
  CHECK(out.transfers() == 0);
  std::vector<std::string> to_1;
  std::size_t other_before_big_done = 0;
  bool big_done = false;
  for (const auto& e : log) {
    if (e.rfind("other", 0) == 0) other_before_big_done += !big_done && e == "other chunk";
    else to_1.push_back(e);
    big_done |= e == "big message";
  }
  CHECK(other_before_big_done > 0); // destination 2 shared the window meanwhile
  // big's chunks and message, then second's, then small's message: nothing overtakes.
  const auto big_chunks = std::size_t(std::count(to_1.begin(), to_1.end(), "big chunk"));
  CHECK(big_chunks >= 600'000 / bulk_out::chunk_bytes);
  std::vector<std::string> expected(big_chunks, "big chunk");
  expected.push_back("big message");
  while (expected.size() < to_1.size() - 2) expected.push_back("second chunk");
  expected.push_back("second message");
  expected.push_back("small message");
  CHECK(to_1 == expected);
}

TEST_CASE("bulk transfer: made transfers go one at a time in the order started, at most two made at once, "
          "each arriving exact, and a dropped one is not sent", "[bulk]") {
  bulk_out out([] { return 0.0; });
  bulk_in in(64u << 20);
  std::deque<bulk_chunk> wire;
  std::vector<std::uint64_t> order; // the transfer of each chunk sent, in order
  std::map<std::uint64_t, std::string> name_of;
  std::vector<std::string> finished;
  std::atomic<int> making{0}, most{0}, made{0};
  const auto maker = [&](std::size_t n, std::uint64_t seed) {
    return [&, n, seed] {
      const int now = ++making;
      for (int m = most; now > m && !most.compare_exchange_weak(m, now);) {
      }
      auto bytes = random_bytes(n, seed);
      ++made;
      --making;
      return bytes;
    };
  };
  const auto sender = [&](bulk_chunk c) {
    order.push_back(c.transfer);
    wire.push_back(std::move(c));
  };
  const auto finisher = [&](std::string name) { return [&finished, name](std::uint64_t) { finished.push_back(name); }; };
  // Four parts to four destinations, one small message behind the second (its own destination's
  // order holds), and a fifth part whose destination goes away before its turn.
  const std::uint64_t a = out.start_made(1, maker(300'000, 1), sender, finisher("a"));
  const std::uint64_t b = out.start_made(2, maker(200'000, 2), sender, finisher("b"));
  out.start(2, {}, sender, finisher("after b"));
  const std::uint64_t c = out.start_made(3, maker(250'000, 3), sender, finisher("c"));
  out.start_made(5, maker(100'000, 5), sender, finisher("dropped"));
  const std::uint64_t d = out.start_made(4, maker(150'000, 4), sender, finisher("d"));
  name_of = {{a, "a"}, {b, "b"}, {c, "c"}, {d, "d"}};
  out.drop(5);
  std::map<std::uint64_t, std::vector<std::uint8_t>> got;
  while (!wire.empty()) {
    bulk_chunk ch = std::move(wire.front());
    wire.pop_front();
    std::string why;
    const auto ack = in.add(ch, why);
    REQUIRE(ack);
    if (ack->received == ch.total) {
      auto bytes = in.take(ch.transfer, why);
      REQUIRE(bytes);
      got[ch.transfer] = std::move(*bytes);
    }
    out.on_ack(*ack);
  }
  CHECK(out.transfers() == 0);
  CHECK(most <= 2);
  CHECK(made <= 5); // the dropped one may have been made already, never sent
  CHECK(finished == std::vector<std::string>{"a", "b", "after b", "c", "d"});
  // One at a time: every chunk of a before any of b, and so on.
  std::vector<std::string> runs;
  for (auto id : order)
    if (runs.empty() || runs.back() != name_of.at(id)) runs.push_back(name_of.at(id));
  CHECK(runs == std::vector<std::string>{"a", "b", "c", "d"});
  CHECK(got[a] == random_bytes(300'000, 1));
  CHECK(got[b] == random_bytes(200'000, 2));
  CHECK(got[c] == random_bytes(250'000, 3));
  CHECK(got[d] == random_bytes(150'000, 4));
}
