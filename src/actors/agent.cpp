#include <chrono>
#include <cstdlib>
#include <future>
#include <iostream>
#include <map>
#include <set>
#include <optional>
#include <array>

#include "actors/exit_words.hpp"
#include "actors/actors.hpp"
#include "actors/bulk_transfer.hpp"
#include "actors/check_received.hpp"
#include "actors/messages.hpp"
#include "actors/view_schedule.hpp"
#include "actors/frame_assembler.hpp"
#include "actors/packed_block.hpp"
#include "actors/peer_links.hpp"
#include "actors/ring_change.hpp"
#include "actors/token_logic.hpp"
#include "actors/gossip/udp_node.hpp"
#include "render/egl_context.hpp"
#include "render/encode_active_pixels.hpp"
#include "render/agent_scene.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::actors {
namespace {

using clock_type = std::chrono::steady_clock;

struct agent_state {
  std::string node;
  bool trace_token = std::getenv("ECOVE_TRACE_TOKEN") != nullptr; ///< "token F held/passed" lines for deploy/chaos.sh
  data_server_actor ds;
  buddy_monitor_actor monitor;
  std::optional<scene_part> part; ///< this node's share of the scene: kept, it is what the node holds
  /// part->own packed for our watcher (its buddy set) on a worker while the part is uploaded,
  /// for version packing_version; part is not changed while it runs (settle_packing). Declared
  /// after part: destroyed first, so it is waited for before the block it reads goes.
  std::future<packed_block> packing;
  std::uint32_t packing_version = 0;
  /// By version: the owner set it takes over if its buddy dies, held packed (unpacked only then).
  std::map<std::uint32_t, packed_block> buddies;
  std::shared_ptr<gossip::udp_node> overlay;  ///< null in one process: announcements then go directly
  /// Null in one process. Otherwise this version's buddy set is pulled and readiness reported
  /// only once the links to the next agent and the compositor are open (`linked`): CAF then
  /// routes everything for them over the link, and nothing this ring sends them can be
  /// overtaken by something sent earlier through the data server's node.
  std::shared_ptr<peer_links> links;
  std::uint32_t linked = 0;
  /// Owner-set versions announced, as (owner's gossip id, version); gossip id 0: announced
  /// directly by the owner (one process). The buddy set is pulled once the buddy announces ours.
  std::set<std::pair<std::uint64_t, std::uint32_t>> announced;
  std::uint32_t pulled = 0; ///< the latest version whose buddy set was requested
  /// The data server's member on the overlay when this agent joined (0: none): its goodbye
  /// ends the run for us, a goodbye of an earlier data server process does not.
  std::uint64_t ds_member = 0;
  std::uint32_t ds_incarnation = 0;
  int join_refusals = 0; ///< join_refused with retry so far (the back-off doubles with each)
  std::unique_ptr<render::egl_context> egl;
  std::unique_ptr<render::gl_renderer> gl;
  /// Own triangles and masks in culling clusters.
  std::unique_ptr<render::agent_scene> view;
  render::bounding_sphere bounds;
  std::optional<token_logic> tokens;
  std::map<std::uint64_t, frame_token> views; ///< viewpoint of each frame this agent has seen
  std::map<std::uint64_t, sub_image> unsent;
  /// Blocks arriving ahead of their scene part, ring update or buddy set (at most one scene's
  /// worth, 256 MB, pending), and the buddy sets this agent sends.
  bulk_in bulk_from{transfer_limit_bytes()};
  bulk_out bulk_to;
  std::set<std::uint64_t> bulk_peers; ///< peers monitored for their transfers (keys of bulk_in/out)
  std::chrono::steady_clock::time_point progress_reported{}; ///< last progress_atom to the data server
  bool ready = false;
  static inline const char* name = "ecove.agent";
};

using agent_self = agent_actor::stateful_pointer<agent_state>;

/// Monitors a peer this agent transfers blocks to or from, once: its down_msg drops them.
void watch_bulk_peer(agent_self self, const caf::actor_addr& peer) {
  if (peer && self->state.bulk_peers.insert(actor_key(peer)).second) self->monitor(peer);
}

/// Uploads the node's share of the scene: its own vertices and, in clusters, its own triangles
/// and its masks. Exact masks are every other face, with the mesh's own positions, so they
/// rasterize as the single node's reference does (tested pixel for pixel).
void upload(agent_state& st) {
  const scene_part& p = *st.part;
  const auto& s = p.settings;
  st.bounds.center = glm::dvec3(s.cx, s.cy, s.cz);
  st.bounds.radius = s.radius;
  if (!st.egl) st.egl = std::make_unique<render::egl_context>();
  st.view.reset(); // GL objects of the previous share go before its renderer does
  st.gl.reset();
  st.gl = std::make_unique<render::gl_renderer>(s.width, s.height);
  st.gl->set_cull(s.cull_back, s.front_ccw);
  // Straight from the block: its vertices uploaded once, its triangles read in place (an array
  // of three u32 is three u32, nothing else); no mesh copy and no set per face (agent_scene
  // uploads its own triangles in cluster order).
  static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(std::uint32_t) &&
                alignof(std::array<std::uint32_t, 3>) == alignof(std::uint32_t));
  std::vector<std::uint8_t> colours; // the block's 0xRRGGBB as the renderer's RGB bytes
  colours.reserve(3 * p.own.colors.size());
  for (std::uint32_t c : p.own.colors) colours.insert(colours.end(), {std::uint8_t(c >> 16), std::uint8_t(c >> 8), std::uint8_t(c)});
  st.gl->set_vertices(p.own.positions, p.own.normals, st.bounds, colours);
  const std::size_t vertices = p.own.positions.size() / 3;
  std::vector<glm::vec3> centred(vertices);
  for (std::size_t v = 0; v < vertices; ++v)
    centred[v] = render::render_space_f(st.bounds, glm::dvec3(p.own.positions[3 * v], p.own.positions[3 * v + 1], p.own.positions[3 * v + 2]));
  const std::span<const std::array<std::uint32_t, 3>> own_triangles(
      reinterpret_cast<const std::array<std::uint32_t, 3>*>(p.own.triangles.data()), p.own.triangles.size() / 3);
  mask_geometry masks;
  if (s.mode == render_mode::jigsaw && s.masks == mask_mode::exact) {
    masks.vertices.resize(p.exact_masks.positions.size() / 3);
    for (std::size_t v = 0; v < masks.vertices.size(); ++v)
      masks.vertices[v] = {p.exact_masks.positions[3 * v], p.exact_masks.positions[3 * v + 1], p.exact_masks.positions[3 * v + 2]};
    masks.triangles.resize(p.exact_masks.triangles.size() / 3);
    for (std::size_t t = 0; t < masks.triangles.size(); ++t)
      masks.triangles[t] = {p.exact_masks.triangles[3 * t], p.exact_masks.triangles[3 * t + 1], p.exact_masks.triangles[3 * t + 2]};
  } else if (s.mode == render_mode::jigsaw) {
    masks = geometry_of(p.masks);
  }
  render::agent_scene_options o;
  o.cull_back = s.cull_back;
  o.front_ccw = s.front_ccw;
  o.scissor = s.scissor;
  o.depth_cull = s.depth_cull;
  o.occlusion = s.occlusion;
  o.lod_error = effective_lod_error(s.lod, s.lod_error, own_triangles.size(), std::size_t(s.width) * std::size_t(s.height),
                                    s.mode == render_mode::jigsaw && s.masks == mask_mode::exact);
  o.lod_background = true; // the first frames at full detail: the ring does not wait for the levels
  o.clusters.builder = s.grid_clusters ? geometry::cluster_builder::grid : geometry::cluster_builder::meshlets;
  st.view = std::make_unique<render::agent_scene>(*st.gl, centred, own_triangles, masks.vertices, masks.triangles,
                                                  st.bounds, o);
}

