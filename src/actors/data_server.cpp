#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <iostream>
#include <optional>

#include <nlohmann/json.hpp>

#include "actors/exit_words.hpp"
#include "actors/actors.hpp"
#include "actors/bulk_transfer.hpp"
#include "actors/mesh_fetch.hpp"
#include "actors/progress_report.hpp"
#include "actors/stop_signal.hpp"
#include "actors/messages.hpp"
#include "actors/ring_change.hpp"
#include "actors/view_schedule.hpp"
#include "geometry/parallel_for.hpp"
#include "geometry/release_memory.hpp"
#include "actors/gossip/membership.hpp"
#include "actors/gossip/udp_node.hpp"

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
  /// The stage from the scene parts sent until every agent is ready (null outside it).
  std::shared_ptr<progress_report> setup_progress;
  std::string setup_stage;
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
  /// Of the current version, by position; shared with the workers that make scene parts.
  std::shared_ptr<const owner_plan> plan = std::make_shared<const owner_plan>();
  /// Owner-set proxies (complement masks, issue 26) by owner-set digest, made for proxy_peers
  /// sets: each set of `plan` has one once its scene parts went out. A set that stays as it was
  /// across a re-plan keeps its proxy; a takeover's merged set gets the union of its parts'.
  std::map<std::uint64_t, std::shared_ptr<const geometry::set_proxy>> proxies;
  std::uint32_t proxy_peers = 0;
  /// Proxies being built on a worker for the sets of version `version` (start_ring): the actor
  /// goes on meanwhile, and whoever needs them first waits (settle_proxies).
  struct proxy_build {
    std::uint32_t version = 0;
    std::vector<std::uint64_t> digests;
    std::future<std::vector<geometry::set_proxy>> built;
    std::int64_t begun_ns = 0;
  };
  std::optional<proxy_build> building;
  std::int64_t plan_ns = 0, proxies_ns = 0; ///< the current version's planning and proxy wall time
  /// Each agent's join_request::max_transfer_bytes (0: not said), by its handle's address.
  std::map<caf::actor_addr, std::uint64_t> transfer_limit;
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
  // -- standby data servers (issue 16)
  std::shared_ptr<gossip::udp_node> overlay; ///< null in one process: no standby there
  std::string self_name;
  std::uint32_t term = 1;          ///< gossiped as this data server's metadata version while primary
  bool standby = false;            ///< replicating `primary`; takes over when it goes
  bool have_replica = false;       ///< a ds_replica came (a standby without one cannot take over)
  data_server_actor primary;
  std::string primary_name;
  std::uint64_t primary_gossip = 0;
  std::vector<data_server_actor> standbys; ///< primary: who gets every ds_replica
  /// Primary: standbys' nodes fetching the mesh (mesh_fetch.hpp), by their requester's address:
  /// the bulk destination to drop when one goes down mid-transfer.
  std::map<caf::actor_addr, std::uint64_t> mesh_fetches;
  struct standby_compositor {
    std::string name;
    compositor_actor handle;
    std::uint64_t gossip = 0;
  };
  std::vector<standby_compositor> compositor_standbys; ///< in the order they registered
  bool taking_over = false;        ///< took over: waiting for the ring's nodes to reconnect
  bool takeover_resend = false;    ///< a node came back holding another version: plan and send afresh
  std::int64_t takeover_ns = 0;    ///< wall clock of the takeover
  std::vector<std::uint8_t> gone;  ///< taking over: agents the overlay declared dead meanwhile (not waited for)
  bool compositor_gone = false;    ///< taking over: the compositor died too (with the primary's node, or since)
  /// The highest owner-set version any rejoining agent held: every version planned from now on
  /// is above it (a primary may have sent a version and died before its replica went).
  std::uint32_t version_floor = 0;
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
  // Standbys end as the run does: with its status.
  for (const auto& b : st.standbys)
    if (rc == 0) self->send(b, stop_atom::value);
    else if (rc > 128) self->send(b, stop_request{rc - 128}); // stopped by a signal: the same status
    else self->send(b, cluster_failure{message});
  for (const auto& b : st.compositor_standbys) self->send(b.handle, stop_atom::value);
  self->quit();
}

/// Primary: every standby gets the state it would take over with (ds_replica's comment).
void replicate(ds_self self) {
  auto& st = self->state;
  if (st.standbys.empty()) return;
  ds_replica r;
  r.term = st.term;
  r.version = st.version;
  r.from_frame = st.from_frame;
  r.done = st.done;
  r.names = st.names; // before the first ring: none (the config's agents join a new primary afresh)
  for (std::size_t p = 0; p < st.names.size() && p < st.gossip.size(); ++p) {
    r.gossip_ids.push_back(st.gossip[p].id);
    r.gossip_incarnations.push_back(st.gossip[p].incarnation);
  }
  r.compositor_name = st.compositor_name;
  r.compositor_gossip = st.compositor_gossip;
  r.fragments_of = st.plan->fragments_of;
  if (st.plan->fragments_of.empty()) r.faces_of = st.plan->faces_of;
  r.digests = st.plan->digests;
  if (st.version > 0) r.memory = st.memory;
  r.events = st.events.dump();
  r.rebalance_pending = st.rebalance_pending;
  r.faces = st.sc->mesh.faces.size();
  r.fragments = st.sc->data.fragments.size();
  for (const auto& b : st.standbys) self->send(b, r);
}

