#include <chrono>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "actors/actors.hpp"
#include "actors/bulk_transfer.hpp"
#include "actors/stop_signal.hpp"
#include "actors/messages.hpp"
#include "actors/ring_change.hpp"
#include "actors/view_schedule.hpp"
#include "actors/gossip/membership.hpp"

namespace ecove::actors {

static_membership::verdict static_membership::admit(const std::string& name) {
  bool known = false;
  for (const auto& e : expected_) known |= e == name;
  if (!known) return {false, 0, "no agent named \"" + name + "\" in the config"};
  for (const auto& j : joined_)
    if (j == name) return {false, 0, "agent \"" + name + "\" has already joined"};
  joined_.push_back(name);
  return {true, static_cast<std::uint32_t>(joined_.size() - 1), {}};
}

std::vector<std::string> static_membership::missing() const {
  std::vector<std::string> out;
  for (const auto& e : expected_) {
    bool in = false;
    for (const auto& j : joined_) in |= j == e;
    if (!in) out.push_back(e);
  }
  return out;
}

namespace {

struct ds_state {
  std::shared_ptr<const scene> sc;
  cluster_config cfg;
  std::shared_ptr<run_outcome> outcome;
  std::unique_ptr<static_membership> members; ///< the first ring's admission
  std::vector<std::string> names;  ///< the ring in running order (position = peer ID)
  std::vector<agent_actor> agents; ///< the same positions; empty handles until joined
  /// The same positions: each agent's member on the overlay (id 0: none, one process) and the
  /// SWIM incarnation it joined with.
  struct member {
    std::uint64_t id = 0;
    std::uint32_t incarnation = 0;
  };
  std::vector<member> gossip;
  std::vector<join_request> newcomers;   ///< nodes not in the config that joined before the first ring
  std::uint64_t compositor_gossip = 0;
  std::uint64_t self_gossip = 0;   ///< this node's member id: whose clock viewpoints' dispatched_ns read
  compositor_actor compositor;
  std::string compositor_name;
  owner_plan plan;                 ///< of the current version, by position
  std::vector<memory_report> memory;
  std::uint32_t version = 0;       ///< 0 until the first ring is planned
  std::uint64_t from_frame = 0;    ///< the current ring renders from here
  std::size_t ready = 0;
  bool running = false;            ///< every agent ready for the current version
  bool rebalance_pending = false;
  std::uint64_t next_dispatch = 0, done = 0;
  bool finished = false;
  bool ever_running = false;       ///< the first ring became ready (runtime.startup_timeout is met)
  /// Acks of the scene's bulk transfers and readiness reports so far, and at the last startup
  /// tick: once the ring formed, the startup deadline runs from the last progress.
  std::uint64_t progress = 0, progress_at_tick = 0;
  nlohmann::json events = nlohmann::json::array(); ///< membership changes, for stats.json
  bulk_out bulk; ///< scene parts and ring updates on their way (flow-controlled)
  std::optional<view_schedule> views; ///< each frame's viewpoint: the orbit, or the live view's cameras
  bool until_stopped() const { return cfg.frames == 0; } ///< render.frames = 0: no last frame
  static inline const char* name = "ecove.data_server";
};

using ds_self = data_server_actor::stateful_pointer<ds_state>;

std::string names_of(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& n : v) s += (s.empty() ? "" : ", ") + n;
  return s;
}

void finish(ds_self self, int rc, const std::string& message) {
  auto& st = self->state;
  if (st.finished) return;
  st.finished = true;
  st.outcome->set(rc, message);
  for (const auto& a : st.agents)
    if (a) self->send(a, stop_atom::value);
  if (st.compositor) self->send(st.compositor, stop_atom::value);
  self->quit();
}

/// Records a membership event for stats.json and tells the compositor (its live view's panel).
/// `announce` false: start_ring, which follows at once, adds what moved and tells it then.
void record_event(ds_self self, nlohmann::json e, bool announce = true) {
  auto& st = self->state;
  if (announce && st.compositor) self->send(st.compositor, ring_event{e.dump()});
  st.events.push_back(std::move(e));
}

void dispatch(ds_self self) {
  auto& st = self->state;
  if (!st.running) return;
  // Viewpoints go ahead of the frames being written by at most `window` frames; a live view's
  // camera is read as each goes, so an input waits behind the frames in flight: web.window.
  const unsigned window = st.views->live() ? st.cfg.live_window : st.cfg.window;
  while ((st.until_stopped() || st.next_dispatch < st.cfg.frames) && st.next_dispatch < st.done + window) {
    const std::uint64_t f = st.next_dispatch++;
    self->send(st.agents[0], viewpoint{f, st.views->next(f), now_ns(), st.self_gossip});
  }
}

std::string run_json(const ds_state& st) {
  nlohmann::json nodes = nlohmann::json::array();
  const std::uint64_t whole = whole_mesh_bytes(*st.sc);
  const bool jigsaw = st.cfg.mode == render_mode::jigsaw;
  for (std::size_t p = 0; p < st.agents.size(); ++p) {
    const auto& m = st.memory[p];
    nodes.push_back({{"peer", p}, {"name", st.names[p]}, {"buddy", st.names[(p + 1) % st.agents.size()]},
                     {"fragments", st.plan.fragments_of.empty() ? 0 : st.plan.fragments_of[p].size()},
                     {"own_faces", m.own_faces}, {"buddy_faces", m.buddy_faces}, {"mask_triangles", m.mask_triangles},
                     {"bytes", {{"own", m.own_bytes}, {"buddy", m.buddy_bytes}, {"masks", m.mask_bytes},
                                {"total", m.own_bytes + m.buddy_bytes + m.mask_bytes}, {"whole_mesh", whole}}},
                     {"share_of_whole_mesh", double(m.own_bytes + m.buddy_bytes + m.mask_bytes) / double(whole)}});
  }
  return nlohmann::json{{"config", st.cfg.source}, {"mesh", st.sc->name}, {"faces", st.sc->mesh.faces.size()},
                        {"fragments", st.sc->data.fragments.size()}, {"mode", name_of(st.cfg.mode)},
                        {"masks", jigsaw ? name_of(st.cfg.masks) : "-"}, {"token", name_of(st.cfg.token)}, {"tokens", st.cfg.tokens},
                        {"owners", jigsaw ? name_of(st.cfg.owners) : name_of(st.cfg.split)}, {"agents", st.agents.size()},
                        {"width", st.cfg.width}, {"height", st.cfg.height}, {"window", st.cfg.window},
                        {"version", st.version}, {"load_ms", st.sc->load_ms}, {"partition_ms", st.sc->partition_ms},
                        {"nodes", nodes}, {"membership_events", st.events}}
      .dump();
}

/// Plans owner sets for the ring as it stands (CAMP) and sends every agent its full share: the
/// first ring, and every re-plan (a node joined, or the rebalance after a loss).
void start_ring(ds_self self) {
  auto& st = self->state;
  const auto peers = static_cast<std::uint32_t>(st.agents.size());
  ++st.version;
  st.from_frame = st.done;
  st.next_dispatch = st.done;
  st.running = false;
  st.ready = 0;
  ++st.progress; // a ring forming is progress too: the startup deadline runs from it
  // The first ring: CAMP from scratch; after a join or a takeover: its incremental re-plan.
  const std::int64_t t0 = wall_ns();
  owner_plan next = st.version == 1 ? plan_owners(*st.sc, st.cfg, peers) : replan_owners(*st.sc, st.cfg, st.plan, peers);
  const std::int64_t t1 = wall_ns();
  if (st.version > 1 && !st.events.empty()) { // after a join or a rebalance (record_event)
    if (st.cfg.mode == render_mode::jigsaw) st.events.back()["fragments_moved"] = fragments_moved(st.plan, next);
    if (st.compositor) self->send(st.compositor, ring_event{st.events.back().dump()});
  }
  st.plan = std::move(next);
  st.memory.assign(peers, {});
  for (std::uint32_t p = 0; p < peers; ++p) {
    std::string note;
    scene_part part = make_scene_part(*st.sc, st.cfg, st.plan, p, &note);
    if (!note.empty()) std::cerr << "data server: " << note << std::endl;
    part.version = st.version;
    part.from_frame = st.from_frame;
    part.next = st.agents[(p + 1) % peers];
    part.previous = st.agents[(p + peers - 1) % peers];
    part.compositor = st.compositor;
    part.next_gossip = st.gossip[(p + 1) % peers].id;
    part.compositor_gossip = st.compositor_gossip;
    for (const auto& s : st.cfg.silent_agents) part.silent |= s == st.names[p];
    send_bulky(self, st.bulk, st.agents[p], std::move(part));
  }
  std::cerr << "data server: version " << st.version << ": " << peers << " owner sets planned in " << (t1 - t0) / 1'000'000
            << " ms, scene parts built in " << (wall_ns() - t1) / 1'000'000 << " ms" << std::endl;
}

/// Agent at `position` is gone: its set goes to the nearest live agent before it, from the
/// first frame not yet written (thesis 3.4, step 4). The new ring regenerates the token.
void lose_agent(ds_self self, std::uint32_t position, const std::string& how) {
  auto& st = self->state;
  const std::int64_t t = wall_ns();
  const std::string name = st.names[position];
  std::vector<std::uint8_t> alive(st.agents.size(), 1);
  alive[position] = 0;
  const takeover to = plan_takeover(alive, st.running);
  if (to.survivors.empty()) return finish(self, 1, "agent " + name + " went down (" + how + ") and no agent is left");
  const owner_plan next = plan_after_takeover(st.plan, to);
  std::vector<std::string> names;
  std::vector<agent_actor> agents;
  std::vector<ds_state::member> gossip;
  for (auto p : to.survivors) {
    names.push_back(st.names[p]);
    agents.push_back(st.agents[p]);
    gossip.push_back(st.gossip[p]);
  }
  // If it is alive after all (frozen, cut off), it must not go on as if in the ring: it rejoins.
  self->send(st.agents[position], evicted_atom::value);
  st.bulk.drop(std::hash<caf::actor_addr>{}(st.agents[position].address()));
  ++st.version;
  st.from_frame = st.done;
  st.next_dispatch = st.done;
  st.running = false;
  st.ready = 0;
  const auto peers = static_cast<std::uint32_t>(agents.size());
  std::string takers;
  for (std::uint32_t i = 0; i < peers; ++i) {
    ring_update u;
    u.version = st.version;
    u.from_frame = st.from_frame;
    u.peer = i;
    u.agents = peers;
    u.digest = next.digests[i];
    u.take_buddy = to.takes_buddy[i];
    if (!to.from_data_server[i].empty()) {
      std::vector<std::uint32_t> faces, frags;
      for (auto d : to.from_data_server[i]) {
        faces.insert(faces.end(), st.plan.faces_of[d].begin(), st.plan.faces_of[d].end());
        if (!st.plan.fragments_of.empty())
          frags.insert(frags.end(), st.plan.fragments_of[d].begin(), st.plan.fragments_of[d].end());
      }
      u.extra = make_face_block(*st.sc, faces, true);
      std::sort(frags.begin(), frags.end());
      u.extra.fragments = frags;
      takers += (takers.empty() ? "" : "; ") + names[i] + " gets its set from the data server's copy";
    }
    if (u.take_buddy) takers += (takers.empty() ? "" : "; ") + names[i] + " takes over its buddy set";
    if (st.cfg.mode == render_mode::jigsaw && st.cfg.masks == mask_mode::complement && (u.take_buddy || !u.extra.face_ids.empty())) {
      u.new_masks = true; // its old complement covers faces it now owns
      u.masks = complement_block(*st.sc, st.cfg, next.faces_of[i]);
    }
    u.next = agents[(i + 1) % peers];
    u.previous = agents[(i + peers - 1) % peers];
    u.compositor = st.compositor;
    u.next_gossip = gossip[(i + 1) % peers].id;
    u.compositor_gossip = st.compositor_gossip;
    send_bulky(self, st.bulk, agents[i], std::move(u));
  }
  st.names = std::move(names);
  st.agents = std::move(agents);
  st.gossip = std::move(gossip);
  st.plan = next;
  st.memory.assign(peers, {});
  st.rebalance_pending = true;
  record_event(self, {{"event", "lost"}, {"agent", name}, {"how", how}, {"wall_ns", t}, {"version", st.version},
                      {"from_frame", st.from_frame}, {"agents_left", peers}});
  std::cerr << "data server: agent " << name << " lost (" << how << "); " << takers << "; ring of " << peers
            << " from frame " << st.from_frame << " (version " << st.version << ")" << std::endl;
}

data_server_actor::behavior_type data_server(ds_self self, std::shared_ptr<const scene> s, cluster_config cfg,
                          std::shared_ptr<run_outcome> outcome, std::uint64_t gossip_id) {
  auto& st = self->state;
  st.self_gossip = gossip_id;
  st.sc = std::move(s);
  st.outcome = std::move(outcome);
  std::vector<std::string> names;
  for (const auto* a : cfg.agents()) names.push_back(a->name);
  st.members = std::make_unique<static_membership>(names);
  st.agents.resize(names.size());
  st.gossip.resize(names.size());
  st.cfg = std::move(cfg);
  st.views.emplace(st.cfg.pitch, st.cfg.frames);
  self->set_down_handler([=](caf::down_msg& msg) {
    auto& st = self->state;
    if (st.finished) return;
    if (st.compositor && st.compositor.address() == msg.source)
      return finish(self, 1, "compositor " + st.compositor_name + " went down (" + caf::to_string(msg.reason) + ")");
    if (std::erase_if(st.newcomers, [&](const join_request& n) { return n.handle.address() == msg.source; }))
      return; // not in a ring yet: it is simply not in the first one
    for (std::uint32_t p = 0; p < st.agents.size(); ++p)
      if (st.agents[p] && st.agents[p].address() == msg.source) {
        if (st.version == 0)
          return finish(self, 1, "agent " + st.members->running_order()[p] + " went down (" + caf::to_string(msg.reason) +
                                     ") before the first ring formed");
        return lose_agent(self, p, "seen by the data server: " + caf::to_string(msg.reason));
      }
  });
  // Promise: an exception in a handler ends the run with status 1 and what failed (the agents
  // and the compositor are stopped), instead of "ended without an outcome".
  self->set_exception_handler([=](caf::scheduled_actor*, std::exception_ptr& e) -> caf::error {
    const std::string why = "data server: " + describe(e);
    finish(self, 1, why);
    return caf::make_error(caf::sec::runtime_error, why);
  });
  // Refusals are answered, so the node says why instead of waiting for the run's end.
  const auto refuse = [=](const join_request& j, const std::string& reason, bool retry) {
    std::cerr << "data server: refused " << printable(j.name) << ": " << reason << "\n";
    if (j.handle) caf::anon_send(j.handle, join_refused{reason, retry}); // untyped: its role may be what is wrong
  };
  self->delayed_send(self, std::chrono::milliseconds(static_cast<long>(st.cfg.startup_timeout * 1000)), tick_atom::value);
  return {
      // Promise: each configured agent is admitted once into the first ring, in running order; the
      // ring starts once the compositor and every configured agent have joined (nodes not in the
      // config that joined by then come after them). Later, any agent not in the ring (restarted,
      // back from a freeze, or new: started with a seed address) joins and the owner sets are
      // planned again (CAMP).
      [=](join_request& j) {
        auto& st = self->state;
        if (st.finished) return;
        if (const std::string bad = node_name_error(j.name); !bad.empty())
          return refuse(j, "its name " + bad, false);
        if (j.role != node_role::agent && j.role != node_role::compositor)
          return refuse(j, "it joins as " + (is_named(j.role) ? std::string(name_of(j.role)) : "role " + std::to_string(unsigned(j.role))) +
                               " (expected agent or compositor)", false);
        bool configured = false, in_ring = false;
        for (const auto* a : st.cfg.agents()) configured |= a->name == j.name;
        for (const auto& n : st.names) in_ring |= n == j.name;
        if (j.role == node_role::compositor) {
          if (st.compositor) return refuse(j, "a second compositor (" + st.compositor_name + " is the run's)", false);
          st.compositor = caf::actor_cast<compositor_actor>(j.handle);
          st.compositor_name = j.name;
          st.compositor_gossip = j.gossip_id;
        } else if (st.version == 0 && !configured) {
          for (const auto& n : st.newcomers)
            if (n.name == j.name) return refuse(j, "a node of that name already joined", false);
          std::cerr << "data server: agent " << j.name << " (not in the config) joins the first ring" << std::endl;
          st.newcomers.push_back(j);
        } else if (st.version == 0) {
          auto v = st.members->admit(j.name);
          if (!v.accepted) return refuse(j, v.reason, false);
          st.agents[v.peer] = caf::actor_cast<agent_actor>(j.handle);
          st.gossip[v.peer] = {j.gossip_id, j.gossip_incarnation};
        } else {
          // Its former self (same name) is still in the ring: it restarted before it was
          // declared lost. That passes once the loss is seen.
          if (in_ring) return refuse(j, "a node of that name is still in the ring", true);
          st.names.push_back(j.name);
          st.agents.push_back(caf::actor_cast<agent_actor>(j.handle));
          st.gossip.push_back({j.gossip_id, j.gossip_incarnation});
          self->monitor(j.handle);
          record_event(self, {{"event", "joined"}, {"agent", j.name}, {"configured", configured}, {"wall_ns", wall_ns()},
                              {"from_frame", st.done}}, false);
          std::cerr << "data server: agent " << j.name << (configured ? "" : " (new)") << " joins; planning "
                    << st.agents.size() << " owner sets from frame " << st.done << std::endl;
          st.rebalance_pending = false;
          start_ring(self);
          return;
        }
        self->monitor(j.handle);
        if (st.members->complete() && st.compositor && st.version == 0) {
          st.names = st.members->running_order();
          for (const auto& n : st.newcomers) {
            st.names.push_back(n.name);
            st.agents.push_back(caf::actor_cast<agent_actor>(n.handle));
            st.gossip.push_back({n.gossip_id, n.gossip_incarnation});
          }
          st.newcomers.clear();
          start_ring(self);
        }
      },
      // From this node's gossip thread: a member declared dead (or gone) is lost like one whose
      // connection dropped; whichever evidence comes first counts, the rest finds it gone.
      [=](gossip_event& e) {
        auto& st = self->state;
        if (st.finished || (e.what != gossip::event::failed && e.what != gossip::event::left) || e.node == 0) return;
        const std::string how = e.what == gossip::event::failed ? "gossip: declared dead (SWIM)" : "gossip: left";
        if (e.node == st.compositor_gossip) return finish(self, 1, "compositor " + st.compositor_name + " went down (" + how + ")");
        std::erase_if(st.newcomers, [&](const join_request& n) { return n.gossip_id == e.node && n.gossip_incarnation <= e.incarnation; });
        for (std::uint32_t p = 0; p < st.gossip.size(); ++p)
          if (st.gossip[p].id == e.node && st.agents[p]) {
            // About an earlier process at the same address (this one joined later): stale.
            if (e.incarnation < st.gossip[p].incarnation) return;
            return lose_agent(self, p, "seen by the data server: " + how);
          }
      },
      [=](node_ready& r) {
        auto& st = self->state;
        if (st.finished || r.memory.version != st.version || r.memory.peer >= st.memory.size()) return;
        ++st.progress;
        st.memory[r.memory.peer] = r.memory;
        if (++st.ready < st.agents.size()) return;
        st.running = true;
        st.ever_running = true;
        const std::uint64_t left = st.until_stopped() ? frame_plan::until_stopped : st.cfg.frames - st.from_frame;
        self->send(st.compositor, frame_plan{st.version, st.from_frame, left, st.plan.digests, run_json(st)});
        std::cerr << (st.version == 1 ? "cluster ready: " : "ring ready again: ") << st.agents.size()
                  << " agents in ring order " << names_of(st.names) << std::endl;
        dispatch(self);
      },
      [=](frame_done& d) {
        auto& st = self->state;
        st.done = std::max(st.done, d.frame + 1);
        if (!st.until_stopped() && st.done >= st.cfg.frames) return finish(self, 0, "all " + std::to_string(st.cfg.frames) + " frames written");
        // After a takeover the ring runs on at once; CAMP then re-plans the sets (thesis 3.4,
        // step 4) once the takeover ring has written a frame.
        if (st.rebalance_pending && st.running && st.cfg.rebalance && st.done > st.from_frame) {
          st.rebalance_pending = false;
          record_event(self, {{"event", "rebalanced"}, {"wall_ns", wall_ns()}, {"from_frame", st.done}}, false);
          std::cerr << "data server: rebalancing " << st.agents.size() << " owner sets (CAMP) from frame " << st.done << std::endl;
          return start_ring(self);
        }
        dispatch(self);
      },
      [=](cluster_failure& f) { finish(self, 1, f.reason); },
      // Promise: the compositor writes the statistics of the frames done, then the run ends with
      // 128 + the signal.
      [=](stop_request& r) {
        auto& st = self->state;
        if (st.finished) return;
        if (st.compositor) self->send(st.compositor, r);
        // A run until stopped (render.frames = 0) ends as it should: status 0.
        if (st.until_stopped())
          return finish(self, 0, "stopped by " + stop_signal::name(r.signal) + " after " + std::to_string(st.done) + " frames");
        finish(self, 128 + r.signal, "stopped by " + stop_signal::name(r.signal) + " with " + std::to_string(st.done) + " of " +
                                         std::to_string(st.cfg.frames) + " frames done (stats.json has the frames written)");
      },
      [=](buddy_down& d) {
        auto& st = self->state;
        // The monitor's report names positions of its ring's version; a stale one is ignored
        // (the data server's own down_msg covers the same loss).
        if (st.finished || d.version != st.version || d.buddy >= st.agents.size()) return;
        if (d.by_gossip && d.incarnation < st.gossip[d.buddy].incarnation) return; // an earlier process there
        lose_agent(self, d.buddy, "seen by its buddy monitor on " + st.names[d.watcher] + ": " + d.reason);
      },
      [=](bulk_ack& a) {
        ++self->state.progress;
        self->state.bulk.on_ack(a);
      },
      // Promise: a viewer's camera is used from the next viewpoint dispatched; one that is not
      // a view we render (check_view) is dropped with a line saying why.
      [=](viewer_input& in) {
        auto& st = self->state;
        if (!st.views->update(in)) std::cerr << "data server: ignored viewer " << in.view.viewer << "'s view: " << check_view(in.view) << "\n";
      },
      [=](progress_atom, std::uint32_t version) {
        if (version == self->state.version) ++self->state.progress;
      },
      [=](tick_atom) {
        auto& st = self->state;
        if (st.ever_running || st.finished) return;
        std::string why;
        // The ring formed and the scene moved since the last tick (an ack, a readiness report,
        // an agent's report that its buddy set is arriving): a slow link, the deadline runs from
        // now. A distribution with no progress for a whole startup_timeout ends the run below.
        // Joins get no such grace.
        if (st.version > 0 && st.progress != st.progress_at_tick) {
          st.progress_at_tick = st.progress;
          std::cerr << "data server: the scene is still being distributed (" << st.bulk.transfers()
                    << " transfers open); waiting another runtime.startup_timeout" << std::endl;
          self->delayed_send(self, std::chrono::milliseconds(static_cast<long>(st.cfg.startup_timeout * 1000)), tick_atom::value);
          return;
        }
        if (st.version > 0) {
          std::vector<std::string> waiting;
          for (std::uint32_t p = 0; p < st.memory.size(); ++p)
            if (st.memory[p].version != st.version) waiting.push_back(st.names[p]);
          why = "the ring formed but these agents never became ready: " + names_of(waiting);
          if (st.bulk.transfers() > 0)
            why += " (" + std::to_string(st.bulk.transfers()) + " scene transfers open, none acknowledged since the last deadline)";
        } else {
          why = st.members->complete() ? "the ring did not complete" : "agents never joined: " + names_of(st.members->missing());
          if (!st.compositor) why += st.members->complete() ? "; no compositor joined" : "; nor did a compositor";
        }
        char secs[32];
        std::snprintf(secs, sizeof secs, "%g", st.cfg.startup_timeout);
        finish(self, 1, std::string("startup timed out after ") + secs + " s (runtime.startup_timeout): " + why);
      },
  };
}

} // namespace

data_server_actor spawn_data_server(caf::actor_system& sys, std::shared_ptr<const scene> s, const cluster_config& config,
                             std::shared_ptr<run_outcome> outcome, std::uint64_t gossip_id) {
  return sys.spawn(data_server, std::move(s), config, std::move(outcome), gossip_id);
}

} // namespace ecove::actors