sub_image render_frame(agent_state& st, std::uint64_t frame) {
  const scene_part& p = *st.part;
  const auto& s = p.settings;
  const frame_token& view = st.views.at(frame);
  const render::camera cam =
      render::orbit_camera(st.bounds, view.view.yaw, view.view.pitch, double(s.width) / s.height, view.view.distance, {s.fov, s.up});
  sub_image out;
  out.frame = frame;
  out.peer = p.peer;
  out.version = p.version;
  out.digest = p.digest;
  out.view = view.view;
  out.dispatched_ns = view.dispatched_ns;
  out.dispatch_clock = view.dispatch_clock;
  out.sent_clock = st.overlay ? st.overlay->id() : 0; // sent_ns is read on this process's clock
  render::rgba_image color;
  render::depth_image depth;
  const bool classic = s.mode == render_mode::classic;
  if (classic) {
    color = st.view->render_with_depth(cam, depth);
  } else {
    color = st.view->render(cam);
  }
  out.draw_ms = st.gl->last_timing().draw + st.view->last_counts().cull_ms; // choosing clusters included
  out.readback_ms = st.gl->last_timing().readback;
  const auto& c = st.view->last_counts();
  out.counts = {c.own, c.masks, static_cast<std::uint32_t>(c.clusters), static_cast<std::uint32_t>(c.culled_frustum),
                static_cast<std::uint32_t>(c.culled_cone), static_cast<std::uint32_t>(c.culled_occlusion), c.own_cut, c.lod_level};
  const auto e0 = clock_type::now();
  auto enc = classic ? render::encode_color_depth(color, depth) : render::encode_active_pixels(color);
  out.encode_ms = std::chrono::duration<double, std::milli>(clock_type::now() - e0).count();
  out.width = enc.width;
  out.height = enc.height;
  out.bytes = std::move(enc.bytes);
  return out;
}