/// Standby: the primary's state as its own. Returns what is wrong with it, or empty.
std::string adopt(ds_state& st, ds_replica& r) {
  if (r.faces != st.sc->mesh.faces.size() || r.fragments != st.sc->data.fragments.size())
    return "the primary's scene has " + std::to_string(r.faces) + " faces in " + std::to_string(r.fragments) +
           " fragments, this standby's copy " + std::to_string(st.sc->mesh.faces.size()) + " in " +
           std::to_string(st.sc->data.fragments.size()) + " (another mesh file, or other scene settings)";
  const std::size_t n = r.names.size();
  if (r.gossip_ids.size() != n || r.gossip_incarnations.size() != n || r.digests.size() != (r.version ? n : 0) ||
      r.memory.size() != (r.version ? n : 0) || (r.fragments_of.size() != (r.version ? n : 0) && r.faces_of.size() != (r.version ? n : 0)))
    return "the replica's ring of " + std::to_string(n) + " names has lists of other lengths";
  st.term = r.term;
  st.version = r.version;
  st.from_frame = r.from_frame;
  st.done = std::max(st.done, r.done);
  st.names = std::move(r.names);
  st.gossip.clear();
  for (std::size_t i = 0; i < n; ++i) st.gossip.push_back({r.gossip_ids[i], r.gossip_incarnations[i]});
  st.agents.assign(n, {});
  st.compositor_name = std::move(r.compositor_name);
  st.compositor_gossip = r.compositor_gossip;
  owner_plan plan;
  plan.digests = std::move(r.digests);
  if (!r.fragments_of.empty()) {
    // Jigsaw: a set's faces are its fragments' (scene_slicer's plan_of), rebuilt from this copy.
    const auto& frags = st.sc->data.fragments;
    for (const auto& fs : r.fragments_of) {
      std::vector<std::uint32_t> faces;
      for (const auto k : fs) {
        if (k >= frags.size()) return "the replica names fragment " + std::to_string(k) + " of " + std::to_string(frags.size());
        faces.insert(faces.end(), frags[k].faces.begin(), frags[k].faces.end());
      }
      std::sort(faces.begin(), faces.end());
      plan.faces_of.push_back(std::move(faces));
    }
    plan.fragments_of = std::move(r.fragments_of);
  } else {
    plan.faces_of = std::move(r.faces_of);
  }
  st.plan = std::make_shared<const owner_plan>(std::move(plan));
  st.memory = std::move(r.memory);
  try {
    st.events = nlohmann::json::parse(r.events);
  } catch (const std::exception& e) {
    return std::string("the replica's events do not parse: ") + e.what();
  }
  st.rebalance_pending = r.rebalance_pending;
  return {};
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
                     {"fragments", st.plan->fragments_of.empty() ? 0 : st.plan->fragments_of[p].size()},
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
                        {"normals_ms", st.sc->normals_ms},
                        {"nodes", nodes}, {"membership_events", st.events}}
      .dump();
}

/// A new owner-set version (one more, and above any an agent holds), rendering from the first
/// frame not yet written; nobody is ready for it yet.
void begin_version(ds_state& st) {
  st.version = std::max(st.version, st.version_floor) + 1;
  st.from_frame = st.done;
  st.next_dispatch = st.done;
  st.running = false;
  st.ready = 0;
}

/// Positions of `plan`'s sets whose proxies the cache lacks (all of them when the number of
/// sets changed: a proxy keeps budget / (P - 1) of its set).
std::vector<std::uint32_t> missing_proxies(ds_state& st, const owner_plan& plan) {
  const auto peers = static_cast<std::uint32_t>(plan.faces_of.size());
  if (st.proxy_peers != peers) st.proxies.clear();
  st.proxy_peers = peers;
  std::vector<std::uint32_t> missing;
  for (std::uint32_t p = 0; p < peers; ++p)
    if (!st.proxies.count(plan.digests[p])) missing.push_back(p);
  return missing;
}

/// Starts building the proxies of `plan`'s sets at `missing` on a worker (which runs the pool),
/// as st.building for `version`; `done` runs on the worker once they are built. The worker
/// reads the scene and the plan only, and reports progress through the compositor's handle.
void launch_proxies(ds_state& st, std::shared_ptr<const owner_plan> plan, const std::vector<std::uint32_t>& missing,
                    std::uint32_t version, std::function<void()> done) {
  ds_state::proxy_build b;
  b.version = version;
  for (auto p : missing) b.digests.push_back(plan->digests[p]);
  b.begun_ns = wall_ns();
  const compositor_actor to = st.compositor;
  // The mesh's frame (a pass over its vertices) is taken on the worker, once, for the error
  // bound and the proxies both: not on the data server's thread.
  b.built = std::async(std::launch::async, [sc = st.sc, cfg = st.cfg, plan = std::move(plan), missing, to, done = std::move(done)] {
    progress_report report("data server", [to](std::string json) {
      if (to) caf::anon_send(to, stage_progress{std::move(json)});
    });
    const std::string stage = "mask proxies of " + std::to_string(missing.size()) + " owner sets";
    report(stage, 0.0);
    std::vector<std::span<const std::uint32_t>> sets;
    for (auto p : missing) sets.emplace_back(plan->faces_of[p]);
    const geometry::proxy_frame frame = geometry::frame_of(sc->mesh);
    const auto m = mask_simplification_of(*sc, cfg, static_cast<std::uint32_t>(plan->faces_of.size()), frame);
    auto built = geometry::build_set_proxies(sc->mesh, frame, sets, m.fraction, m.options, 0, [&](double f) { report(stage, f); });
    report.clear();
    if (done) done();
    return built;
  });
  st.building = std::move(b);
}

/// Waits for the proxies in flight, if any, and caches them.
void settle_proxies(ds_state& st) {
  if (!st.building) return;
  auto built = st.building->built.get();
  const std::int64_t ms = (wall_ns() - st.building->begun_ns) / 1'000'000;
  std::cerr << "data server: masks: " << built.size() << " owner-set proxies built (" << ms << " ms)" << std::endl;
  st.proxies_ns = wall_ns() - st.building->begun_ns;
  for (std::size_t i = 0; i < built.size(); ++i)
    st.proxies[st.building->digests[i]] = std::make_shared<const geometry::set_proxy>(std::move(built[i]));
  st.building.reset();
  geometry::release_free_memory(); // the workers' copies of the sets
}

/// The proxies of `plan`'s sets by position (empty unless uses_proxies), those the cache lacks
/// built now (the actor waits); the cache then holds `plan`'s sets only.
std::vector<const geometry::set_proxy*> proxies_of(ds_state& st, const std::shared_ptr<const owner_plan>& plan) {
  if (!uses_proxies(st.cfg)) return {};
  settle_proxies(st);
  const auto missing = missing_proxies(st, *plan);
  if (!missing.empty()) {
    launch_proxies(st, plan, missing, st.version, {});
    settle_proxies(st);
  }
  std::map<std::uint64_t, std::shared_ptr<const geometry::set_proxy>> kept;
  std::vector<const geometry::set_proxy*> out;
  for (std::size_t p = 0; p < plan->faces_of.size(); ++p) {
    kept[plan->digests[p]] = st.proxies[plan->digests[p]];
    out.push_back(kept[plan->digests[p]].get());
  }
  st.proxies = std::move(kept);
  return out;
}

void send_ring(ds_self self);

