#include <catch2/catch.hpp>

#include <algorithm>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <vector>

#include "actors/gossip/membership.hpp"

using namespace ecove::gossip;

namespace {

// Several member_lists and an in-test network on explicit time, in 1 ms steps: every message
// goes through encode/decode, waits a random 1..3 ms (plus a per-sender extra delay), may be
// lost, and is dropped at crashed members and across cut links. Members are ticked only at
// their next_deadline(), so a wrong deadline stalls the protocol and the tests see it.
struct net {
  struct flight {
    time_ms at;
    std::uint64_t order;
    node_id from, to;
    std::vector<std::uint8_t> bytes;
    bool operator>(const flight& o) const { return at != o.at ? at > o.at : order > o.order; }
  };
  struct seen {
    node_id observer;
    event ev;
  };

  options opt;
  std::map<node_id, member_list> nodes;
  std::vector<flight> flights; // a min-heap on (at, order)
  std::uint64_t order = 0;
  std::mt19937_64 rng;
  double loss = 0;
  std::set<node_id> down;
  std::set<std::pair<node_id, node_id>> cut; // (a, b) with a < b: no messages either way
  std::map<node_id, time_ms> extra_delay;    // a slow sender
  std::vector<seen> events;
  time_ms now = 0;
  std::size_t sent = 0, decoded = 0;

  explicit net(options o, std::uint64_t seed = 1) : opt(o), rng(seed) {}

  member_list& add(node_id id) { return nodes.emplace(id, member_list(id, opt, rng())).first->second; }
  member_list& at(node_id id) { return nodes.at(id); }

  bool link_cut(node_id a, node_id b) const { return cut.count({std::min(a, b), std::max(a, b)}) > 0; }
  void partition(node_id a, bool on) {
    for (const auto& [id, _] : nodes)
      if (id != a) {
        if (on) cut.insert({std::min(a, id), std::max(a, id)});
        else cut.erase({std::min(a, id), std::max(a, id)});
      }
  }

  void post(node_id from, std::vector<outgoing> outs) {
    for (auto& o : outs) {
      ++sent;
      if (down.count(from) || std::uniform_real_distribution<double>(0, 1)(rng) < loss) continue;
      const auto it = extra_delay.find(from);
      const time_ms d = std::uniform_int_distribution<time_ms>(1, 3)(rng) + (it == extra_delay.end() ? 0 : it->second);
      flights.push_back({now + d, order++, from, o.to, encode(o.msg)});
      std::push_heap(flights.begin(), flights.end(), std::greater<>());
    }
  }
  void collect(node_id id) {
    for (const auto& e : at(id).take_events()) events.push_back({id, e});
  }
  void step() {
    while (!flights.empty() && flights.front().at <= now) {
      std::pop_heap(flights.begin(), flights.end(), std::greater<>());
      flight f = std::move(flights.back());
      flights.pop_back();
      if (down.count(f.to) || link_cut(f.from, f.to) || !nodes.count(f.to)) continue;
      const auto m = decode(f.bytes);
      REQUIRE(m); // everything a member sends must decode
      ++decoded;
      post(f.to, at(f.to).receive(*m, now));
      collect(f.to);
    }
    for (auto& [id, m] : nodes)
      if (!down.count(id) && m.next_deadline() <= now) {
        post(id, m.tick(now));
        collect(id);
      }
  }
  void run_until(time_ms t) {
    for (; now < t; ++now) step();
  }
  /// Run until pred() or t; true when pred() held.
  template <class P> bool run_until(time_ms t, P pred) {
    for (; now < t; ++now) {
      step();
      if (pred()) return true;
    }
    return pred();
  }