void maybe_ready(agent_self self) {
  auto& st = self->state;
  if (st.ready || !st.part) return;
  const auto& p = *st.part;
  if (st.links && st.linked < p.version) return;
  auto buddy = st.buddies.find(p.version);
  if (p.agents > 1 && buddy == st.buddies.end()) return;
  st.ready = true;
  if (st.trace_token) std::cerr << "ready for version " << p.version << std::endl;
  // Only the current buddy set is worth holding now.
  std::erase_if(st.buddies, [&](const auto& kv) { return kv.first < p.version; });
  memory_report m;
  m.peer = p.peer;
  m.version = p.version;
  m.own_bytes = block_bytes(p.own);
  m.buddy_bytes = p.agents > 1 ? block_bytes(buddy->second) : 0;
  m.mask_bytes = block_bytes(p.masks) + block_bytes(p.exact_masks);
  m.own_faces = p.own.face_ids.size();
  m.buddy_faces = p.agents > 1 ? buddy->second.faces : 0;
  m.mask_triangles = p.masks.triangles.size() / 3 + p.exact_masks.face_ids.size();
  self->send(st.ds, node_ready{m});
}

/// Until its buddy set is in, a watcher looks again after 1 s, then 2, 4 and 8 s (a set can take
/// long to arrive on a busy machine): a gossip update can be missed (the periodic push-pull
/// repairs it) and a request can reach a buddy not yet at the version.
constexpr std::uint32_t pull_retry_ms = 1000, pull_retry_max_ms = 8000;

/// Remembers the owner-set version the overlay holds for the buddy now: its announcement may
/// have come before this ring did, or been missed as an event.
void note_buddy_version(agent_state& st) {
  if (!st.overlay || !st.part) return;
  for (const auto& m : st.overlay->members())
    if (m.id == st.part->next_gossip && gossip::role_of(m.owner_set_version) == gossip::role::agent)
      st.announced.insert({m.id, static_cast<std::uint32_t>(gossip::version_of(m.owner_set_version))});
}

/// Requests the buddy's owner set of the current version once the buddy has announced it.
void maybe_pull(agent_self self) {
  auto& st = self->state;
  if (!st.part || st.part->agents < 2) return;
  const auto& p = *st.part;
  if (st.links && st.linked < p.version) return;
  if (st.pulled >= p.version || st.buddies.count(p.version) || !st.announced.count({p.next_gossip, p.version})) return;
  st.pulled = p.version;
  if (st.trace_token) std::cerr << "pulling the buddy set of version " << p.version << std::endl;
  self->send(p.next, buddy_set_request{p.version, caf::actor_cast<agent_actor>(self)});
  std::erase_if(st.announced, [&](const auto& a) { return a.second < p.version; });
}