/// Plans owner sets for the ring as it stands (CAMP) and sends every agent its full share: the
/// first ring, and every re-plan (a node joined, or the rebalance after a loss).
void start_ring(ds_self self) {
  auto& st = self->state;
  const auto peers = static_cast<std::uint32_t>(st.agents.size());
  const bool first = st.plan->faces_of.empty();
  begin_version(st);
  ++st.progress; // a ring forming is progress too: the startup deadline runs from it
  // The first ring: CAMP from scratch; after a join or a takeover: its incremental re-plan.
  const std::int64_t t0 = wall_ns();
  owner_plan next = first ? plan_owners(*st.sc, st.cfg, peers) : replan_owners(*st.sc, st.cfg, *st.plan, peers);
  const std::int64_t t1 = wall_ns();
  if (!first && !st.events.empty()) { // after a join or a rebalance (record_event)
    if (st.cfg.mode == render_mode::jigsaw) st.events.back()["fragments_moved"] = fragments_moved(*st.plan, next);
    if (st.compositor) self->send(st.compositor, ring_event{st.events.back().dump()});
  }
  st.plan = std::make_shared<const owner_plan>(std::move(next));
  st.memory.assign(peers, {});
  settle_proxies(st); // a build for an earlier version (this re-plan came during it)
  st.plan_ns = t1 - t0;
  st.proxies_ns = 0;
  if (uses_proxies(st.cfg)) {
    const auto missing = missing_proxies(st, *st.plan);
    if (!missing.empty()) { // built on a worker; the actor goes on, and send_ring follows
      const auto me = caf::actor_cast<data_server_actor>(self);
      launch_proxies(st, st.plan, missing, st.version,
                     [me, v = st.version] { caf::anon_send(me, proxies_atom::value, v); });
      return;
    }
  }
  send_ring(self);
}