  /// Members 1..n, each joining through member 1, `gap` ms apart.
  void start(node_id n, time_ms gap = 10) {
    for (node_id id = 1; id <= n; ++id) add(id);
    for (node_id id = 2; id <= n; ++id) {
      at(id).join(1, now);
      run_until(now + gap);
    }
  }
  bool all_see(node_id subject, member_state s) const {
    for (const auto& [id, m] : nodes) {
      if (id == subject || down.count(id)) continue;
      const member_info* i = m.find(subject);
      if (!i || i->state != s) return false;
    }
    return true;
  }
  bool converged() const {
    for (const auto& [id, m] : nodes) {
      if (down.count(id)) continue;
      for (const auto& [other, _] : nodes)
        if (!m.find(other) || m.find(other)->state != member_state::alive) return false;
    }
    return true;
  }
  std::vector<seen> about(node_id subject, event::kind k) const {
    std::vector<seen> out;
    for (const auto& s : events)
      if (s.ev.node == subject && s.ev.what == k) out.push_back(s);
    return out;
  }
  std::size_t count(event::kind k) const {
    return static_cast<std::size_t>(std::count_if(events.begin(), events.end(), [&](const seen& s) { return s.ev.what == k; }));
  }
};

/// Gossip alone misses a member now and then in small clusters (retransmit_mult * ceil(log10(N+1))
/// = 4 sends per member at N = 8); the periodic push-pull repairs it within one interval.
time_ms convergence_bound(const options& o) { return 2 * o.push_pull_interval + 20 * o.gossip_interval; }

message gossip_from(node_id from, std::vector<member_update> updates) {
  message m;
  m.type = message_type::gossip;
  m.from = from;
  m.gossip = std::move(updates);
  return m;
}

} // namespace

TEST_CASE("gossip: memberlist's scalings", "[gossip]") {
  CHECK(suspicion_timeout(4, 1, 1000) == 4000);
  CHECK(suspicion_timeout(4, 10, 1000) == 4000);
  CHECK(suspicion_timeout(4, 100, 1000) == 8000);
  CHECK(suspicion_timeout(4, 1000, 1000) == 12000);
  CHECK(suspicion_timeout(4, 50, 1000) == 6792); // 4 * 1.698 (log10 50 to three decimals) s
  CHECK(retransmit_limit(4, 9) == 4);
  CHECK(retransmit_limit(4, 10) == 8);
  CHECK(retransmit_limit(4, 10000) == 20);
  CHECK(push_pull_scale(30000, 32) == 30000);
  CHECK(push_pull_scale(30000, 33) == 60000);
  CHECK(push_pull_scale(30000, 10000) == 300000);
  const options lan = options::lan();
  CHECK(lan.probe_interval == 1000);
  CHECK(lan.probe_timeout == 500);
  CHECK(lan.suspicion_mult == 4);
  CHECK(lan.retransmit_mult == 4);
  CHECK(lan.indirect_checks == 3);
  CHECK(lan.gossip_interval == 200);
  CHECK(lan.gossip_nodes == 3);
  CHECK(options::fast().probe_interval < lan.probe_interval);
}

TEST_CASE("gossip: joins through one seed converge, and everyone hears of everyone once", "[gossip]") {
  for (const options& opt : {options::fast(), options::lan()}) {
    net n(opt, 7);
    n.start(8);
    REQUIRE(n.run_until(n.now + convergence_bound(opt), [&] { return n.converged(); }));
    for (node_id id = 1; id <= 8; ++id) {
      CHECK(n.at(id).members().size() == 8);
      CHECK(n.at(id).live_members() == 8);
      std::set<node_id> joined;
      for (const auto& s : n.events)
        if (s.observer == id && s.ev.what == event::joined) CHECK(joined.insert(s.ev.node).second); // once each
      CHECK(joined.size() == 7);
      CHECK(!joined.count(id));
    }
    // Idle after convergence: probes only, no suspicion.
    n.run_until(n.now + 20 * opt.probe_interval);
    CHECK(n.count(event::suspected) == 0);
    CHECK(n.count(event::failed) == 0);
  }
}