void run(agent_self self, std::vector<token_action> actions) {
  auto& st = self->state;
  for (std::size_t i = 0; i < actions.size(); ++i) {
    const token_action a = actions[i];
    switch (a.what) {
    case token_action::render: {
      if (st.trace_token && st.tokens->mode() == token_mode::chain) std::cerr << "token " << a.frame << " held" << std::endl;
      st.unsent.emplace(a.frame, render_frame(st, a.frame));
      auto more = st.tokens->on_rendered(a.frame);
      actions.insert(actions.end(), more.begin(), more.end());
      break;
    }
    case token_action::forward_token: {
      // To the first agent the token only says "go on"; the viewpoint comes from the data server.
      frame_token t{a.frame, st.part->version, {}, 0};
      if (auto it = st.views.find(a.frame); it != st.views.end()) t = it->second;
      t.version = st.part->version;
      self->send(st.part->next, t);
      if (st.trace_token && st.tokens->mode() == token_mode::chain) std::cerr << "token " << a.frame << " passed" << std::endl;
      break;
    }
    case token_action::send_image: {
      auto node = st.unsent.extract(a.frame);
      node.mapped().sent_ns = now_ns();
      if (!st.part->silent) self->send(st.part->compositor, std::move(node.mapped()));
      st.views.erase(a.frame);
      break;
    }
    case token_action::pass_turn: self->send(st.part->next, send_turn{a.frame, st.part->version}); break;
    }
  }
}

/// (Re-)enters the ring described by st.part: uploads the share, restarts the token at
/// from_frame, hands the owner set to the peer that watches us and watches the next one. Ready
/// once the buddy's set of this version is in too.
/// Waits for the packing of our own set, if one runs, before anything changes the part.
void settle_packing(agent_state& st) {
  if (st.packing.valid()) st.packing.wait();
}

void enter_ring(agent_self self) {
  auto& st = self->state;
  st.ready = false;
  // Our set packed for our watcher while we upload it: on two cores the last agent's watcher
  // no longer waits for its upload and then its packing, one after the other.
  settle_packing(st);
  st.packing = {};
  if (st.part->agents > 1) {
    st.packing_version = st.part->version;
    st.packing = std::async(std::launch::async, [own = &st.part->own] { return pack_block(*own); });
  }
  st.views.clear();
  st.unsent.clear();
  if (st.monitor) self->send(st.monitor, stop_atom::value);
  st.monitor = nullptr;
  try {
    upload(st);
  } catch (const std::exception& e) {
    self->send(st.ds, cluster_failure{st.node + ": cannot render: " + e.what()});
    return;
  }
  const auto& p = *st.part;
  st.tokens.emplace(p.settings.token, p.peer, p.agents, p.from_frame, p.settings.tokens);
  if (st.links)
    st.links->ensure({p.next_gossip, p.compositor_gossip}, std::chrono::seconds(10),
                     [me = caf::actor_cast<agent_actor>(self), v = p.version](std::string failures) {
                       caf::anon_send(me, links_atom::value, v, std::move(failures));
                     });
  if (p.agents > 1) {
    // Our set of this version is in place: say so (gossip metadata), and the peer that watches
    // us pulls it. We watch the next peer and pull its set once it says the same.
    if (st.overlay) st.overlay->set_metadata(gossip::pack_metadata(gossip::role::agent, p.version));
    else self->send(p.previous, owner_set_version{0, p.version});
    st.monitor = spawn_buddy_monitor(self->system(), caf::actor_cast<agent_actor>(self), st.ds, p.version, p.peer,
                                     (p.peer + 1) % p.agents, p.next, p.next_gossip);
    note_buddy_version(st);
    maybe_pull(self);
    self->delayed_send(self, std::chrono::milliseconds(pull_retry_ms), pull_retry_atom::value, p.version, pull_retry_ms);
  }
  maybe_ready(self);
}