/// start_ring's second half, once the plan's proxies are built: makes and sends every agent its
/// scene part.
void send_ring(ds_self self) {
  auto& st = self->state;
  const auto peers = static_cast<std::uint32_t>(st.agents.size());
  const auto proxies = proxies_of(st, st.plan);
  const std::int64_t t2 = wall_ns();
  // With masks from proxies, an agent on another node gets a part made on a worker while the
  // one before it is sent, one at a time (bulk_out::start_made): the data server holds two
  // parts, not all (at dragon x64, 0.5 GB each). Its size is counted first (scene_part_size).
  // The other parts are built on the machine's cores, then moved (same node) or packed there
  // and sent. Each part reads the scene, the plan and the proxies only.
  std::vector<std::uint8_t> later(peers, 0);
  for (std::uint32_t p = 0; p < peers; ++p) later[p] = uses_proxies(st.cfg) && st.agents[p].node() != self->node();
  std::vector<scene_part> parts(peers);
  std::vector<std::string> notes(peers);
  std::vector<part_size> size(peers);
  std::vector<std::optional<std::vector<std::uint8_t>>> packed(peers);
  geometry::parallel_for(peers, 0, [&](std::size_t p) {
    if (later[p]) {
      size[p] = scene_part_size(*st.sc, *st.plan, static_cast<std::uint32_t>(p), proxies);
      return;
    }
    parts[p] = make_scene_part(*st.sc, st.cfg, *st.plan, static_cast<std::uint32_t>(p), proxies, &notes[p]);
    size[p] = {block_bytes(parts[p].own), block_bytes(parts[p].masks) + block_bytes(parts[p].exact_masks)};
    if (st.agents[p].node() != self->node()) packed[p] = take_blocks(parts[p]);
  });
  // Refused here, before any byte goes, rather than by the agent part-way through.
  for (std::uint32_t p = 0; p < peers; ++p) {
    const std::uint64_t need = size[p].own + size[p].masks;
    const auto limit = st.transfer_limit.find(st.agents[p].address());
    if (limit != st.transfer_limit.end() && limit->second > 0 && need > limit->second && st.agents[p].node() != self->node())
      return finish(self, 1,
                    "agent " + st.names[p] + "'s scene part is " + std::to_string(need >> 20) + " MiB (own faces " +
                        std::to_string(size[p].own >> 20) + " MiB, masks " + std::to_string(size[p].masks >> 20) +
                        " MiB), more than the " +
                        std::to_string(limit->second >> 20) + " MiB its node can hold (3/4 of its memory): run more agents, " +
                        "or complement masks instead of exact");
  }
  // The ring's fields of part p (its settings and blocks are make_scene_part's): copied, so a
  // worker can set them on a part it makes.
  struct ring_fields {
    std::uint32_t version = 0;
    std::uint64_t from_frame = 0, next_gossip = 0, compositor_gossip = 0;
    agent_actor next, previous;
    compositor_actor compositor;
    bool silent = false;
    void apply(scene_part& part) const {
      part.version = version;
      part.from_frame = from_frame;
      part.next = next;
      part.previous = previous;
      part.compositor = compositor;
      part.next_gossip = next_gossip;
      part.compositor_gossip = compositor_gossip;
      part.silent = silent;
    }
  };
  const auto ring_of = [&](std::uint32_t p) {
    ring_fields r{st.version, st.from_frame, st.gossip[(p + 1) % peers].id, st.compositor_gossip,
                  st.agents[(p + 1) % peers], st.agents[(p + peers - 1) % peers], st.compositor};
    for (const auto& s : st.cfg.silent_agents) r.silent |= s == st.names[p];
    return r;
  };
  std::size_t made_later = 0;
  for (std::uint32_t p = 0; p < peers; ++p) {
    if (later[p]) {
      ++made_later;
      std::vector<std::shared_ptr<const geometry::set_proxy>> held;
      for (std::uint32_t q = 0; q < peers; ++q) held.push_back(st.proxies.at(st.plan->digests[q]));
      auto msg = std::make_shared<scene_part>();
      auto make = [sc = st.sc, cfg = st.cfg, plan = st.plan, held = std::move(held), p, ring = ring_of(p), msg] {
        std::vector<const geometry::set_proxy*> refs;
        for (const auto& h : held) refs.push_back(h.get());
        std::string note;
        scene_part part = make_scene_part(*sc, cfg, *plan, p, refs, &note);
        if (!note.empty()) std::cerr << "data server: " << note << std::endl;
        ring.apply(part);
        std::vector<std::uint8_t> bytes = take_blocks(part);
        *msg = std::move(part); // read by the actor once the bytes are taken (future::get)
        return bytes;
      };
      send_made(self, st.bulk, st.agents[p], std::move(msg), std::move(make));
      continue;
    }
    scene_part part = std::move(parts[p]);
    if (!notes[p].empty()) std::cerr << "data server: " << notes[p] << std::endl;
    ring_of(p).apply(part);
    if (packed[p]) send_taken(self, st.bulk, st.agents[p], std::move(part), std::move(*packed[p]));
    else send_bulky(self, st.bulk, st.agents[p], std::move(part));
  }
  std::cerr << "data server: version " << st.version << ": " << peers << " owner sets planned in " << st.plan_ns / 1'000'000
            << " ms, mask proxies in " << st.proxies_ns / 1'000'000 << " ms, scene parts built in " << (wall_ns() - t2) / 1'000'000
            << " ms" << (made_later ? " (" + std::to_string(made_later) + " made while the one before it is sent)" : std::string())
            << std::endl;
  // The parts' transfer and the agents' setup, reported as agents report ready.
  const compositor_actor to = st.compositor;
  st.setup_progress = std::make_shared<progress_report>("data server", [to](std::string json) {
    if (to) caf::anon_send(to, stage_progress{std::move(json)});
  });
  st.setup_stage = "scene parts to " + std::to_string(peers) + " agents, and their setup";
  (*st.setup_progress)(st.setup_stage, 0.0);
  replicate(self);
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
  const owner_plan next = plan_after_takeover(*st.plan, to);
  std::vector<std::string> names;
  std::vector<agent_actor> agents;
  std::vector<ds_state::member> gossip;
  for (auto p : to.survivors) {
    names.push_back(st.names[p]);
    agents.push_back(st.agents[p]);
    gossip.push_back(st.gossip[p]);
  }
  // If it is alive after all (frozen, cut off), it must not go on as if in the ring: it rejoins.
  // (No handle: it never reconnected to a data server that took over.)
  if (st.agents[position]) {
    self->send(st.agents[position], evicted_atom::value);
    st.bulk.drop(actor_key(st.agents[position].address()));
  }
  begin_version(st);
  const auto peers = static_cast<std::uint32_t>(agents.size());
  // Each new set is a union of old ones: its complement is the union of the other old sets'
  // proxies (built with the old plan; a standby that never built them builds them now).
  const auto old_proxies = proxies_of(st, st.plan);
  const auto n_old = static_cast<std::uint32_t>(st.plan->faces_of.size());
  std::vector<std::uint32_t> new_of_old(n_old, UINT32_MAX); // old position -> the new set it is part of (plan_after_takeover)
  for (std::uint32_t i = 0; i < peers; ++i) {
    new_of_old[to.survivors[i]] = i;
    if (to.takes_buddy[i]) new_of_old[(to.survivors[i] + 1) % n_old] = i;
    for (auto d : to.from_data_server[i]) new_of_old[d] = i;
  }
  std::string takers;
  for (std::uint32_t i = 0; i < peers; ++i) {
    ring_update u;
    u.version = st.version;
    u.from_frame = st.from_frame;
    u.peer = i;
    u.agents = peers;
    u.digest = next.digests[i];
    u.take_buddy = to.takes_buddy[i];
    // Its next is the agent it was, holding the set it held: the buddy set it has stays current.
    const std::uint32_t j = (i + 1) % peers, n_before = static_cast<std::uint32_t>(st.agents.size());
    u.buddy_unchanged = peers > 1 && to.survivors[j] == (to.survivors[i] + 1) % n_before && !to.takes_buddy[j] &&
                        to.from_data_server[j].empty();
    if (!to.from_data_server[i].empty()) {
      std::vector<std::uint32_t> faces, frags;
      for (auto d : to.from_data_server[i]) {
        faces.insert(faces.end(), st.plan->faces_of[d].begin(), st.plan->faces_of[d].end());
        if (!st.plan->fragments_of.empty())
          frags.insert(frags.end(), st.plan->fragments_of[d].begin(), st.plan->fragments_of[d].end());
      }
      u.extra = make_face_block(*st.sc, faces, true);
      std::sort(frags.begin(), frags.end());
      u.extra.fragments = frags;
      takers += (takers.empty() ? "" : "; ") + names[i] + " gets its set from the data server's copy";
    }
    if (u.take_buddy) takers += (takers.empty() ? "" : "; ") + names[i] + " takes over its buddy set";
    if (st.cfg.mode == render_mode::jigsaw && st.cfg.masks == mask_mode::complement && (u.take_buddy || !u.extra.face_ids.empty())) {
      u.new_masks = true; // its old complement covers faces it now owns
      if (uses_proxies(st.cfg)) {
        std::vector<const geometry::set_proxy*> others;
        for (std::uint32_t q = 0; q < n_old; ++q)
          if (new_of_old[q] != i) others.push_back(old_proxies[q]);
        u.masks = complement_block(*st.sc, others);
      } else {
        u.masks = complement_block(*st.sc, st.cfg, next.faces_of[i]);
      }
    }
    u.next = agents[(i + 1) % peers];
    u.previous = agents[(i + peers - 1) % peers];
    u.compositor = st.compositor;
    u.next_gossip = gossip[(i + 1) % peers].id;
    u.compositor_gossip = st.compositor_gossip;
    send_bulky(self, st.bulk, agents[i], std::move(u));
  }
  if (uses_proxies(st.cfg)) { // the merged sets' proxies: the union of their parts' (simplifies nothing)
    std::map<std::uint64_t, std::shared_ptr<const geometry::set_proxy>> merged;
    for (std::uint32_t i = 0; i < peers; ++i) {
      geometry::set_proxy m;
      for (std::uint32_t q = 0; q < n_old; ++q)
        if (new_of_old[q] == i) {
          m.triangles.insert(m.triangles.end(), old_proxies[q]->triangles.begin(), old_proxies[q]->triangles.end());
          m.source_triangles += old_proxies[q]->source_triangles;
          m.error = std::max(m.error, old_proxies[q]->error);
          m.simplified |= old_proxies[q]->simplified;
        }
      merged[next.digests[i]] = std::make_shared<const geometry::set_proxy>(std::move(m));
    }
    st.proxies = std::move(merged);
    st.proxy_peers = peers;
  }
  st.names = std::move(names);
  st.agents = std::move(agents);
  st.gossip = std::move(gossip);
  st.plan = std::make_shared<const owner_plan>(next);
  st.memory.assign(peers, {});
  st.rebalance_pending = true;
  record_event(self, {{"event", "lost"}, {"agent", name}, {"how", how}, {"wall_ns", t}, {"version", st.version},
                      {"from_frame", st.from_frame}, {"agents_left", peers}});
  std::cerr << "data server: agent " << name << " lost (" << how << "); " << takers << "; ring of " << peers
            << " from frame " << st.from_frame << " (version " << st.version << ")" << std::endl;
  replicate(self);
}