TEST_CASE("gossip: a crashed member is found failed by all, fast profile under 1 s for 8 members", "[gossip]") {
  const options opt = options::fast();
  for (std::uint64_t seed : {1, 2, 3, 4, 5}) {
    net n(opt, seed);
    n.start(8);
    REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
    n.run_until(n.now + 500);
    const time_ms crash = n.now;
    n.down.insert(5);
    REQUIRE(n.run_until(crash + 5000, [&] { return n.all_see(5, member_state::dead); }));
    const auto failed = n.about(5, event::failed);
    REQUIRE(failed.size() == 7); // each survivor once
    time_ms first = failed.front().ev.at, last = first;
    for (const auto& s : failed) {
      first = std::min(first, s.ev.at);
      last = std::max(last, s.ev.at);
    }
    // Not before a whole probe period plus the suspicion timeout (2 * max(1, log10 8) periods)...
    CHECK(first - crash >= opt.probe_interval + suspicion_timeout(opt.suspicion_mult, 8, opt.probe_interval) - 5);
    // ...and everyone within the promised second.
    CHECK(last - crash < 1000);
    // Nobody else is declared anything.
    for (const auto& s : n.events)
      if (s.ev.what == event::failed || s.ev.what == event::suspected) CHECK(s.ev.node == 5);
    CHECK(n.at(1).live_members() == 7);
  }
}

TEST_CASE("gossip: Lifeguard confirmations bring a lan suspicion down from max towards min", "[gossip]") {
  const options opt = options::lan();
  net n(opt, 11);
  n.start(8);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  n.run_until(n.now + 3000);
  const time_ms crash = n.now;
  n.down.insert(3);
  REQUIRE(n.run_until(crash + 60000, [&] { return n.all_see(3, member_state::dead); }));
  const time_ms min = suspicion_timeout(opt.suspicion_mult, 8, opt.probe_interval); // 4 s
  const time_ms max = opt.suspicion_max_timeout_mult * min;                           // 24 s
  // Earliest suspicion and failure anywhere.
  time_ms first_suspect = INT64_MAX, first_failed = INT64_MAX;
  for (const auto& s : n.about(3, event::suspected)) first_suspect = std::min(first_suspect, s.ev.at);
  for (const auto& s : n.about(3, event::failed)) first_failed = std::min(first_failed, s.ev.at);
  CHECK(first_failed - first_suspect >= min);
  CHECK(first_failed - first_suspect < max / 2); // without confirmations it would be max
  CHECK(n.about(3, event::failed).size() == 7);
}

TEST_CASE("gossip: a slow member is suspected, refutes with a higher incarnation, and never dies", "[gossip]") {
  const options opt = options::lan();
  net n(opt, 5);
  n.start(8);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  // Member 3 answers 1.5 s late: every probe of it misses its period, but its refutation arrives
  // well within the 4 s minimum suspicion.
  n.extra_delay[3] = 1500;
  n.run_until(n.now + 20000);
  n.extra_delay.erase(3);
  n.run_until(n.now + 10000);
  CHECK(!n.about(3, event::suspected).empty());
  const auto refuted = n.about(3, event::alive);
  REQUIRE(!refuted.empty());
  for (const auto& s : refuted) CHECK(s.ev.incarnation >= 1);
  CHECK(n.about(3, event::failed).empty());
  const std::uint32_t inc = n.at(3).find(3)->incarnation;
  CHECK(inc >= 1);
  for (const auto& [id, m] : n.nodes) {
    CHECK(m.find(3)->state == member_state::alive);
    CHECK(m.find(3)->incarnation == inc);
  }
  // Nobody else was blamed for 3's slowness: the relays' nacks cleared them (Lifeguard).
  CHECK(n.count(event::failed) == 0);
}