/// Whether the message being handled comes from the data server this agent is joined to: a
/// superseded one (back from a freeze while a standby took over, issue 16) may still send
/// before it steps down, and its ring is not the ring.
bool from_data_server(agent_self self) {
  return self->state.ds && caf::actor_cast<caf::actor_addr>(self->current_sender()) == self->state.ds.address();
}

// The join request for this agent, with its overlay identity (and, as a side effect, the data
// server's member, whose goodbye ends the run).
join_request make_join(agent_self self) {
  auto& st = self->state;
  join_request j{st.node, node_role::agent, caf::actor_cast<caf::actor>(self)};
  j.max_transfer_bytes = transfer_limit_bytes();
  if (st.part) { // rejoining a data server that took over: what it holds
    j.held_version = st.part->version;
    j.held_peer = st.part->peer;
    j.held_digest = st.part->digest;
  }
  if (st.overlay) {
    j.gossip_id = st.overlay->id();
    const auto members = st.overlay->members();
    for (const auto& m : members)
      if (m.id == j.gossip_id) j.gossip_incarnation = m.incarnation;
    // The data server acting now (a standby that took over, issue 16).
    if (const auto ds = gossip::data_servers_by_term(members); !ds.empty()) {
      st.ds_member = ds.front().id;
      st.ds_incarnation = ds.front().incarnation;
    }
  }
  return j;
}

