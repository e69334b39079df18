#include <iostream>

#include <nlohmann/json.hpp>

#include "actors/actors.hpp"
#include "actors/messages.hpp"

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
  std::unique_ptr<static_membership> members;
  std::vector<caf::actor> agents; ///< by peer ID
  caf::actor compositor;
  std::string compositor_name;
  owner_plan plan;
  std::vector<memory_report> memory;
  std::size_t ready = 0;
  std::uint64_t next_dispatch = 0, done = 0;
  bool started = false, finished = false;
  static inline const char* name = "ecove.data_server";
};

using ds_actor = caf::stateful_actor<ds_state>;

std::string names_of(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& n : v) s += (s.empty() ? "" : ", ") + n;
  return s;
}

void finish(ds_actor* self, int rc, const std::string& message) {
  auto& st = self->state;
  if (st.finished) return;
  st.finished = true;
  st.outcome->set(rc, message);
  for (const auto& a : st.agents) self->send(a, stop_atom::value);
  if (st.compositor) self->send(st.compositor, stop_atom::value);
  self->quit();
}

void dispatch(ds_actor* self) {
  auto& st = self->state;
  // Viewpoints go ahead of the frames being written by at most `window` frames.
  while (st.next_dispatch < st.cfg.frames && st.next_dispatch < st.done + st.cfg.window) {
    const std::uint64_t f = st.next_dispatch++;
    self->send(st.agents[0], viewpoint{f, 360.0 * double(f) / double(st.cfg.frames), now_ns()});
  }
}

std::string run_json(const ds_state& st) {
  nlohmann::json nodes = nlohmann::json::array();
  const std::uint64_t whole = whole_mesh_bytes(*st.sc);
  for (std::size_t p = 0; p < st.agents.size(); ++p) {
    const auto& m = st.memory[p];
    nodes.push_back({{"peer", p}, {"name", st.members->running_order()[p]},
                     {"buddy", st.members->running_order()[(p + 1) % st.agents.size()]},
                     {"fragments", st.plan.fragments_of.empty() ? 0 : st.plan.fragments_of[p].size()},
                     {"own_faces", m.own_faces}, {"buddy_faces", m.buddy_faces}, {"mask_triangles", m.mask_triangles},
                     {"bytes", {{"own", m.own_bytes}, {"buddy", m.buddy_bytes}, {"masks", m.mask_bytes},
                                {"total", m.own_bytes + m.buddy_bytes + m.mask_bytes}, {"whole_mesh", whole}}},
                     {"share_of_whole_mesh", double(m.own_bytes + m.buddy_bytes + m.mask_bytes) / double(whole)}});
  }
  return nlohmann::json{{"config", st.cfg.source}, {"mesh", st.sc->name}, {"faces", st.sc->mesh.faces.size()},
                        {"fragments", st.sc->data.fragments.size()}, {"mode", st.cfg.mode},
                        {"masks", st.cfg.mode == "jigsaw" ? st.cfg.masks : "-"}, {"token", st.cfg.token},
                        {"owners", st.cfg.mode == "jigsaw" ? st.cfg.owners : st.cfg.split}, {"agents", st.agents.size()},
                        {"width", st.cfg.width}, {"height", st.cfg.height}, {"window", st.cfg.window},
                        {"load_ms", st.sc->load_ms}, {"partition_ms", st.sc->partition_ms}, {"nodes", nodes}}
      .dump();
}

void start_ring(ds_actor* self) {
  auto& st = self->state;
  const auto peers = static_cast<std::uint32_t>(st.agents.size());
  st.plan = plan_owners(*st.sc, st.cfg, peers);
  st.memory.resize(peers);
  for (std::uint32_t p = 0; p < peers; ++p) {
    scene_part part = make_scene_part(*st.sc, st.cfg, st.plan, p);
    part.next = st.agents[(p + 1) % peers];
    part.previous = st.agents[(p + peers - 1) % peers];
    part.compositor = st.compositor;
    for (const auto& s : st.cfg.silent_agents) part.silent |= s == st.members->running_order()[p];
    self->send(st.agents[p], std::move(part));
  }
}