TEST_CASE("gossip: fast profile, a member whose own packets leave 250 ms late (its link full) accuses others, and no one "
          "dies on its word alone",
          "[gossip]") {
  // What a data server sending scene parts did on the test LAN: its probes and its suspicion
  // went out late, the suspect's refutation came back after a one-accuser minimum timeout.
  // Returns (suspicions raised by the slow member, deaths of members other than it).
  const auto run = [](const options& opt, std::uint64_t seed) {
    net n(opt, seed);
    n.start(8);
    REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
    n.run_until(n.now + 500);
    n.extra_delay[2] = 250;
    n.run_until(n.now + 3000);
    n.extra_delay.erase(2);
    n.run_until(n.now + 5000);
    std::pair<std::size_t, std::size_t> out{0, 0};
    for (const auto& s : n.events) {
      if (s.observer == 2 && s.ev.what == event::suspected) ++out.first;
      if (s.ev.what == event::failed && s.ev.node != 2) ++out.second; // the slow one may die, on everyone's word
    }
    REQUIRE(n.run_until(n.now + 3 * n.opt.reconnect_interval, [&] { return n.converged(); }));
    return out;
  };
  options eager = options::fast();
  eager.suspicion_confirmations = 0; // min from the start, as fast() had it
  std::size_t eager_deaths = 0;
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    INFO("seed " << seed);
    const auto [accused, deaths] = run(options::fast(), seed);
    CHECK(accused > 0); // it did accuse
    CHECK(deaths == 0);
    eager_deaths += run(eager, seed).second;
  }
  CHECK(eager_deaths > 0); // the case is real: without confirmations members die of it
}

TEST_CASE("gossip: a member cut off long enough is declared dead, then refutes and is back", "[gossip]") {
  const options opt = options::fast();
  net n(opt, 9);
  n.start(8);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  n.partition(6, true);
  REQUIRE(n.run_until(n.now + 5000, [&] { return n.all_see(6, member_state::dead); }));
  // Long enough for 6, slowed by its own health score, to give up on everyone, and for every
  // queue to drain: now only a reconnect can heal it.
  n.run_until(n.now + 8000);
  for (const auto& [id, m] : n.nodes) CHECK(m.queued_updates() == 0);
  CHECK(n.at(6).live_members() == 1); // it holds everybody else dead in turn
  n.partition(6, false);
  // A reconnect ping answered, a push-pull, and the side that was wrong refutes with a higher
  // incarnation, which beats "dead".
  REQUIRE(n.run_until(n.now + 3 * n.opt.reconnect_interval, [&] { return n.converged(); }));
  const auto back = n.about(6, event::joined);
  CHECK(std::count_if(back.begin(), back.end(), [](const net::seen& s) { return s.ev.incarnation >= 1; }) == 7);
  CHECK(n.at(6).find(6)->incarnation >= 1);
}

TEST_CASE("gossip: 10% message loss: joins converge, no live member dies, a crash is still found", "[gossip]") {
  const options opt = options::lan();
  net n(opt, 3);
  n.loss = 0.10;
  n.start(8, 100);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  n.run_until(n.now + 60000);
  CHECK(n.count(event::failed) == 0);
  CHECK(n.converged());
  n.down.insert(8);
  REQUIRE(n.run_until(n.now + 60000, [&] { return n.all_see(8, member_state::dead); }));
  for (const auto& s : n.events)
    if (s.ev.what == event::failed) CHECK(s.ev.node == 8);
  CHECK(n.sent > n.decoded); // the loss was real
}