/// A standby that took over, every agent of the ring back with the set it held: the same sets
/// under a new version from the first frame not yet written; nothing is sent that they hold.
void resume_ring(ds_self self) {
  auto& st = self->state;
  begin_version(st);
  const auto peers = static_cast<std::uint32_t>(st.agents.size());
  st.memory.assign(peers, {});
  for (std::uint32_t i = 0; i < peers; ++i) {
    ring_update u;
    u.version = st.version;
    u.from_frame = st.from_frame;
    u.peer = i;
    u.agents = peers;
    u.digest = st.plan->digests[i];
    u.buddy_unchanged = peers > 1;
    u.next = st.agents[(i + 1) % peers];
    u.previous = st.agents[(i + peers - 1) % peers];
    u.compositor = st.compositor;
    u.next_gossip = st.gossip[(i + 1) % peers].id;
    u.compositor_gossip = st.compositor_gossip;
    send_bulky(self, st.bulk, st.agents[i], std::move(u));
  }
  std::cerr << "data server: ring of " << peers << " resumed from frame " << st.from_frame << " (version " << st.version
            << "), every owner set where it was" << std::endl;
  replicate(self);
}

/// Taking over: every agent of the ring is back or known dead, and the compositor is back (or
/// known dead with a standby compositor there to replace it).
bool takeover_complete(const ds_state& st) {
  for (std::size_t p = 0; p < st.agents.size(); ++p)
    if (!st.agents[p] && !(p < st.gone.size() && st.gone[p])) return false;
  return st.compositor || (st.compositor_gone && !st.compositor_standbys.empty());
}

/// The wait after a takeover is over (everyone back, or takeover_atom): the ring goes on
/// without whoever did not come back, like after any loss.
void end_takeover(ds_self self) {
  auto& st = self->state;
  if (!st.taking_over) return;
  st.taking_over = false;
  if (!st.until_stopped() && st.done >= st.cfg.frames) return finish(self, 0, "all " + std::to_string(st.cfg.frames) + " frames written");
  if (!st.compositor) {
    // It died with the primary (their node, say): a standby compositor that came back takes over.
    if (st.compositor_standbys.empty())
      return finish(self, 1, "compositor " + st.compositor_name + " did not reconnect to data server " + st.self_name +
                                 " after the takeover");
    const auto next = st.compositor_standbys.front();
    st.compositor_standbys.erase(st.compositor_standbys.begin());
    std::cerr << "data server: compositor " << st.compositor_name << " did not come back; standby compositor " << next.name
              << " takes over from frame " << st.done << std::endl;
    st.events.back()["compositor_replaced_by"] = next.name;
    st.compositor = next.handle;
    st.compositor_name = next.name;
    st.compositor_gossip = next.gossip;
  }
  std::size_t back = 0;
  for (const auto& a : st.agents) back += a ? 1 : 0;
  if (back == 0) return finish(self, 1, "no agent reconnected to data server " + st.self_name + " after the takeover");
  std::cerr << "data server: " << back << " of " << st.agents.size() << " agents and the compositor are back after "
            << (wall_ns() - st.takeover_ns) / 1'000'000 << " ms" << std::endl;
  st.events.back()["nodes_back_ms"] = double(wall_ns() - st.takeover_ns) * 1e-6;
  st.events.back()["agents_back"] = back;
  st.events.back()["resumed_from_frame"] = st.done;
  if (st.compositor) self->send(st.compositor, ring_event{st.events.back().dump()});
  if (st.takeover_resend) {
    // Someone holds another version (the primary died between ring updates): plan afresh over
    // those who are back, as after a join.
    std::vector<std::string> names;
    std::vector<agent_actor> agents;
    std::vector<ds_state::member> gossip;
    for (std::size_t p = 0; p < st.agents.size(); ++p)
      if (st.agents[p]) {
        names.push_back(st.names[p]);
        agents.push_back(st.agents[p]);
        gossip.push_back(st.gossip[p]);
      }
    st.names = std::move(names);
    st.agents = std::move(agents);
    st.gossip = std::move(gossip);
    st.plan = std::make_shared<const owner_plan>(plan_owners(*st.sc, st.cfg, static_cast<std::uint32_t>(st.agents.size())));
    return start_ring(self);
  }
  if (back == st.agents.size()) return resume_ring(self);
  for (;;) {
    std::uint32_t missing = 0;
    while (missing < st.agents.size() && st.agents[missing]) ++missing;
    if (missing == st.agents.size()) return;
    lose_agent(self, missing, "did not reconnect to data server " + st.self_name + " after the takeover");
    if (st.finished) return;
  }
}

/// The compositor is gone (`how`): the first standby compositor takes over (the agents send to
/// it from a new version on, from the first frame not yet written), or the run ends.
void lose_compositor(ds_self self, const std::string& how) {
  auto& st = self->state;
  if (st.compositor_standbys.empty()) return finish(self, 1, "compositor " + st.compositor_name + " went down (" + how + ")");
  const auto next = st.compositor_standbys.front();
  st.compositor_standbys.erase(st.compositor_standbys.begin());
  record_event(self, {{"event", "compositor_lost"}, {"compositor", st.compositor_name}, {"how", how}, {"by", next.name},
                      {"wall_ns", wall_ns()}, {"from_frame", st.done}, {"version", st.version}},
               false);
  std::cerr << "data server: compositor " << st.compositor_name << " lost (" << how << "); standby compositor " << next.name
            << " takes over from frame " << st.done << std::endl;
  st.compositor = next.handle;
  st.compositor_name = next.name;
  st.compositor_gossip = next.gossip;
  if (st.version > 0 && !st.taking_over) resume_ring(self);
  else replicate(self);
}