agent_actor::behavior_type agent(agent_self self, std::string node, std::shared_ptr<run_outcome> ended,
                    std::shared_ptr<gossip::udp_node> overlay, std::shared_ptr<peer_links> links,
                    std::function<void()> reconnect) {
  self->state.node = std::move(node);
  self->state.overlay = std::move(overlay);
  self->state.links = std::move(links);
  const auto stop_monitor = [=] {
    if (self->state.monitor) self->send(self->state.monitor, stop_atom::value);
  };
  // Promise: an exception in any handler ends the agent with the node's name and what failed as
  // its exit reason (the data server's log shows it, and the ring takes over its set); the node
  // then ends with status 1.
  self->set_exception_handler([=](caf::scheduled_actor*, std::exception_ptr& e) -> caf::error {
    const std::string why = self->state.node + ": " + describe(e);
    std::cerr << why << std::endl;
    if (ended) ended->set(1, why);
    stop_monitor();
    return caf::make_error(caf::sec::runtime_error, why);
  });
  self->set_down_handler([=](caf::down_msg& msg) {
    auto& st = self->state;
    if (msg.source == st.ds.address()) {
      std::cerr << st.node << ": the data server went down (" << exit_in_words(msg.reason) << ")\n";
      if (reconnect) {
        // A standby takes over (issue 16): the ring goes on, this agent keeps what it holds and
        // rejoins the data server that acts now (the node connects it: a data_server_actor).
        st.ds = nullptr;
        reconnect();
        return;
      }
      if (st.monitor) self->send(st.monitor, stop_atom::value);
      self->quit(msg.reason);
      return;
    }
    // A peer that sent or was sent a buddy set: what is left of those transfers never completes,
    // and its unacknowledged bytes would hold this agent's window shut for the next requester.
    const std::uint64_t key = actor_key(msg.source);
    st.bulk_from.drop(key);
    st.bulk_to.drop(key);
    st.bulk_peers.erase(key);
  });
  return {
      // The data server's handle: join.
      [=](data_server_actor& ds) {
        auto& st = self->state;
        st.ds = ds;
        self->monitor(ds);
        self->send(ds, make_join(self));
      },
      // Refused: asked again later (0.5 s, doubling, at most 8 s apart) when it may pass, else
      // the node ends with the data server's reason.
      [=](join_refused& r) {
        auto& st = self->state;
        if (st.part && r.retry_ms == 0) return; // admitted meanwhile: a late answer to an earlier request
        if (r.retry) {
          const auto wait = std::chrono::milliseconds(r.retry_ms ? int(r.retry_ms) : std::min(8000, 500 << std::min(st.join_refusals++, 4)));
          std::cerr << st.node << ": the data server refused it for now (" << r.reason << "); asking again in "
                    << wait.count() << " ms" << std::endl;
          self->delayed_send(st.ds, wait, make_join(self));
          return;
        }
        const std::string why = st.node + ": the data server refused it: " + r.reason;
        if (ended) ended->set(1, why);
        stop_monitor();
        self->quit(caf::make_error(caf::sec::runtime_error, why));
      },
      // Promise: uploads the share, hands the owner set to the peer that watches us, and reports
      // ready once the buddy's set is in too (the ring is complete when every agent is).
      [=](scene_part& part) {
        if (!from_data_server(self)) return;
        if (self->state.trace_token) std::cerr << "scene part of version " << part.version << std::endl;
        if (std::string why; !receive_bulky(self->state.bulk_from, part, why))
          throw std::runtime_error("the scene part of version " + std::to_string(part.version) + ": " + why);
        if (const std::string bad = check_scene_part(part); !bad.empty())
          throw std::runtime_error("the scene part of version " + std::to_string(part.version) + " is malformed: " + bad);
        settle_packing(self->state);
        self->state.part = std::move(part);
        enter_ring(self);
      },
      // Promise: renders its own set plus the sets it takes over from u.from_frame on, having
      // checked that they add up to the owner set the data server planned (u.digest).
      [=](ring_update& u) {
        auto& st = self->state;
        if (!from_data_server(self)) return;
        if (std::string why; !receive_bulky(st.bulk_from, u, why))
          throw std::runtime_error("the ring update of version " + std::to_string(u.version) + ": " + why);
        if (!st.part || u.version <= st.part->version) return;
        settle_packing(st);
        if (const std::string bad = check_ring_update(u); !bad.empty())
          throw std::runtime_error("the ring update of version " + std::to_string(u.version) + " is malformed: " + bad);
        auto& p = *st.part;
        face_block own = p.own;
        if (u.take_buddy) {
          auto it = st.buddies.find(p.version);
          if (it == st.buddies.end()) {
            self->send(st.ds, cluster_failure{st.node + ": told to take over a buddy set of version " +
                                              std::to_string(p.version) + " it does not hold"});
            return;
          }
          try {
            face_block taken = unpack_block(it->second);
            if (const std::string bad = check_block(taken); !bad.empty()) throw std::invalid_argument(bad);
            own = merge_blocks(own, taken);
          } catch (const std::exception& e) {
            self->send(st.ds, cluster_failure{st.node + ": its buddy set of version " + std::to_string(p.version) +
                                              " does not unpack or is malformed: " + e.what()});
            return;
          }
        }
        if (!u.extra.face_ids.empty()) own = merge_blocks(own, u.extra);
        // The next agent holds what it held: so is our buddy set (a takeover's resumed ring).
        if (u.buddy_unchanged)
          if (auto it = st.buddies.find(p.version); it != st.buddies.end()) st.buddies.emplace(u.version, it->second);
        const auto digest = owner_set_digest(p.settings.mode == render_mode::classic ? own.face_ids : own.fragments);
        if (digest != u.digest) {
          self->send(st.ds, cluster_failure{st.node + ": the owner set of version " + std::to_string(u.version) +
                                            " differs from the plan (applied to the part of version " +
                                            std::to_string(p.version) + (u.take_buddy ? ", with its buddy set" : "") +
                                            (u.extra.face_ids.empty() ? "" : ", with the data server's copy") + ")"});
          return;
        }
        if (p.settings.mode == render_mode::jigsaw && p.settings.masks == mask_mode::exact) p.exact_masks = remove_faces(p.exact_masks, own.face_ids);
        else if (u.new_masks) p.masks = std::move(u.masks);
        else if (p.settings.mode == render_mode::jigsaw && p.settings.masks == mask_mode::flattened) p.masks = remove_fragments(p.masks, own.fragments);
        p.own = std::move(own);
        p.peer = u.peer;
        p.agents = u.agents;
        p.version = u.version;
        p.from_frame = u.from_frame;
        p.digest = u.digest;
        p.next = u.next;
        p.previous = u.previous;
        p.compositor = u.compositor;
        p.next_gossip = u.next_gossip;
        p.compositor_gossip = u.compositor_gossip; // a standby compositor may have taken over
        enter_ring(self);
      },
      [=](buddy_set& b) {
        auto& st = self->state;
        const auto v = b.version;
        if (st.trace_token) std::cerr << "buddy set of version " << v << " from peer " << b.owner << std::endl;
        try {
          // A buddy set is pulled from a peer, maybe through a third node: when that node dies
          // mid-transfer its chunks die with it. Such a set is not malformed, only lost; the pull
          // retry (pull_retry_atom) asks again while this version is current.
          if (b.bulk != 0 && !st.bulk_from.complete(b.bulk)) {
            std::string why;
            st.bulk_from.take(b.bulk, why); // forgets what did arrive
            std::cerr << st.node << ": the buddy set of version " << v << " from peer " << b.owner << " was lost on the way ("
                      << why << "); pulling it again" << std::endl;
            return;
          }
          if (std::string why; !receive_bulky(st.bulk_from, b, why)) throw std::invalid_argument(why);
          // Held as packed: its streams are decoded and checked if it is ever taken over.
          // Its counts are checked now, so a takeover never allocates what this node cannot hold.
          if (b.block.faces > 0 && b.block.bytes.empty()) throw std::invalid_argument("no bytes for its " + std::to_string(b.block.faces) + " faces");
          if (b.block.vertices > 3 * std::uint64_t{b.block.faces})
            throw std::invalid_argument(std::to_string(b.block.vertices) + " vertices for " + std::to_string(b.block.faces) + " faces");
          if (const auto n = unpacked_bytes(b.block); n > transfer_limit_bytes())
            throw std::invalid_argument("it would unpack to " + std::to_string(n >> 20) + " MiB, more than the " +
                                        std::to_string(transfer_limit_bytes() >> 20) + " MiB this node can hold");
          st.buddies[v] = std::move(b.block);
        } catch (const std::exception& e) {
          self->send(st.ds, cluster_failure{st.node + ": the buddy set of version " + std::to_string(v) + " from peer " +
                                            std::to_string(b.owner) + " is malformed: " + e.what()});
          return;
        }
        maybe_ready(self);
      },
      // Promise: the owner set of r.version goes to the requester if this agent holds that version.
      [=](buddy_set_request& r) {
        auto& st = self->state;
        if (!st.part || st.part->version != r.version) return;
        const auto& p = *st.part;
        watch_bulk_peer(self, r.requester.address());
        // The packing enter_ring started, taken once; a repeated request packs again.
        packed_block own = st.packing.valid() && st.packing_version == p.version ? st.packing.get() : pack_block(p.own);
        send_bulky(self, st.bulk_to, r.requester, buddy_set{p.peer, p.version, p.digest, std::move(own)});
      },
      // Promise: every chunk is acknowledged to its sender, or the agent ends naming what was
      // wrong with it (a peer of this build sends none such).
      [=](bulk_chunk& c) {
        std::string why;
        const auto from = caf::actor_cast<caf::actor_addr>(self->current_sender());
        if (from != self->state.ds.address()) {
          watch_bulk_peer(self, from);
          auto& st = self->state;
          const auto now = std::chrono::steady_clock::now();
          if (!st.ready && st.part && now - st.progress_reported >= std::chrono::seconds(1)) {
            st.progress_reported = now;
            self->send(st.ds, progress_atom::value, st.part->version);
          }
        }
        const auto ack = self->state.bulk_from.add(c, why, actor_key(from));
        if (!ack) throw std::runtime_error(why);
        self->send(caf::actor_cast<bulk_sender_actor>(self->current_sender()), *ack);
      },
      [=](bulk_ack& a) { self->state.bulk_to.on_ack(a); },
      [=](pull_retry_atom, std::uint32_t version, std::uint32_t waited_ms) {
        auto& st = self->state;
        if (!st.part || st.part->version != version || st.buddies.count(version) || st.part->agents < 2) return;
        note_buddy_version(st);
        st.pulled = version - 1; // ask again
        maybe_pull(self);
        const std::uint32_t next = std::min(2 * waited_ms, pull_retry_max_ms);
        self->delayed_send(self, std::chrono::milliseconds(next), pull_retry_atom::value, version, next);
      },
      // Promise: a link that could not be opened is named in the log and its messages take the
      // data server's route; either way the ring goes on.
      [=](links_atom, std::uint32_t version, std::string& failures) {
        auto& st = self->state;
        if (!failures.empty()) std::cerr << st.node << ": " << failures << " (going through the data server)" << std::endl;
        st.linked = std::max(st.linked, version);
        if (!st.part || st.part->version != version) return;
        maybe_pull(self);
        maybe_ready(self);
      },
      [=](owner_set_version& a) {
        self->state.announced.insert({a.node, a.version});
        maybe_pull(self);
      },
      // From this node's gossip thread: announcements are remembered, failures go to the monitor.
      [=](gossip_event& e) {
        auto& st = self->state;
        using k = gossip::event;
        if (e.what == k::joined || e.what == k::alive || e.what == k::metadata_changed) {
          if (gossip::role_of(e.metadata) != gossip::role::agent) return;
          st.announced.insert({e.node, static_cast<std::uint32_t>(gossip::version_of(e.metadata))});
          maybe_pull(self);
        } else if (e.what == k::left && e.node == st.ds_member && e.incarnation >= st.ds_incarnation) {
          // The data server said goodbye: the run is over (its stop may have been cut short).
          if (ended) ended->set(0, "the data server ended the run");
          if (st.monitor) self->send(st.monitor, stop_atom::value);
          self->quit();
        } else if ((e.what == k::failed || e.what == k::left) && st.monitor) {
          self->send(st.monitor, e);
        }
      },
      [=](evicted_atom) {
        // From the data server, or from this node (no sender: its reconnector, runtime.cpp).
        if (!from_data_server(self) && self->current_sender()) return;
        // The data server dropped us from the ring (declared dead while frozen, say): leave the
        // run with `ended` unset, so the node rejoins as a fresh process.
        std::cerr << self->state.node << ": evicted from the ring by the data server" << std::endl;
        if (self->state.monitor) self->send(self->state.monitor, stop_atom::value);
        self->quit();
      },
      // Promise: a viewpoint the data server should never send (check_view) ends this agent,
      // naming the frame and field, rather than drawing from nowhere.
      [=](viewpoint& v) {
        auto& st = self->state;
        if (!from_data_server(self)) return;
        if (const std::string bad = check_view(v.view); !bad.empty())
          throw std::runtime_error("frame " + std::to_string(v.frame) + "'s viewpoint: " + bad);
        st.views[v.frame] = frame_token{v.frame, st.part->version, v.view, v.dispatched_ns, v.dispatch_clock};
        run(self, st.tokens->on_viewpoint(v.frame));
      },
      // Tokens and turns of another ring (an earlier owner-set version) are stale: dropped.
      [=](frame_token& t) {
        auto& st = self->state;
        if (!st.tokens || t.version != st.part->version) return;
        if (const std::string bad = check_view(t.view); !bad.empty())
          throw std::runtime_error("frame " + std::to_string(t.frame) + "'s token: " + bad);
        if (!st.tokens->first()) st.views[t.frame] = t;
        run(self, st.tokens->on_token(t.frame));
      },
      [=](send_turn& t) {
        auto& st = self->state;
        if (!st.tokens || t.version != st.part->version) return;
        run(self, st.tokens->on_turn(t.frame));
      },
      [=](buddy_down&) {
        // The data server decides the takeover (ring_update): it also hears of the loss directly.
      },
      [=](stop_atom) {
        if (ended) ended->set(0, "the data server ended the run");
        if (self->state.monitor) self->send(self->state.monitor, stop_atom::value);
        self->quit();
      },
  };
}

} // namespace

agent_actor spawn_agent(caf::actor_system& sys, const std::string& name, std::shared_ptr<run_outcome> ended,
                       std::shared_ptr<gossip::udp_node> overlay, std::shared_ptr<peer_links> links,
                       std::function<void()> reconnect) {
  return sys.spawn<caf::detached>(agent, name, std::move(ended), std::move(overlay), std::move(links), std::move(reconnect));
}

} // namespace ecove::actors
