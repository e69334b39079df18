// udp_node: the member_list over sealed UDP datagrams on loopback (ephemeral ports, fast options).
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "actors/gossip/udp_node.hpp"

using namespace ecove::gossip;
using namespace ecove::security;
using clk = std::chrono::steady_clock;
using namespace std::chrono_literals;

namespace {

keyring ring_of(const cluster_key& k) { return keyring(cluster_key::from_text(k.to_text())); }

// Polls `pred` every 5 ms until it holds or `limit` has passed.
template <class Pred>
bool wait_until(Pred pred, clk::duration limit) {
  const auto end = clk::now() + limit;
  while (!pred()) {
    if (clk::now() > end) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

struct seen {
  event ev;
  clk::time_point at;
};

// One node and the events it reported, with the time each was reported.
struct peer {
  std::mutex mu;
  std::vector<seen> events;
  std::unique_ptr<udp_node> node; // declared last: destroyed (thread stopped) before `events`

  peer(const keyring& keys, std::uint64_t meta = 0, std::uint16_t port = 0, node_clocks clocks = {}) {
    node = std::make_unique<udp_node>(keys, "127.0.0.1", port, options::fast(), meta, std::move(clocks));
    node->start([this](const event& e) {
      std::lock_guard lock(mu);
      events.push_back({e, clk::now()});
    });
  }
  // When this peer first reported `what` about `about` at or after `since`.
  std::optional<clk::time_point> first(event::kind what, node_id about, clk::time_point since) {
    std::lock_guard lock(mu);
    for (const seen& s : events)
      if (s.ev.what == what && s.ev.node == about && s.at >= since) return s.at;
    return std::nullopt;
  }
  std::optional<member_info> member(node_id id) const {
    for (const member_info& m : node->members())
      if (m.id == id) return m;
    return std::nullopt;
  }
  bool sees_alive(node_id id) const {
    auto m = member(id);
    return m && m->state == member_state::alive;
  }
};

struct cluster {
  keyring keys;
  std::vector<std::unique_ptr<peer>> peers;

  cluster(const cluster_key& key, int n) : keys(ring_of(key)) {
    for (int i = 0; i < n; ++i) peers.push_back(std::make_unique<peer>(keys));
    const std::uint16_t seed_port = static_cast<std::uint16_t>(peers[0]->node->id());
    for (int i = 1; i < n; ++i) peers[i]->node->join("127.0.0.1", seed_port);
  }
  udp_node& node(int i) { return *peers[i]->node; }
  // Every node but `except` sees every other node but `except` alive.
  bool converged(int except = -1) const {
    for (std::size_t i = 0; i < peers.size(); ++i)
      for (std::size_t j = 0; j < peers.size(); ++j)
        if (i != j && int(i) != except && int(j) != except && !peers[i]->sees_alive(peers[j]->node->id()))
          return false;
    return true;
  }
};

// A plain UDP socket on 127.0.0.1, for crafted and captured datagrams.
struct raw_socket {
  int fd;
  node_id id;
  raw_socket() : fd(::socket(AF_INET, SOCK_DGRAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    REQUIRE(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0);
    id = address_id(ntohl(a.sin_addr.s_addr), ntohs(a.sin_port));
  }
  ~raw_socket() { ::close(fd); }
  void send_to(node_id to, const std::vector<std::uint8_t>& bytes) const {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(static_cast<std::uint32_t>(to >> 16));
    a.sin_port = htons(static_cast<std::uint16_t>(to));
    REQUIRE(::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<sockaddr*>(&a), sizeof a) ==
            static_cast<ssize_t>(bytes.size()));
  }
  std::optional<std::vector<std::uint8_t>> receive(int timeout_ms) const {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return std::nullopt;
    std::vector<std::uint8_t> b(65536);
    const ssize_t n = ::recv(fd, b.data(), b.size(), 0);
    if (n < 0) return std::nullopt;
    b.resize(static_cast<std::size_t>(n));
    return b;
  }
};

std::vector<std::uint8_t> random_bytes(std::size_t n, std::mt19937& rng) {
  std::vector<std::uint8_t> b(n);
  for (auto& x : b) x = static_cast<std::uint8_t>(rng());
  return b;
}

long ms_between(clk::time_point a, clk::time_point b) {
  return static_cast<long>(std::chrono::duration_cast<std::chrono::milliseconds>(b - a).count());
}

} // namespace

TEST_CASE("udp_node: ids are IPv4 addresses and metadata packs a role", "[gossip][gossip_udp]") {
  REQUIRE(address_id("10.1.2.3", 4242) == (node_id{0x0a010203} << 16 | 4242));
  REQUIRE(address_id("localhost", 7) == address_id(0x7f000001, 7));
  REQUIRE(address_text(address_id("192.168.0.17", 65535)) == "192.168.0.17:65535");
  REQUIRE_THROWS_WITH(address_id("my-host", 1), Catch::Contains("my-host"));
  const std::uint64_t m = pack_metadata(role::compositor, (std::uint64_t{1} << 60) + 5);
  REQUIRE(role_of(m) == role::compositor);
  REQUIRE(version_of(m) == 5); // the version keeps its low 56 bits
  REQUIRE(role_of(pack_metadata(2, 9)) == role::agent);
  const keyring keys(cluster_key::generate());
  REQUIRE_THROWS_WITH(udp_node(keys, "not-an-ip", 0, options::fast(), 0), Catch::Contains("not-an-ip:0"));
}

TEST_CASE("udp_node: four nodes join through node 0 and metadata spreads", "[gossip][gossip_udp]") {
  cluster c(cluster_key::generate(), 4);
  REQUIRE(wait_until([&] { return c.converged(); }, 2s));

  const auto t = clk::now();
  const std::uint64_t meta = pack_metadata(role::agent, 42);
  c.node(1).set_metadata(meta);
  const node_id one = c.node(1).id();
  REQUIRE(wait_until(
      [&] {
        auto m = c.peers[3]->member(one);
        return c.peers[3]->first(event::metadata_changed, one, t) && m && m->owner_set_version == meta;
      },
      2s));
  const auto s = c.node(3).stats();
  CHECK(s.packets_in > 0);
  CHECK(s.packets_out > 0);
  CHECK(s.bytes_in >= s.packets_in * wire::min_bytes);
  CHECK(s.drops.total() == 0);
  CHECK(s.spoofed == 0);
  CHECK(s.undecodable == 0);
}

TEST_CASE("udp_node: a paused node is failed, and refutes when it resumes", "[gossip][gossip_udp]") {
  cluster c(cluster_key::generate(), 4);
  REQUIRE(wait_until([&] { return c.converged(); }, 2s));
  const node_id frozen = c.node(3).id();

  const auto paused_at = clk::now();
  c.node(3).pause(true);
  REQUIRE(wait_until(
      [&] {
        for (int i = 0; i < 3; ++i)
          if (!c.peers[i]->first(event::failed, frozen, paused_at)) return false;
        return true;
      },
      2s));
  long worst = 0;
  for (int i = 0; i < 3; ++i) {
    const long ms = ms_between(paused_at, *c.peers[i]->first(event::failed, frozen, paused_at));
    std::printf("gossip_udp: paused node failed at node %d after %ld ms\n", i, ms);
    worst = std::max(worst, ms);
  }
  REQUIRE(worst < 2000);

  const auto resumed_at = clk::now();
  c.node(3).pause(false);
  REQUIRE(wait_until(
      [&] {
        for (int i = 0; i < 3; ++i)
          if (!c.peers[i]->first(event::alive, frozen, resumed_at) && !c.peers[i]->first(event::joined, frozen, resumed_at))
            return false;
        return c.converged();
      },
      2s));
  std::printf("gossip_udp: resumed node alive again everywhere after %ld ms\n", ms_between(resumed_at, clk::now()));
}

TEST_CASE("udp_node: a destroyed node is failed", "[gossip][gossip_udp]") {
  cluster c(cluster_key::generate(), 4);
  REQUIRE(wait_until([&] { return c.converged(); }, 2s));
  const node_id gone = c.node(3).id();
  const auto killed_at = clk::now();
  c.peers[3]->node.reset(); // no goodbye, like kill -9
  REQUIRE(wait_until(
      [&] {
        for (int i = 0; i < 3; ++i)
          if (!c.peers[i]->first(event::failed, gone, killed_at)) return false;
        return true;
      },
      2s));
  for (int i = 0; i < 3; ++i)
    std::printf("gossip_udp: destroyed node failed at node %d after %ld ms\n", i,
                ms_between(killed_at, *c.peers[i]->first(event::failed, gone, killed_at)));
  for (int i = 0; i < 3; ++i) CHECK(c.peers[i]->member(gone)->state == member_state::dead);
}

TEST_CASE("udp_node: a node with another cluster key cannot join", "[gossip][gossip_udp]") {
  cluster c(cluster_key::generate(), 3);
  REQUIRE(wait_until([&] { return c.converged(); }, 2s));
  const keyring other_keys(cluster_key::generate());
  peer outsider(other_keys);
  outsider.node->join("127.0.0.1", static_cast<std::uint16_t>(c.node(0).id()));

  // Its join is retried every probe interval: wait for several of them to be dropped.
  REQUIRE(wait_until([&] { return c.node(0).stats().drops.unknown_key >= 3; }, 2s));
  REQUIRE(outsider.node->members().size() == 1); // itself only
  {
    std::lock_guard lock(outsider.mu);
    REQUIRE(outsider.events.empty());
  }
  for (int i = 0; i < 3; ++i) REQUIRE_FALSE(c.peers[i]->member(outsider.node->id()));
  const auto d = c.node(0).stats().drops;
  REQUIRE(d.unknown_key + d.forged_or_tampered > 0);
  REQUIRE(outsider.node->stats().packets_in == 0); // nobody answered
  REQUIRE(c.converged());
}

TEST_CASE("udp_node: crafted and spoofed datagrams are dropped and counted", "[gossip][gossip_udp]") {
  const cluster_key key = cluster_key::generate();
  cluster c(key, 3);
  REQUIRE(wait_until([&] { return c.converged(); }, 2s));
  const auto start = clk::now();
  udp_node& target = c.node(0);
  const node_id one = c.node(1).id(), two = c.node(2).id();
  raw_socket raw;
  std::mt19937 rng(7);

  raw.send_to(target.id(), random_bytes(10, rng)); // truncated
  std::vector<std::uint8_t> forged = random_bytes(200, rng);
  forged[0] = wire::magic;
  forged[1] = wire::version;
  const auto& kid = c.keys.primary().id().bytes;
  std::copy(kid.begin(), kid.end(), forged.begin() + wire::key_id_at); // a known key, a wrong tag
  raw.send_to(target.id(), forged);

  // Sealed with the cluster key by the raw socket's own id, but speaking for node 1: "node 2 is dead".
  const keyring keys = ring_of(key);
  sealer as_raw(keys, raw.id, 1);
  message lie;
  lie.type = message_type::gossip;
  lie.from = one;
  lie.gossip.push_back({member_state::dead, two, 1000, 0, one});
  raw.send_to(target.id(), as_raw.seal(encode(lie)));
  // Sealed and sent in the name of a member at another address (port 1), asking to join.
  const node_id fake = address_id("127.0.0.1", 1);
  sealer as_fake(keys, fake, 1);
  message join;
  join.type = message_type::join;
  join.from = fake;
  join.state.push_back({member_state::alive, fake, 0, 0, fake});
  raw.send_to(target.id(), as_fake.seal(encode(join)));
  // Sealed correctly, but not a message.
  raw.send_to(target.id(), as_raw.seal(random_bytes(5, rng)));

  REQUIRE(wait_until(
      [&] {
        const auto s = target.stats();
        return s.drops.truncated == 1 && s.drops.forged_or_tampered == 1 && s.spoofed == 2 && s.undecodable == 1;
      },
      1s));
  std::this_thread::sleep_for(300ms); // membership would have reacted by now
  REQUIRE_FALSE(c.peers[0]->first(event::failed, two, start));
  REQUIRE_FALSE(c.peers[0]->first(event::suspected, two, start));
  REQUIRE_FALSE(c.peers[0]->member(fake));
  REQUIRE_FALSE(c.peers[0]->member(raw.id));
  REQUIRE(c.converged());
  const auto s = target.stats();
  CHECK(s.drops.total() == 2);
  CHECK(s.spoofed == 2);
}

TEST_CASE("udp_node: a replayed datagram is dropped", "[gossip][gossip_udp]") {
  const keyring keys(cluster_key::generate());
  peer a(keys), b(keys);
  raw_socket raw;
  a.node->join("127.0.0.1", static_cast<std::uint16_t>(raw.id)); // a's join comes to the raw socket
  const auto captured = raw.receive(1000);
  REQUIRE(captured);
  const auto before = b.node->stats();
  raw.send_to(b.node->id(), *captured); // opens, but comes from the wrong address: spoofed
  raw.send_to(b.node->id(), *captured); // opens no more: replayed
  REQUIRE(wait_until([&] { return b.node->stats().packets_in >= before.packets_in + 2; }, 1s));
  const auto s = b.node->stats();
  REQUIRE(s.spoofed == before.spoofed + 1);
  REQUIRE(s.drops.replayed == before.drops.replayed + 1);
  REQUIRE(s.drops.total() == before.drops.total() + 1);
  REQUIRE(b.node->members().size() == 1);
}

TEST_CASE("udp_node: a node that leaves is reported left", "[gossip][gossip_udp]") {
  cluster c(cluster_key::generate(), 3);
  REQUIRE(wait_until([&] { return c.converged(); }, 2s));
  const node_id leaver = c.node(2).id();
  const auto left_at = clk::now();
  c.node(2).leave(); // returns once "left" has gone out the retransmit limit's times
  c.peers[2]->node.reset();
  REQUIRE(wait_until(
      [&] { return c.peers[0]->first(event::left, leaver, left_at) && c.peers[1]->first(event::left, leaver, left_at); },
      1s));
  REQUIRE_FALSE(c.peers[0]->first(event::failed, leaver, left_at));
}

TEST_CASE("udp_node: a datagram names its recipient, sealed: one meant for another member is refused", "[gossip][gossip_udp]") {
  const cluster_key key = cluster_key::generate();
  const keyring keys = ring_of(key);
  peer a(keys), b(keys);
  raw_socket raw; // a key holder speaking for itself, from its own address
  sealer as_raw(keys, raw.id, 1);
  message ping;
  ping.type = message_type::ping;
  ping.from = raw.id;
  ping.target = b.node->id();
  ping.seq = 7;
  ping.to = a.node->id(); // recorded on its way to a, replayed to b
  raw.send_to(b.node->id(), as_raw.seal(encode(ping)));
  REQUIRE(wait_until([&] { return b.node->stats().misdirected == 1; }, 2s));
  CHECK_FALSE(raw.receive(200)); // no ack
  ping.to = b.node->id();
  raw.send_to(b.node->id(), as_raw.seal(encode(ping)));
  const auto ack = raw.receive(2000);
  REQUIRE(ack);
  CHECK(b.node->stats().misdirected == 1);
  CHECK(b.node->stats().spoofed == 0);
}

TEST_CASE("udp_node: 60 members converge, every push-pull split into datagrams within max_packet_bytes", "[gossip][gossip_udp]") {
  const cluster_key key = cluster_key::generate();
  cluster c(key, 60); // one datagram holds (1400 - 42) / 29 = 46 members' state
  REQUIRE(wait_until([&] { return c.converged(); }, 30s));
  std::uint64_t largest = 0;
  for (int i = 0; i < 60; ++i) largest = std::max(largest, c.node(i).stats().largest_out);
  CHECK(largest <= options::fast().max_packet_bytes + wire::min_bytes);
  CHECK(largest > options::fast().max_packet_bytes - update_bytes); // full parts were sent
}

TEST_CASE("udp_node: two members whose steady clocks are 1000 s apart measure the offset from pings, within its bound",
          "[gossip][gossip_udp][clock]") {
  // b's clock reads a's + 1000 s, as a process in `unshare --time --monotonic 1000` would.
  constexpr std::int64_t skew = 1'000'000'000'000;
  const auto steady = [] { return std::chrono::duration_cast<std::chrono::nanoseconds>(clk::now().time_since_epoch()).count(); };
  const keyring keys(cluster_key::generate());
  peer a(keys);
  peer b(keys, 0, 0, {[=] { return steady() + skew; }, {}});
  b.node->join("127.0.0.1", static_cast<std::uint16_t>(a.node->id()));
  // Probes every 100 ms each way: after a few the bound is well under a millisecond.
  REQUIRE(wait_until(
      [&] {
        const auto ab = a.node->clock_offset(b.node->id()), ba = b.node->clock_offset(a.node->id());
        return ab && ba && ab->samples >= 3 && ba->samples >= 3;
      },
      5s));
  const auto ab = *a.node->clock_offset(b.node->id()), ba = *b.node->clock_offset(a.node->id());
  std::printf("gossip_udp: offset of b at a %.6f ms off the truth (bound %.3f ms, rtt %.3f ms, %zu samples); of a at b "
              "%.6f ms off (bound %.3f ms)\n",
              double(ab.offset_ns - skew) * 1e-6, double(ab.error_ns) * 1e-6, double(ab.rtt_ns) * 1e-6, ab.samples,
              double(ba.offset_ns + skew) * 1e-6, double(ba.error_ns) * 1e-6);
  CHECK(std::llabs(ab.offset_ns - skew) <= ab.error_ns);
  CHECK(std::llabs(ba.offset_ns + skew) <= ba.error_ns);
  CHECK(ab.error_ns < 50'000'000); // a loaded 2-core machine: well under 50 ms, typically ~0.1 ms
  CHECK(a.node->clock_offset(a.node->id())->offset_ns == 0);
  CHECK(a.node->stats().round_trips >= 3);
  CHECK(a.node->stats().bad_stamps == 0);
  // A stamp of b's converted to a's clock lands at a's now, within the bound plus the time between the two reads.
  const std::int64_t b_now = b.node->steady_ns(), a_now = a.node->steady_ns();
  CHECK(std::llabs(ab.to_local(b_now) - a_now) <= ab.error_ns + 5'000'000);
}

TEST_CASE("udp_node: a member restarted with its wall clock 30 s behind is accepted alive, and nobody is declared dead",
          "[gossip][gossip_udp]") {
  const keyring keys(cluster_key::generate());
  const auto wall = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  };
  peer a(keys), b(keys);
  auto c = std::make_unique<peer>(keys);
  const auto seed = static_cast<std::uint16_t>(a.node->id());
  b.node->join("127.0.0.1", seed);
  c->node->join("127.0.0.1", seed);
  const node_id cid = c->node->id();
  REQUIRE(wait_until([&] { return a.sees_alive(cid) && b.sees_alive(cid) && c->sees_alive(a.node->id()) && c->sees_alive(b.node->id()); }, 3s));
  const std::uint32_t former = c->node->incarnation();
  const std::uint16_t former_boot = c->node->boot_id();

  // Crash and restart at once at the same address, the wall clock 30 s behind: the first
  // incarnation is 300 below the former's, and (before issue 14) so was the sealer's.
  const auto restarted_at = clk::now();
  c.reset();
  c = std::make_unique<peer>(keys, 0, static_cast<std::uint16_t>(cid), node_clocks{{}, [=] { return wall() - 30'000'000'000; }});
  REQUIRE(c->node->id() == cid);
  const std::uint32_t started = c->node->incarnation();
  CHECK(started + 250 < former);
  CHECK(!c->node->joined());
  c->node->join("127.0.0.1", seed);
  REQUIRE(wait_until([&] { return c->node->joined(); }, 2s));
  // The join_reply named its former self: it out-bids it before anyone needs to ask.
  CHECK(c->node->incarnation() > former);
  REQUIRE(wait_until(
      [&] {
        const auto at_a = a.member(cid), at_b = b.member(cid);
        return at_a && at_b && at_a->state == member_state::alive && at_b->state == member_state::alive &&
               at_a->incarnation > former && at_b->incarnation > former;
      },
      2s));
  std::this_thread::sleep_for(1500ms); // ~15 probe periods: time enough for a false death to show
  for (peer* p : {&a, &b, c.get()})
    for (node_id n : {a.node->id(), b.node->id(), cid}) CHECK_FALSE(p->first(event::failed, n, restarted_at));
  CHECK(a.sees_alive(cid));
  CHECK(b.sees_alive(cid));
  CHECK(c->sees_alive(a.node->id()));
  CHECK(a.node->stats().drops.stale_incarnation == 0);
  CHECK(b.node->stats().drops.stale_incarnation == 0);
  std::printf("gossip_udp: restarted member (boot %u -> %u) started at incarnation %u, former %u, now %u\n", former_boot,
              c->node->boot_id(), started, former, c->node->incarnation());
}