/// Standby: the primary is gone (`how`). The first standby alive in config order takes over as
/// term + 1 (gossiped, so a primary that comes back sees it and steps down); the ring's nodes
/// reconnect to it and the ring goes on from the first frame not yet written.
void take_over(ds_self self, const std::string& how) {
  auto& st = self->state;
  if (!st.standby || st.finished) return;
  if (!st.until_stopped() && st.done >= st.cfg.frames) return finish(self, 0, "the primary ended the run");
  if (st.overlay) {
    // Split-brain guard: only the first live data server after the lost primary acts.
    for (const auto* n : st.cfg.standby_data_servers()) {
      if (n->name == st.self_name) break;
      std::uint64_t id = 0;
      try {
        id = gossip::address_id(n->host == "localhost" ? "127.0.0.1" : n->host, n->port);
      } catch (const std::exception&) {
        continue; // not an IPv4 address: not on the overlay
      }
      if (id == st.primary_gossip) continue; // the one lost (a standby that had taken over): its connection said so
      for (const auto& m : st.overlay->members())
        if (m.id == id && (m.state == gossip::member_state::alive || m.state == gossip::member_state::suspect)) {
          std::cerr << "data server " << st.self_name << ": primary lost (" << how << "); " << n->name
                    << " comes first and takes over" << std::endl;
          return;
        }
    }
  }
  st.standby = false;
  ++st.term;
  st.takeover_ns = wall_ns();
  if (st.overlay) st.overlay->set_metadata(gossip::pack_metadata(gossip::role::data_server, st.term));
  record_event(self, {{"event", "data_server_lost"}, {"data_server", st.primary_name}, {"how", how}, {"by", st.self_name},
                      {"term", st.term}, {"wall_ns", st.takeover_ns}, {"from_frame", st.done}, {"version", st.version}},
               false);
  std::cerr << "data server " << st.self_name << ": primary " << st.primary_name << " lost (" << how << "); taking over as term "
            << st.term << (st.have_replica && st.version > 0 ? " with the ring of version " + std::to_string(st.version) : "")
            << std::endl;
  if (!st.have_replica || st.version == 0) {
    // No ring yet: a primary from the start; the nodes join it afresh.
    std::vector<std::string> names;
    for (const auto* a : st.cfg.agents()) names.push_back(a->name);
    st.members = std::make_unique<static_membership>(names);
    st.names.clear();
    st.agents.assign(names.size(), {});
    st.gossip.assign(names.size(), {});
    st.version = 0;
    return;
  }
  st.taking_over = true;
  st.agents.assign(st.names.size(), {});
  st.gone.assign(st.names.size(), 0);
  st.compositor_gone = st.compositor_gossip != 0 && st.compositor_gossip == st.primary_gossip; // on the primary's node
  st.compositor = nullptr;
  const double wait_s = std::max(3.0, 6.0 * st.cfg.connection_timeout * 1e-3);
  self->delayed_send(self, std::chrono::milliseconds(static_cast<long>(wait_s * 1000)), takeover_atom::value);
}

/// Where a data-server node comes in the config (0: the first), by its overlay id; large if none.
std::size_t data_server_rank(const cluster_config& c, std::uint64_t id) {
  std::size_t k = 0;
  for (const auto& n : c.nodes) {
    if (!n.has(node_role::data_server)) continue;
    try {
      if (gossip::address_id(n.host == "localhost" ? "127.0.0.1" : n.host, n.port) == id) return k;
    } catch (const std::exception&) {
    }
    ++k;
  }
  return std::size_t(-1);
}

/// Primary: a data server of a higher term is alive (this one was declared dead, frozen or cut
/// off, and a standby took over): this one leaves the run to it and rejoins as its standby.
bool step_down_if_superseded(ds_self self) {
  auto& st = self->state;
  if (st.standby || !st.overlay || st.finished) return false;
  for (const auto& m : st.overlay->members()) {
    if (m.id == st.self_gossip || m.state != gossip::member_state::alive) continue;
    if (gossip::role_of(m.owner_set_version) != gossip::role::data_server) continue;
    // A higher term wins; two of one term (two standbys that each saw the other dead): the
    // first in config order.
    const auto term = gossip::version_of(m.owner_set_version);
    if (term < st.term || (term == st.term && data_server_rank(st.cfg, m.id) > data_server_rank(st.cfg, st.self_gossip))) continue;
    const std::string who = gossip::address_text(m.id);
    std::cerr << "data server " << st.self_name << ": " << who << " took over as term " << gossip::version_of(m.owner_set_version)
              << " (this one: term " << st.term << "); stepping down to rejoin as its standby" << std::endl;
    st.finished = true;
    st.outcome->set(stepped_down_rc, who);
    self->quit();
    return true;
  }
  return false;
}