caf::behavior data_server(ds_actor* self, std::shared_ptr<const scene> s, cluster_config cfg,
                          std::shared_ptr<run_outcome> outcome) {
  auto& st = self->state;
  st.sc = std::move(s);
  st.outcome = std::move(outcome);
  std::vector<std::string> names;
  for (const auto* a : cfg.agents()) names.push_back(a->name);
  st.members = std::make_unique<static_membership>(names);
  st.agents.resize(names.size());
  st.cfg = std::move(cfg);
  self->set_down_handler([=](caf::down_msg& msg) {
    auto& st = self->state;
    if (st.finished) return;
    std::string who = "a node";
    for (std::size_t p = 0; p < st.agents.size(); ++p)
      if (st.agents[p] && st.agents[p].address() == msg.source)
        who = "agent " + st.members->running_order()[p] + " (peer " + std::to_string(p) + ")";
    if (st.compositor && st.compositor.address() == msg.source) who = "compositor " + st.compositor_name;
    finish(self, 1, who + " went down (" + caf::to_string(msg.reason) +
                        "); membership is static in this runtime, so the run stops");
  });
  self->delayed_send(self, std::chrono::milliseconds(static_cast<long>(st.cfg.startup_timeout * 1000)), tick_atom::value);
  return {
      // Promise: each agent name is admitted once, in running order; the ring starts once the
      // compositor and every configured agent have joined.
      [=](join_request& j) {
        auto& st = self->state;
        if (st.finished) return;
        if (j.role == "compositor") {
          if (st.compositor) {
            std::cerr << "data server: refused a second compositor \"" << j.name << "\"\n";
            return;
          }
          st.compositor = j.handle;
          st.compositor_name = j.name;
        } else {
          auto v = st.members->admit(j.name);
          if (!v.accepted) {
            std::cerr << "data server: refused " << j.name << ": " << v.reason << "\n";
            return;
          }
          st.agents[v.peer] = j.handle;
        }
        self->monitor(j.handle);
        if (st.members->complete() && st.compositor && st.plan.digests.empty()) start_ring(self);
      },
      [=](node_ready& r) {
        auto& st = self->state;
        if (st.finished || r.memory.peer >= st.memory.size()) return;
        st.memory[r.memory.peer] = r.memory;
        if (++st.ready < st.agents.size()) return;
        st.started = true;
        self->send(st.compositor, frame_plan{1, 0, st.cfg.frames, st.plan.digests, run_json(st)});
        std::cerr << "cluster ready: " << st.agents.size() << " agents in ring order " << names_of(st.members->running_order())
                  << std::endl;
        dispatch(self);
      },
      [=](frame_done& d) {
        auto& st = self->state;
        st.done = std::max(st.done, d.frame + 1);
        if (st.done >= st.cfg.frames) return finish(self, 0, "all " + std::to_string(st.cfg.frames) + " frames written");
        dispatch(self);
      },
      [=](cluster_failure& f) { finish(self, 1, f.reason); },
      [=](buddy_down& d) {
        auto& st = self->state;
        if (st.finished) return;
        const auto& order = st.members->running_order();
        finish(self, 1, "agent " + (d.buddy < order.size() ? order[d.buddy] : std::to_string(d.buddy)) +
                            " went down (seen by its buddy monitor on " +
                            (d.watcher < order.size() ? order[d.watcher] : std::to_string(d.watcher)) + ": " + d.reason +
                            "); membership is static in this runtime, so the run stops");
      },
      [=](tick_atom) {
        auto& st = self->state;
        if (st.started || st.finished) return;
        std::string why = st.members->complete() ? "the ring did not complete" : "agents never joined: " + names_of(st.members->missing());
        if (!st.compositor) why += st.members->complete() ? "; no compositor joined" : "; nor did a compositor";
        finish(self, 1, "startup timed out after " + std::to_string(st.cfg.startup_timeout) + " s: " + why);
      },
  };
}

} // namespace

caf::actor spawn_data_server(caf::actor_system& sys, std::shared_ptr<const scene> s, const cluster_config& config,
                             std::shared_ptr<run_outcome> outcome) {
  return sys.spawn(data_server, std::move(s), config, std::move(outcome));
}

} // namespace ecove::actors