TEST_CASE("gossip: precedence by incarnation, stale updates are ignored", "[gossip]") {
  member_list m(1, options::lan(), 42);
  auto up = [](member_state s, std::uint32_t inc, std::uint64_t v = 0, node_id from = 9) {
    return member_update{s, 2, inc, v, from};
  };
  m.receive(gossip_from(9, {up(member_state::alive, 5, 7)}), 0);
  REQUIRE(m.find(2));
  CHECK(m.find(2)->incarnation == 5);
  CHECK(m.find(2)->owner_set_version == 7);

  m.receive(gossip_from(9, {up(member_state::alive, 3, 99)}), 1); // older: ignored
  CHECK(m.find(2)->owner_set_version == 7);
  m.receive(gossip_from(9, {up(member_state::alive, 5, 99)}), 2); // same: ignored
  CHECK(m.find(2)->owner_set_version == 7);
  m.receive(gossip_from(9, {up(member_state::suspect, 4)}), 3); // older accusation: ignored
  CHECK(m.find(2)->state == member_state::alive);
  m.receive(gossip_from(9, {up(member_state::dead, 4)}), 4);
  CHECK(m.find(2)->state == member_state::alive);

  m.receive(gossip_from(9, {up(member_state::suspect, 5)}), 5); // same incarnation: wins
  CHECK(m.find(2)->state == member_state::suspect);
  m.receive(gossip_from(9, {up(member_state::alive, 5)}), 6); // alive needs a higher one
  CHECK(m.find(2)->state == member_state::suspect);
  m.receive(gossip_from(9, {up(member_state::alive, 6, 8)}), 7);
  CHECK(m.find(2)->state == member_state::alive);
  CHECK(m.find(2)->owner_set_version == 8);

  m.receive(gossip_from(9, {up(member_state::dead, 5)}), 8); // stale death
  CHECK(m.find(2)->state == member_state::alive);
  m.receive(gossip_from(9, {up(member_state::dead, 6)}), 9);
  CHECK(m.find(2)->state == member_state::dead);
  m.receive(gossip_from(9, {up(member_state::alive, 6)}), 10); // dead beats alive at the same incarnation
  CHECK(m.find(2)->state == member_state::dead);
  m.receive(gossip_from(9, {up(member_state::suspect, 7)}), 11); // suspicion cannot revive
  CHECK(m.find(2)->state == member_state::dead);
  m.receive(gossip_from(9, {up(member_state::alive, 7)}), 12);
  CHECK(m.find(2)->state == member_state::alive);
  m.receive(gossip_from(9, {up(member_state::left, 7, 0, 2)}), 13);
  CHECK(m.find(2)->state == member_state::left);

  std::vector<event::kind> kinds;
  for (const auto& e : m.take_events()) kinds.push_back(e.what);
  CHECK(kinds == std::vector<event::kind>{event::joined, event::suspected, event::alive, event::metadata_changed, event::failed,
                                          event::joined, event::left});
  CHECK(m.take_events().empty());

  // Updates about members never heard of, other than alive, are ignored.
  m.receive(gossip_from(9, {{member_state::suspect, 77, 0, 0, 9}, {member_state::dead, 78, 0, 0, 9}}), 14);
  CHECK(!m.find(77));
  CHECK(!m.find(78));
}

TEST_CASE("gossip: an accused member refutes with an incarnation above the accusation", "[gossip]") {
  member_list m(1, options::lan(), 1);
  m.receive(gossip_from(2, {{member_state::alive, 2, 0, 0, 2}}), 0);
  m.tick(0);
  m.receive(gossip_from(2, {{member_state::suspect, 1, 4, 0, 2}}), 10);
  CHECK(m.find(1)->incarnation == 5);
  CHECK(m.find(1)->state == member_state::alive);
  CHECK(m.health_score() == 1); // having to refute counts against our own health
  // The refutation rides on the next message out.
  std::vector<outgoing> out;
  for (time_ms t = 11; t < 3000 && out.empty(); ++t)
    if (m.next_deadline() <= t) out = m.tick(t);
  REQUIRE(!out.empty());
  const auto& g = out.front().msg.gossip;
  CHECK(std::find(g.begin(), g.end(), member_update{member_state::alive, 1, 5, 0, 1}) != g.end());
  m.receive(gossip_from(2, {{member_state::dead, 1, 9, 0, 2}}), 3000);
  CHECK(m.find(1)->incarnation == 10);
  CHECK(m.find(1)->state == member_state::alive);
}

TEST_CASE("gossip: a probe of a suspect carries the suspicion to it (Lifeguard's buddy system)", "[gossip]") {
  member_list m(1, options::lan(), 3);
  m.receive(gossip_from(2, {{member_state::alive, 2, 0, 0, 2}, {member_state::alive, 3, 0, 0, 3}}), 0);
  m.receive(gossip_from(3, {{member_state::suspect, 2, 0, 0, 3}}), 1);
  REQUIRE(m.find(2)->state == member_state::suspect);
  bool pinged = false;
  for (time_ms t = 2; t < 5000 && !pinged; ++t) {
    if (m.next_deadline() > t) continue;
    for (const auto& o : m.tick(t))
      if (o.msg.type == message_type::ping && o.to == 2) {
        pinged = true;
        const auto& g = o.msg.gossip;
        CHECK(std::find(g.begin(), g.end(), member_update{member_state::suspect, 2, 0, 0, 1}) != g.end());
      }
  }
  CHECK(pinged);
}

