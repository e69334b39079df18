#include <catch2/catch.hpp>

#include <deque>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "actors/token_logic.hpp"

using namespace ecove::actors;

namespace {

// A ring of P agents' token_logic driven by a random scheduler: every message travels on a
// FIFO channel (as between two CAF actors), the next delivery is drawn at random among the
// channels that hold one, and a render takes time (its end is an event of its own).
struct ring_run {
  struct event {
    enum kind { viewpoint, token, turn, rendered } what;
    std::uint64_t frame;
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> renders, sends; // (frame, agent), in order
  std::size_t max_concurrent_renders = 0;
  bool rendered_before_viewpoint = false, forwarded_after_render_start_in_overlap = false;
};

ring_run run_ring(token_mode mode, std::uint32_t P, std::uint64_t frames, unsigned seed, std::uint32_t tokens = 1) {
  ring_run out;
  std::vector<token_logic> agents;
  for (std::uint32_t i = 0; i < P; ++i) agents.emplace_back(mode, i, P, 0, tokens);
  // channel (from, to) -> queue; from == P is the data server, from == to a render ending.
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::deque<ring_run::event>> channels;
  for (std::uint64_t f = 0; f < frames; ++f) channels[{P, 0}].push_back({ring_run::event::viewpoint, f});
  std::set<std::uint32_t> rendering;
  std::set<std::uint64_t> viewpoints_delivered;
  std::mt19937 rng(seed);
  auto apply = [&](std::uint32_t a, const std::vector<token_action>& actions) {
    bool started_render = false;
    for (const auto& act : actions) {
      const std::uint32_t next = (a + 1) % P;
      switch (act.what) {
      case token_action::render:
        if (a == 0 && !viewpoints_delivered.count(act.frame)) out.rendered_before_viewpoint = true;
        out.renders.push_back({act.frame, a});
        rendering.insert(a);
        out.max_concurrent_renders = std::max(out.max_concurrent_renders, rendering.size());
        channels[{a, a}].push_back({ring_run::event::rendered, act.frame});
        started_render = true;
        break;
      case token_action::forward_token:
        if (mode == token_mode::overlap && started_render) out.forwarded_after_render_start_in_overlap = true;
        channels[{a, next}].push_back({ring_run::event::token, act.frame});
        break;
      case token_action::send_image: out.sends.push_back({act.frame, a}); break;
      case token_action::pass_turn: channels[{a, next}].push_back({ring_run::event::turn, act.frame}); break;
      }
    }
  };
  for (;;) {
    std::vector<std::pair<std::uint32_t, std::uint32_t>> ready;
    for (auto& [k, q] : channels)
      if (!q.empty()) ready.push_back(k);
    if (ready.empty()) break;
    const auto key = ready[rng() % ready.size()];
    const auto ev = channels[key].front();
    channels[key].pop_front();
    const std::uint32_t a = key.second;
    switch (ev.what) {
    case ring_run::event::viewpoint:
      viewpoints_delivered.insert(ev.frame);
      apply(a, agents[a].on_viewpoint(ev.frame));
      break;
    case ring_run::event::token: apply(a, agents[a].on_token(ev.frame)); break;
    case ring_run::event::turn: apply(a, agents[a].on_turn(ev.frame)); break;
    case ring_run::event::rendered:
      rendering.erase(a);
      apply(a, agents[a].on_rendered(ev.frame));
      break;
    }
  }
  return out;
}

std::vector<std::pair<std::uint64_t, std::uint32_t>> ring_order(std::uint32_t P, std::uint64_t frames) {
  std::vector<std::pair<std::uint64_t, std::uint32_t>> v;
  for (std::uint64_t f = 0; f < frames; ++f)
    for (std::uint32_t a = 0; a < P; ++a) v.push_back({f, a});
  return v;
}

} // namespace

TEST_CASE("frame token, chain mode: renders and sends go strictly in ring order, one render at a time", "[actors]") {
  for (std::uint32_t P : {1u, 2u, 3u, 5u, 8u})
    for (unsigned seed = 0; seed < 20; ++seed) {
      const auto r = run_ring(token_mode::chain, P, 6, seed);
      INFO("P = " << P << ", seed " << seed);
      CHECK(r.renders == ring_order(P, 6));
      CHECK(r.sends == ring_order(P, 6)); // every frame complete: each agent sends each frame once
      CHECK(r.max_concurrent_renders == 1);
      CHECK_FALSE(r.rendered_before_viewpoint);
    }
}

TEST_CASE("frame token, overlap mode: agents render in parallel, sends still go in token order", "[actors]") {
  std::size_t most_parallel = 0;
  for (std::uint32_t P : {1u, 2u, 3u, 5u, 8u})
    for (unsigned seed = 0; seed < 20; ++seed) {
      const auto r = run_ring(token_mode::overlap, P, 6, seed);
      INFO("P = " << P << ", seed " << seed);
      CHECK(r.sends == ring_order(P, 6));
      CHECK(r.renders.size() == std::size_t(P) * 6);
      CHECK_FALSE(r.rendered_before_viewpoint);
      CHECK_FALSE(r.forwarded_after_render_start_in_overlap); // the token leaves before the render starts
      // Each agent renders its frames in order.
      std::map<std::uint32_t, std::uint64_t> next;
      for (auto [f, a] : r.renders) {
        CHECK(f == next[a]);
        next[a] = f + 1;
      }
      if (P >= 3) most_parallel = std::max(most_parallel, r.max_concurrent_renders);
    }
  CHECK(most_parallel >= 3);
}

TEST_CASE("frame token, K tokens in flight: each frame still goes round in ring order, frame f+K sent after f is complete",
          "[actors]") {
  for (token_mode mode : {token_mode::chain, token_mode::overlap})
    for (std::uint32_t K : {1u, 2u, 3u, 8u}) {
      bool frames_overlapped = false;
      for (std::uint32_t P : {1u, 2u, 3u, 5u})
        for (unsigned seed = 0; seed < 20; ++seed) {
          const std::uint64_t frames = 9;
          const auto r = run_ring(mode, P, frames, seed, K);
          INFO("mode " << int(mode) << ", K = " << K << ", P = " << P << ", seed " << seed);
          REQUIRE(r.sends.size() == std::size_t(P) * frames);
          REQUIRE(r.renders.size() == std::size_t(P) * frames);
          // Per frame, the sends go 0, 1, ..., P-1; each agent renders and sends its frames in order.
          std::map<std::uint64_t, std::uint32_t> next_sender;
          std::map<std::uint32_t, std::uint64_t> next_sent, next_rendered;
          for (auto [f, a] : r.sends) {
            CHECK(a == next_sender[f]++);
            CHECK(f == next_sent[a]++);
          }
          for (auto [f, a] : r.renders) CHECK(f == next_rendered[a]++);
          // The first agent's send of f comes after the last agent's send of f-K: the turn of f
          // came round from it.
          std::map<std::uint64_t, std::size_t> first_send_at, last_send_at;
          for (std::size_t i = 0; i < r.sends.size(); ++i) {
            const auto [f, a] = r.sends[i];
            if (a == 0) first_send_at[f] = i;
            if (a == P - 1) last_send_at[f] = i;
          }
          for (std::uint64_t f = K; f < frames; ++f) CHECK(first_send_at[f] > last_send_at[f - K]);
          for (std::uint64_t f = 1; f < frames; ++f) frames_overlapped |= P > 1 && first_send_at[f] < last_send_at[f - 1];
        }
      // With one token, frame f+1 is never sent before frame f is complete; with more, it is.
      CHECK(frames_overlapped == (K > 1));
    }
  CHECK_THROWS_AS(token_logic(token_mode::overlap, 0, 3, 0, 0), std::invalid_argument);
}

TEST_CASE("frame token: a render the agent was not told to start is a logic error", "[actors]") {
  token_logic t(token_mode::chain, 1, 3);
  CHECK_THROWS_AS(t.on_rendered(0), std::logic_error);
  CHECK(t.on_token(0) == std::vector<token_action>{{token_action::render, 0}});
  CHECK_THROWS_AS(t.on_rendered(1), std::logic_error);
  CHECK(t.on_rendered(0) == std::vector<token_action>{{token_action::forward_token, 0}, {token_action::send_image, 0}});
  CHECK_THROWS_AS(token_logic(token_mode::chain, 3, 3), std::invalid_argument);
}

TEST_CASE("frame token: the first agent waits for both the token and the data server's viewpoint", "[actors]") {
  token_logic first(token_mode::overlap, 0, 2);
  CHECK(first.on_token(1).empty()); // frame 0 not seen yet: nothing starts
  CHECK(first.on_viewpoint(1).empty());
  const auto a = first.on_viewpoint(0);
  REQUIRE(a.size() == 2);
  CHECK(a[0] == token_action{token_action::forward_token, 0});
  CHECK(a[1] == token_action{token_action::render, 0});
  // Rendered and holding the turn: send, pass the turn, then frame 1 (token and viewpoint in) starts.
  const auto b = first.on_rendered(0);
  CHECK(b == std::vector<token_action>{{token_action::send_image, 0},
                                       {token_action::pass_turn, 0},
                                       {token_action::forward_token, 1},
                                       {token_action::render, 1}});
  // Frame 1's turn comes from the last agent's send of frame 0.
  CHECK(first.on_rendered(1).empty());
  CHECK(first.on_turn(1) == std::vector<token_action>{{token_action::send_image, 1}, {token_action::pass_turn, 1}});
}