data_server_actor::behavior_type data_server(ds_self self, std::shared_ptr<const scene> s, cluster_config cfg,
                          std::shared_ptr<run_outcome> outcome, std::uint64_t gossip_id,
                          std::shared_ptr<gossip::udp_node> overlay, std::string self_name, bool standby) {
  auto& st = self->state;
  st.self_gossip = gossip_id;
  st.overlay = std::move(overlay);
  st.self_name = std::move(self_name);
  st.standby = standby;
  {
    // Whom a standby replicates: the config's first data server, or the successor a primary
    // that stepped down now stands by for (ECOVE_STANDBY_OF, runtime.cpp).
    const auto& p = cfg.data_server();
    const char* successor = std::getenv("ECOVE_STANDBY_OF");
    std::string host = p.host == "localhost" ? "127.0.0.1" : p.host;
    unsigned long port = p.port;
    st.primary_name = p.name;
    if (standby && successor && *successor) {
      const std::string text = successor;
      const auto colon = text.rfind(':');
      host = text.substr(0, colon);
      port = std::strtoul(text.c_str() + colon + 1, nullptr, 10);
      st.primary_name = text;
    }
    try {
      st.primary_gossip = gossip::address_id(host, static_cast<std::uint16_t>(port));
    } catch (const std::exception&) {
      st.primary_gossip = 0; // a host name: the primary is then watched by its connection only
    }
  }
  if (st.overlay && !st.standby) st.overlay->set_metadata(gossip::pack_metadata(gossip::role::data_server, st.term));
  st.sc = std::move(s);
  st.outcome = std::move(outcome);
  std::vector<std::string> names;
  for (const auto* a : cfg.agents()) names.push_back(a->name);
  st.members = std::make_unique<static_membership>(names);
  st.agents.resize(names.size());
  st.gossip.resize(names.size());
  st.cfg = std::move(cfg);
  st.views.emplace(home_view(st.cfg), st.cfg.frames);
  self->set_down_handler([=](caf::down_msg& msg) {
    auto& st = self->state;
    if (st.finished) return;
    if (st.primary && st.primary.address() == msg.source) return take_over(self, "connection lost: " + exit_in_words(msg.reason));
    if (const auto f = st.mesh_fetches.find(msg.source); f != st.mesh_fetches.end()) { // done, or gone mid-transfer
      st.bulk.drop(f->second);
      st.mesh_fetches.erase(f);
      return;
    }
    if (std::erase_if(st.standbys, [&](const data_server_actor& b) { return b.address() == msg.source; })) {
      std::cerr << "data server: a standby went down (" << exit_in_words(msg.reason) << ")" << std::endl;
      return;
    }
    if (step_down_if_superseded(self)) return;
    if (std::erase_if(st.compositor_standbys, [&](const auto& b) { return b.handle.address() == msg.source; })) return;
    if (st.taking_over) { // one that came back and went again: waited for no more
      for (std::uint32_t p = 0; p < st.agents.size(); ++p)
        if (st.agents[p] && st.agents[p].address() == msg.source) st.agents[p] = nullptr, st.gone[p] = 1;
      if (st.compositor && st.compositor.address() == msg.source) st.compositor = nullptr, st.compositor_gone = true;
      if (takeover_complete(st)) end_takeover(self);
      return;
    }
    if (st.compositor && st.compositor.address() == msg.source) return lose_compositor(self, exit_in_words(msg.reason));
    if (std::erase_if(st.newcomers, [&](const join_request& n) { return n.handle.address() == msg.source; }))
      return; // not in a ring yet: it is simply not in the first one
    for (std::uint32_t p = 0; p < st.agents.size(); ++p)
      if (st.agents[p] && st.agents[p].address() == msg.source) {
        if (st.version == 0)
          return finish(self, 1, "agent " + st.members->running_order()[p] + " went down (" + exit_in_words(msg.reason) +
                                     ") before the first ring formed");
        return lose_agent(self, p, "seen by the data server: " + exit_in_words(msg.reason));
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
        if (j.role == node_role::agent && j.handle) st.transfer_limit[j.handle.address()] = j.max_transfer_bytes;
        if (const std::string bad = node_name_error(j.name); !bad.empty())
          return refuse(j, "its name " + bad, false);
        if (j.role == node_role::data_server) {
          // Any other data-server node of the config (the first one too: back as a standby
          // after it stepped down).
          bool configured = false;
          for (const auto& n : st.cfg.nodes) configured |= n.name == j.name && n.name != st.self_name && n.has(node_role::data_server);
          if (!configured) return refuse(j, "it joins as a data server but is no other data-server node of the config", false);
          if (st.standby) return refuse(j, "this data server is a standby too", false);
          const auto b = caf::actor_cast<data_server_actor>(j.handle);
          st.standbys.push_back(b);
          self->monitor(b);
          std::cerr << "data server: standby " << j.name << " registered" << std::endl;
          return replicate(self);
        }
        if (j.role != node_role::agent && j.role != node_role::compositor)
          return refuse(j, "it joins as " + (is_named(j.role) ? std::string(name_of(j.role)) : "role " + std::to_string(unsigned(j.role))) +
                               " (expected agent or compositor)", false);
        if (st.standby) {
          std::string why = "data server " + st.self_name + " is a standby (" + st.primary_name + " is the primary)";
          if (j.handle) caf::anon_send(j.handle, join_refused{why, true, 100});
          return;
        }
        if (j.role == node_role::compositor && j.standby) {
          bool configured = false;
          for (const auto* n : st.cfg.standby_compositors()) configured |= n->name == j.name;
          if (!configured) return refuse(j, "it joins as a standby compositor but is no compositor after the first in the config", false);
          st.compositor_standbys.push_back({j.name, caf::actor_cast<compositor_actor>(j.handle), j.gossip_id});
          self->monitor(j.handle);
          std::cerr << "data server: standby compositor " << j.name << " registered" << std::endl;
          if (st.taking_over && takeover_complete(st)) end_takeover(self);
          return;
        }
        if (st.taking_over) {
          // Back after the takeover: the ring's nodes with what they hold.
          if (j.role == node_role::compositor) {
            if (j.name != st.compositor_name) return refuse(j, "the ring's compositor is " + st.compositor_name, false);
            st.compositor = caf::actor_cast<compositor_actor>(j.handle);
            st.compositor_gossip = j.gossip_id;
            st.done = std::max(st.done, j.written);
            self->monitor(j.handle);
          } else {
            std::uint32_t p = 0;
            while (p < st.names.size() && st.names[p] != j.name) ++p;
            if (p == st.names.size()) {
              if (j.handle) caf::anon_send(j.handle, join_refused{"data server " + st.self_name + " is taking over; joins wait", true, 500});
              return;
            }
            st.agents[p] = caf::actor_cast<agent_actor>(j.handle);
            st.gossip[p] = {j.gossip_id, j.gossip_incarnation};
            st.version_floor = std::max(st.version_floor, j.held_version);
            self->monitor(j.handle);
            if (j.held_version != st.version || j.held_peer != p || j.held_digest != st.plan->digests[p]) {
              std::cerr << "data server: agent " << j.name << " is back holding version " << j.held_version << " (the ring's: "
                        << st.version << "): its set is sent again" << std::endl;
              st.takeover_resend = true;
            }
          }
          if (takeover_complete(st)) end_takeover(self);
          return;
        }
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
        if (st.finished || e.node == 0) return;
        // A data server of a higher term: this one was superseded (standby.md's split-brain rule).
        if ((e.what == gossip::event::joined || e.what == gossip::event::alive || e.what == gossip::event::metadata_changed) &&
            gossip::role_of(e.metadata) == gossip::role::data_server && gossip::version_of(e.metadata) >= st.term) {
          if (!st.standby) {
            step_down_if_superseded(self);
          } else if (gossip::version_of(e.metadata) > st.term && e.node != st.primary_gossip) {
            // Another standby took over: this one becomes its standby (the node runs again with
            // ECOVE_STANDBY_OF, as a primary that stepped down does), so the role keeps a successor.
            const std::string who = gossip::address_text(e.node);
            std::cerr << "standby data server " << st.self_name << ": " << who << " took over as term "
                      << gossip::version_of(e.metadata) << "; rejoining as its standby" << std::endl;
            st.finished = true;
            st.outcome->set(stepped_down_rc, who);
            self->quit();
          }
          return;
        }
        if (e.what != gossip::event::failed && e.what != gossip::event::left) return;
        const std::string how = e.what == gossip::event::failed ? "gossip: declared dead (SWIM)" : "gossip: left";
        if (st.standby) {
          // A goodbye ("left") comes at the run's end, after the stop on the primary's connection;
          // a primary that stops otherwise closes that connection (down_msg): no takeover here.
          if (e.node == st.primary_gossip && e.what == gossip::event::failed) take_over(self, how);
          return;
        }
        if (st.taking_over) {
          for (std::uint32_t p = 0; p < st.gossip.size(); ++p)
            if (st.gossip[p].id == e.node && !st.agents[p]) st.gone[p] = 1;
          if (e.node == st.compositor_gossip && !st.compositor) st.compositor_gone = true;
          if (takeover_complete(st)) end_takeover(self);
          return;
        }
        if (step_down_if_superseded(self)) return;
        if (e.node == st.compositor_gossip) return lose_compositor(self, how);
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
        if (st.finished || st.standby || st.taking_over || r.memory.version != st.version || r.memory.peer >= st.memory.size()) return;
        ++st.progress;
        st.memory[r.memory.peer] = r.memory;
        ++st.ready;
        if (st.setup_progress) (*st.setup_progress)(st.setup_stage, double(st.ready) / double(st.agents.size()));
        if (st.ready < st.agents.size()) return;
        st.setup_progress.reset();
        const bool first_ready = !st.ever_running && st.term == 1; // after a takeover: "again"
        st.running = true;
        st.ever_running = true;
        const std::uint64_t left = st.until_stopped() ? frame_plan::until_stopped : st.cfg.frames - st.from_frame;
        self->send(st.compositor, frame_plan{st.version, st.from_frame, left, st.plan->digests, run_json(st)});
        std::cerr << (first_ready ? "cluster ready: " : "ring ready again: ") << st.agents.size()
                  << " agents in ring order " << names_of(st.names) << std::endl;
        replicate(self); // with the memory reports (stats.json's nodes)
        dispatch(self);
      },
      [=](frame_done& d) {
        auto& st = self->state;
        st.done = std::max(st.done, d.frame + 1);
        if (st.standby || st.taking_over) return; // from the primary; a takeover's compositor says it on joining
        for (const auto& b : st.standbys) self->send(b, frame_done{d.frame, {}});
        for (const auto& b : st.compositor_standbys) self->send(b.handle, d);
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
      // Standby: the primary's handle, connected by the node; registers with it.
      [=](standby_of& b) {
        auto& st = self->state;
        if (!st.standby || st.finished) return;
        st.primary = caf::actor_cast<data_server_actor>(b.primary);
        if (!b.name.empty()) st.primary_name = b.name;
        if (b.gossip) st.primary_gossip = b.gossip;
        self->monitor(st.primary);
        join_request j{st.self_name, node_role::data_server, caf::actor_cast<caf::actor>(self), st.self_gossip};
        self->send(st.primary, j);
      },
      // Promise (standby): holds the primary's latest state; a replica of another scene ends the
      // standby with the reason (it could not take over).
      [=](ds_replica& r) {
        auto& st = self->state;
        if (!st.standby || st.finished) return;
        if (const std::string bad = adopt(st, r); !bad.empty()) return finish(self, 1, "standby data server " + st.self_name + ": " + bad);
        st.have_replica = true;
      },
      [=](takeover_atom) { end_takeover(self); },
      // The proxies begun by start_ring are built: its parts go out, unless the version moved on
      // meanwhile (then they are only cached, for whoever needs them).
      [=](proxies_atom, std::uint32_t version) {
        auto& st = self->state;
        if (!st.building || st.building->version != version) return; // settled already
        settle_proxies(st);
        if (!st.finished && st.version == version) send_ring(self);
      },
      // Promise: a standby's node asking for the mesh gets one mesh_file, after the file's bytes
      // as a bulk transfer unless it holds them; a standby asked (it has no scene yet to give)
      // answers with the reason.
      [=](mesh_request& m) {
        auto& st = self->state;
        if (!m.requester) return;
        if (st.standby) {
          self->send(m.requester, mesh_file{{}, {}, 0, 0, st.self_name + " is a standby data server, not the primary"});
          return;
        }
        auto offer = offer_mesh(st.cfg, m.have);
        std::cerr << "data server: a standby's node asks for the mesh: "
                  << (!offer.file.error.empty() ? offer.file.error
                      : offer.file.digest.empty() ? "built from its name"
                      : offer.bytes.empty()       ? "it holds " + offer.file.name
                                                  : "sending " + offer.file.name + " (" + std::to_string(offer.file.size) + " bytes)")
                  << std::endl;
        if (offer.bytes.empty()) {
          self->send(m.requester, std::move(offer.file));
          return;
        }
        const std::uint64_t dest = actor_key(m.requester.address());
        st.mesh_fetches[m.requester.address()] = dest;
        self->monitor(m.requester);
        auto file = std::make_shared<mesh_file>(std::move(offer.file));
        st.bulk.start(
            dest, std::move(offer.bytes), [self, to = m.requester](bulk_chunk c) { self->send(to, std::move(c)); },
            [self, to = m.requester, file](std::uint64_t id) {
              file->bulk = id;
              self->send(to, std::move(*file));
            });
      },
      // The primary refused this standby (another config, say): it could never take over.
      [=](join_refused& r) {
        auto& st = self->state;
        if (st.standby) finish(self, 1, "standby data server " + st.self_name + ": the primary " + st.primary_name + " refused it: " + r.reason);
      },
      // The primary ended the run (this is its standby).
      [=](stop_atom) { finish(self, 0, "the primary data server ended the run"); },
      [=](progress_atom, std::uint32_t version) {
        if (version == self->state.version) ++self->state.progress;
      },
      [=](tick_atom) {
        auto& st = self->state;
        if (st.ever_running || st.finished) return;
        if (st.standby || st.taking_over) { // the primary's deadline, not this one's
          self->delayed_send(self, std::chrono::milliseconds(static_cast<long>(st.cfg.startup_timeout * 1000)), tick_atom::value);
          return;
        }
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
                             std::shared_ptr<run_outcome> outcome, std::uint64_t gossip_id,
                             std::shared_ptr<gossip::udp_node> overlay, const std::string& name, bool standby) {
  return sys.spawn(data_server, std::move(s), config, std::move(outcome), gossip_id, std::move(overlay), name, standby);
}

} // namespace ecove::actors