TEST_CASE("gossip: metadata changes propagate with a higher incarnation", "[gossip]") {
  net n(options::fast(), 21);
  n.start(8);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  const std::uint32_t before = n.at(4).find(4)->incarnation;
  n.at(4).set_metadata(42, n.now);
  CHECK(n.at(4).find(4)->owner_set_version == 42);
  CHECK(n.at(4).find(4)->incarnation == before + 1);
  REQUIRE(n.run_until(n.now + 1000, [&] {
    for (const auto& [id, m] : n.nodes)
      if (m.find(4)->owner_set_version != 42) return false;
    return true;
  }));
  const auto changed = n.about(4, event::metadata_changed);
  CHECK(changed.size() == 7);
  for (const auto& s : changed) CHECK(s.ev.owner_set_version == 42);
  // A joiner after the change learns the new version in the push-pull.
  n.add(9).join(2, n.now);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  CHECK(n.at(9).find(4)->owner_set_version == 42);
}

TEST_CASE("gossip: a member that leaves is seen as left, not failed", "[gossip]") {
  net n(options::fast(), 13);
  n.start(6);
  REQUIRE(n.run_until(n.now + convergence_bound(n.opt), [&] { return n.converged(); }));
  n.at(2).leave(n.now);
  REQUIRE(n.run_until(n.now + 1000, [&] { return n.all_see(2, member_state::left); }));
  n.down.insert(2);
  n.run_until(n.now + 3000);
  CHECK(n.about(2, event::left).size() == 5);
  CHECK(n.about(2, event::failed).empty());
  CHECK(n.at(1).live_members() == 5);
}

TEST_CASE("gossip: a lost join is retried until the seed answers", "[gossip]") {
  net n(options::fast(), 17);
  n.add(1);
  n.add(2);
  n.cut.insert({1, 2});
  n.at(2).join(1, 0);
  n.run_until(500);
  CHECK(!n.at(1).find(2));
  n.cut.clear();
  REQUIRE(n.run_until(1000, [&] { return n.converged(); }));
}

TEST_CASE("gossip: encode/decode round-trip, truncated, padded and random bytes are refused", "[gossip]") {
  message m;
  m.type = message_type::join_reply;
  m.from = 0x0102030405060708ull;
  m.to = 0x1112131415161718ull;
  m.target = 0xfffffffffffffff0ull;
  m.seq = 0xdeadbeef;
  m.part = 2;
  m.parts = 3;
  m.state = {{member_state::alive, 1, 2, 3, 1}, {member_state::left, 7, 8, 9, 7}};
  m.gossip = {{member_state::suspect, 5, 6, 0xffffffffffffffffull, 11}, {member_state::dead, 12, 0, 0, 13}};
  const auto bytes = encode(m);
  CHECK(bytes.size() == encoded_size(m));
  CHECK(bytes.size() == header_bytes + 4 * update_bytes);
  CHECK(bytes[0] == wire_version);
  CHECK(bytes[2] == 0x08); // little-endian `from`
  const auto back = decode(bytes);
  REQUIRE(back);
  CHECK(*back == m);

  for (std::size_t len = 0; len < bytes.size(); ++len) CHECK(!decode(std::span(bytes.data(), len)));
  auto padded = bytes;
  padded.push_back(0);
  CHECK(!decode(padded));
  auto bad = bytes;
  bad[0] = wire_version + 1;
  CHECK(!decode(bad));
  bad = bytes;
  bad[1] = 0;
  CHECK(!decode(bad));
  bad[1] = 9;
  CHECK(!decode(bad));
  bad = bytes;
  bad[header_bytes] = 4; // no such member state
  CHECK(!decode(bad));
  bad = bytes;
  bad[state_count_at - 4] = 3; // part 3 of 3
  CHECK(!decode(bad));
  bad[state_count_at - 4] = 0;
  bad[state_count_at - 2] = 0; // part 0 of 0
  CHECK(!decode(bad));
  bad = bytes;
  bad[1] = static_cast<std::uint8_t>(message_type::gossip); // only a push-pull has parts
  CHECK(!decode(bad));
  bad = bytes;
  bad[state_count_at + 2] = 0xff; // #state says 2^24 + 2 updates: refused without allocating them
  CHECK(!decode(bad));

  std::mt19937_64 rng(99);
  std::size_t accepted = 0;
  for (int i = 0; i < 5000; ++i) {
    std::vector<std::uint8_t> junk(std::uniform_int_distribution<std::size_t>(0, 200)(rng));
    for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
    if (i % 2) { // half of them start like a real message, to get past the first checks
      junk.resize(std::max(junk.size(), header_bytes));
      junk[0] = wire_version;
      junk[1] = static_cast<std::uint8_t>(1 + rng() % 8);
      junk[state_count_at - 4] = junk[state_count_at - 3] = junk[state_count_at - 1] = 0; // part 0 of 1
      junk[state_count_at - 2] = 1;
      const std::uint32_t ns = rng() % 3, ng = rng() % 3;
      for (int b = 0; b < 4; ++b) {
        junk[state_count_at + b] = static_cast<std::uint8_t>(ns >> (8 * b));
        junk[gossip_count_at + b] = static_cast<std::uint8_t>(ng >> (8 * b));
      }
      if (rng() % 2) std::fill(junk.begin() + stamps_at, junk.begin() + header_bytes, 0); // no clock stamps
      if (rng() % 2) junk.resize(header_bytes + (ns + ng) * update_bytes);
    }
    if (const auto d = decode(junk)) { // whatever decodes is canonical: it encodes back to the same bytes
      ++accepted;
      CHECK(encode(*d) == junk);
    }
  }
  CHECK(accepted > 0); // the well-shaped half does get through sometimes
  CHECK(accepted < 5000);

  // A real message with one byte flipped: refused, or decoded to something that re-encodes exactly.
  for (int i = 0; i < 2000; ++i) {
    auto flipped = bytes;
    flipped[rng() % flipped.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
    if (const auto d = decode(flipped)) CHECK(encode(*d) == flipped);
  }
}

TEST_CASE("gossip: a member restarted with a lower first incarnation than its former self refutes it on joining, "
          "is alive everywhere, and nobody dies", "[gossip]") {
  for (std::uint64_t seed : {1, 2, 3}) {
    const options opt = options::fast();
    net n(opt, seed);
    n.start(4);
    const node_id r = 5;
    n.nodes.emplace(r, member_list(r, opt, 77, 1000)); // the former process: its clock said 1000
    n.at(r).join(1, n.now);
    REQUIRE(n.run_until(n.now + convergence_bound(opt), [&] { return n.converged(); }));
    n.at(r).set_metadata(3, n.now); // 1001
    REQUIRE(n.run_until(n.now + convergence_bound(opt), [&] {
      for (node_id id = 1; id <= 4; ++id)
        if (n.at(id).find(r)->incarnation != 1001) return false;
      return true;
    }));
    const std::size_t events_before = n.events.size();

    // Restart at once, its clock set back: the new process starts at 700, below 1001.
    n.nodes.erase(r);
    n.nodes.emplace(r, member_list(r, opt, 78, 700));
    n.at(r).join(1, n.now);
    CHECK(n.at(r).joining());
    REQUIRE(n.run_until(n.now + 10 * opt.probe_interval, [&] { return !n.at(r).joining(); }));
    // The seed's state named its former self: by the time the join is answered it out-bids it.
    CHECK(n.at(r).find(r)->incarnation > 1001);
    REQUIRE(n.run_until(n.now + convergence_bound(opt), [&] {
      for (node_id id = 1; id <= 4; ++id)
        if (n.at(id).find(r)->incarnation <= 1001 || n.at(id).find(r)->state != member_state::alive) return false;
      return n.converged();
    }));
    n.run_until(n.now + 30 * opt.probe_interval);
    CHECK(n.converged());
    for (std::size_t i = events_before; i < n.events.size(); ++i) {
      CHECK(n.events[i].ev.what != event::failed);
      CHECK(n.events[i].ev.what != event::left);
    }
  }
}
