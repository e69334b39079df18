#pragma once
/// Every message that crosses between ecove's actors, declared and registered in one place, and
/// the typed interface of each role: which messages it accepts (a send of anything else does not
/// compile). Remote nodes must register the same types before their actor_system starts
/// (register_messages), or CAF 0.17 delivers empty messages.

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <caf/all.hpp>

#include "actors/modes.hpp"
#include "render/camera.hpp"
#include "geometry/byte_io.hpp"

namespace ecove::actors {

using stop_atom = caf::atom_constant<caf::atom("stop")>;
using tick_atom = caf::atom_constant<caf::atom("tick")>;
/// Data server -> an agent it dropped from the ring (declared dead, e.g. after a freeze): rejoin.
using evicted_atom = caf::atom_constant<caf::atom("evicted")>;
/// Standby data server -> itself: the wait for the ring's nodes after a takeover is over.
using takeover_atom = caf::atom_constant<caf::atom("takeover")>;
/// Data server -> itself, from the worker building owner-set proxies: the build begun for this
/// owner-set version is done (its scene parts can be made).
using proxies_atom = caf::atom_constant<caf::atom("proxies")>;
/// Agent -> itself: pull the buddy set of this version again if it has not arrived.
using pull_retry_atom = caf::atom_constant<caf::atom("pullretry")>;
/// The node's peer_links -> its agent: the direct links of this owner-set version are open
/// (the string: those that could not be, or empty).
using links_atom = caf::atom_constant<caf::atom("links")>;
/// Agent -> data server, at most once a second while a buddy set arrives from a peer (with the
/// owner-set version): the distribution moves where the data server cannot see it, so the
/// startup deadline runs on.
using progress_atom = caf::atom_constant<caf::atom("progress")>;
/// The node's web view (web/web_view.hpp) -> its compositor: viewer inputs are waiting.
using web_input_atom = caf::atom_constant<caf::atom("webinput")>;

struct scene_part;
struct ring_update;
struct buddy_set;
struct owner_set_version;
struct buddy_set_request;
struct gossip_event;
struct viewpoint;
struct frame_token;
struct send_turn;
struct sub_image;
struct frame_plan;
struct join_request;
struct join_refused;
struct node_ready;
struct frame_done;
struct cluster_failure;
struct stop_request;
struct buddy_down;
struct bulk_chunk;
struct bulk_ack;
struct viewer_input;
struct ring_event;
struct stage_progress;
struct ds_replica;
struct standby_of;
struct mesh_request;
struct mesh_file;

// -- The roles' interfaces (Figure 3.2). Handles to them travel inside messages (a ring's next
// and previous agent, its compositor) and are typed there too; a joiner's own handle is not
// (join_request::handle: its role says which interface it has).

/// Data server: admissions, readiness, written frames, losses, failures and stop signals.
using data_server_actor =
    caf::typed_actor<caf::reacts_to<join_request>, caf::reacts_to<gossip_event>, caf::reacts_to<node_ready>,
                     caf::reacts_to<frame_done>, caf::reacts_to<cluster_failure>, caf::reacts_to<stop_request>,
                     caf::reacts_to<buddy_down>, caf::reacts_to<tick_atom>, caf::reacts_to<bulk_ack>,
                     caf::reacts_to<progress_atom, std::uint32_t>, caf::reacts_to<viewer_input>, caf::reacts_to<ds_replica>,
                     caf::reacts_to<standby_of>, caf::reacts_to<takeover_atom>, caf::reacts_to<stop_atom>,
                     caf::reacts_to<join_refused>, caf::reacts_to<mesh_request>,
                     caf::reacts_to<proxies_atom, std::uint32_t>>;

/// Compositor: told the data server's handle (then joins), the frame plans and the sub-images.
using compositor_actor =
    caf::typed_actor<caf::reacts_to<data_server_actor>, caf::reacts_to<join_refused>, caf::reacts_to<frame_plan>,
                     caf::reacts_to<sub_image>, caf::reacts_to<tick_atom>, caf::reacts_to<stop_atom>,
                     caf::reacts_to<stop_request>, caf::reacts_to<ring_event>, caf::reacts_to<stage_progress>, caf::reacts_to<web_input_atom>,
                     caf::reacts_to<frame_done>>;

/// Rendering agent: told the data server's handle (then joins), its scene part and ring changes,
/// its buddy's set, the viewpoints, tokens and send turns of the ring.
using agent_actor = caf::typed_actor<
    caf::reacts_to<data_server_actor>, caf::reacts_to<join_refused>, caf::reacts_to<scene_part>,
    caf::reacts_to<ring_update>, caf::reacts_to<buddy_set>, caf::reacts_to<buddy_set_request>,
    caf::reacts_to<pull_retry_atom, std::uint32_t, std::uint32_t>, caf::reacts_to<links_atom, std::uint32_t, std::string>,
    caf::reacts_to<owner_set_version>,
    caf::reacts_to<gossip_event>, caf::reacts_to<evicted_atom>, caf::reacts_to<viewpoint>, caf::reacts_to<frame_token>,
    caf::reacts_to<send_turn>, caf::reacts_to<buddy_down>, caf::reacts_to<stop_atom>, caf::reacts_to<bulk_chunk>,
    caf::reacts_to<bulk_ack>>;

/// Whoever sends a bulk transfer (bulk_transfer.hpp): the data server or an agent. Its receiver
/// acknowledges to the chunks' sender through this handle.
using bulk_sender_actor = caf::typed_actor<caf::reacts_to<bulk_ack>>;

/// A standby's node fetching the primary's mesh (mesh_fetch.hpp): the file's chunks, then the file.
using mesh_receiver_actor = caf::typed_actor<caf::reacts_to<bulk_chunk>, caf::reacts_to<mesh_file>>;

/// Buddy monitor: its agent forwards the overlay's failures; stop ends it.
using buddy_monitor_actor = caf::typed_actor<caf::reacts_to<gossip_event>, caf::reacts_to<stop_atom>>;

/// Whole faces of the scene with their global numbers, ascending (the reference's draw order).
struct face_block {
  std::vector<std::uint32_t> fragments; ///< fragment ids the block holds
  std::vector<std::uint32_t> face_ids;  ///< global face numbers, ascending
  std::vector<double> positions;        ///< x, y, z per local vertex (scene units)
  std::vector<float> normals;           ///< x, y, z per local vertex: the whole mesh's smooth normals
  std::vector<std::uint32_t> triangles; ///< three local vertex indices per face
  std::vector<std::uint32_t> colors;    ///< 0xRRGGBB per local vertex (the mesh's own colours), or empty
};

/// Masks: triangles that only write depth. Flattened masks are grouped by fragment; a
/// complement mask is one surface (no fragment ids, offsets {0, total}).
struct mask_block {
  std::vector<double> positions;
  std::vector<std::uint32_t> triangles;
  std::vector<std::uint32_t> fragments; ///< fragment ids, in block order
  std::vector<std::uint32_t> offsets;   ///< first triangle of each fragment, and the total at the end
};

/// How every agent renders; the same for the whole run.
struct render_settings {
  render_mode mode = render_mode::jigsaw;
  mask_mode masks = mask_mode::complement; ///< jigsaw only
  token_mode token = token_mode::overlap;
  std::uint32_t tokens = 1; ///< frames going round the ring at once (token_logic), 1..64
  std::int32_t width = 0, height = 0;
  double pitch = 0.0;                        ///< camera elevation, degrees
  double fov = 40.0;                         ///< vertical field of view, degrees (render.fov)
  render::up_axis up = render::up_axis::pos_y; ///< the orbit's up axis (render.up)
  bool scissor = true;                       ///< draw only inside the own faces' screen rectangle
  bool cull_back = false;                    ///< back faces (and clusters facing away) are not drawn
  bool front_ccw = true;                     ///< front faces wind counter-clockwise (false: the mesh winds inward)
  bool depth_cull = false;                   ///< skip mask clusters behind the own surface
  bool occlusion = false;                    ///< occlusion culling of clusters in two passes (render.occlusion)
  lod_mode lod = lod_mode::off;              ///< level of detail for the own triangles (render.lod)
  double lod_error = 0.0;                    ///< pixels (render.lod_error)
  bool grid_clusters = true;                 ///< clusters by grid cell and normal (else meshoptimizer's meshlets)
  double cx = 0.0, cy = 0.0, cz = 0.0, radius = 1.0; ///< the whole scene's bounding sphere
};

/// Data server -> agent: its place in the ring, its owner set and the masks of everyone else.
struct scene_part {
  std::uint32_t peer = 0;   ///< position in running order, 0 = first
  std::uint32_t agents = 0; ///< ring size
  std::uint32_t version = 0;
  std::uint64_t from_frame = 0; ///< the ring renders from this frame on
  std::uint64_t digest = 0; ///< of the owner set's fragment ids
  render_settings settings;
  face_block own;
  face_block exact_masks; ///< exact masks: every other face (no normals)
  mask_block masks;       ///< flattened masks of every other fragment, or the complement mask
  agent_actor next;     ///< the buddy: gets the token, is watched by our monitor
  agent_actor previous; ///< watches us: gets our owner set as its buddy set
  compositor_actor compositor;
  std::uint64_t next_gossip = 0; ///< the buddy's gossip member id (0: no overlay, one process)
  std::uint64_t compositor_gossip = 0; ///< the compositor's (the data server's own when they share a node)
  bool silent = false; ///< fault injection (faults.silent_agents): render, never send
  std::uint64_t bulk = 0; ///< nonzero: the blocks came before, as this bulk transfer (blocks empty here)
};

/// Data server -> surviving agent after agents died (thesis 3.4, step 4): its new place in the
/// re-formed ring and what it renders from frame from_frame on: its own set, plus the buddy set it
/// holds when take_buddy, plus `extra` (sets whose watcher died too, from the data server's copy).
struct ring_update {
  std::uint32_t version = 0;
  std::uint64_t from_frame = 0;
  std::uint32_t peer = 0, agents = 0;
  std::uint64_t digest = 0; ///< of the new owner set
  bool take_buddy = false;
  /// The next agent is the one it was, with the same set: the buddy set of the last version is
  /// still the buddy set (kept, not pulled again).
  bool buddy_unchanged = false;
  face_block extra;
  /// Complement masks: the mask of the new owner set's complement replaces the agent's (its old
  /// one covers faces it now owns). Otherwise the agent removes what it took from its masks.
  bool new_masks = false;
  mask_block masks;
  agent_actor next, previous;
  compositor_actor compositor;
  std::uint64_t next_gossip = 0, compositor_gossip = 0;
  std::uint64_t bulk = 0; ///< as scene_part::bulk
};

/// A face block held for later, compressed without loss (issue 12; actors/packed_block.hpp packs
/// and unpacks it): the buddy set a node keeps only to take it over if its buddy dies.
struct packed_block {
  std::uint32_t fragments = 0, faces = 0, vertices = 0; ///< counts; normals present when has_normals
  bool has_normals = false, has_colors = false;
  std::vector<std::uint8_t> bytes; ///< six streams: fragments, face ids, positions, normals, triangles, colours
};

/// Agent -> the peer that monitors it: the owner set it would take over, packed by its owner
/// (about 0.46 of the block at dragon x16), so the watcher stores it as it comes.
struct buddy_set {
  std::uint32_t owner = 0;
  std::uint32_t version = 0;
  std::uint64_t digest = 0;
  packed_block block;
  std::uint64_t bulk = 0; ///< as scene_part::bulk
};

/// One piece of a bulk transfer (bulk_transfer.hpp): the blocks of a scene part, ring update or
/// buddy set travel ahead of the message in pieces of at most bulk_out::chunk_bytes, a bounded
/// window of them unacknowledged, so no message between nodes is tens of MB and tokens, turns
/// and acknowledgements interleave with a transfer.
struct bulk_chunk {
  std::uint64_t transfer = 0; ///< random per transfer, nonzero
  std::uint64_t total = 0;    ///< bytes of the whole transfer
  std::vector<std::uint8_t> bytes;
};

/// Receiver -> sender of a bulk transfer: `received` bytes of `transfer` are in.
struct bulk_ack {
  std::uint64_t transfer = 0;
  std::uint64_t received = 0;
};

/// An owner announces that its owner set of `version` is in place (gossiped as its metadata,
/// delivered by the node's gossip bridge; sent directly in one process, where there is no
/// overlay). Its watcher then pulls the set with a buddy_set_request.
struct owner_set_version {
  std::uint64_t node = 0; ///< the owner's gossip member id (0: sent directly by the owner)
  std::uint32_t version = 0;
};

/// Watcher -> owner: send me your owner set of `version` (a buddy_set) if you hold it.
struct buddy_set_request {
  std::uint32_t version = 0;
  agent_actor requester;
};

/// The node's gossip thread -> its actors: one membership event (gossip::event), local only.
struct gossip_event {
  std::uint8_t what = 0; ///< gossip::event::kind
  std::uint64_t node = 0, metadata = 0;
  std::uint32_t incarnation = 0;
  std::int64_t wall_ns = 0; ///< when this node heard of it
};

/// What a node holds, in bytes (positions f64, normals f32, indices u32).
struct memory_report {
  std::uint32_t peer = 0;
  std::uint32_t version = 0; ///< the owner-set version the node is ready for
  std::uint64_t own_bytes = 0, buddy_bytes = 0, mask_bytes = 0;
  std::uint64_t own_faces = 0, buddy_faces = 0, mask_triangles = 0;
};

/// Where a frame is seen from (render/camera.hpp's orbit) and for whom. The thesis sends a
/// rotation angle; a live view (web/web_view.hpp) moves pitch and distance too.
struct view_spec {
  double yaw = 0.0;        ///< degrees about the up axis (render_settings.up)
  double pitch = 0.0;      ///< degrees of elevation, in [-89, 89]
  double distance = 2.5;   ///< eye to the scene's centre, in bounding radii
  std::uint32_t viewer = 0; ///< the web viewer this frame is for (0: everyone, or no viewer)
  std::uint64_t input = 0;  ///< that viewer's last input this view reflects (0: none)
};

/// Data server -> first agent: the viewpoint of a frame.
struct viewpoint {
  std::uint64_t frame = 0;
  view_spec view;
  std::int64_t dispatched_ns = 0; ///< steady clock (now_ns) of the data server's process at dispatch
  /// Whose steady clock dispatched_ns reads: the data server's gossip member id (0: no overlay,
  /// one process). Another host's clock is converted with the gossip's offset estimate.
  std::uint64_t dispatch_clock = 0;
};

/// The chain-reaction frame token (thesis 3.4, step 3), passed agent to buddy.
struct frame_token {
  std::uint64_t frame = 0;
  std::uint32_t version = 0; ///< owner-set version of the ring that passes it
  view_spec view;            ///< which viewer the frame is for travels with it (own-camera mode)
  std::int64_t dispatched_ns = 0;  ///< the viewpoint's
  std::uint64_t dispatch_clock = 0; ///< the viewpoint's
};

/// Overlap mode: the sender has sent its sub-image; the receiver may send frame `frame`.
struct send_turn {
  std::uint64_t frame = 0;
  std::uint32_t version = 0;
};

/// Agent -> compositor: one owner set's pixels of one frame (encode_active_pixels or
/// encode_color_depth), with eq. 3.3's times.
/// What an agent drew for one frame (issue 27): own and mask triangles, and its own clusters
/// tested and those skipped, by the first test each failed.
struct draw_counts {
  std::uint64_t own_triangles = 0, mask_triangles = 0;
  std::uint32_t clusters = 0, culled_frustum = 0, culled_cone = 0, culled_occlusion = 0;
  std::uint64_t own_cut = 0; ///< triangles of the levels of detail chosen, before culling (the owned ones without)
  double lod_level = 0.0;    ///< the groups' mean level (0: full detail)
};

struct sub_image {
  std::uint64_t frame = 0;
  std::uint32_t peer = 0, version = 0;
  std::uint64_t digest = 0;
  std::int32_t width = 0, height = 0;
  std::vector<std::uint8_t> bytes;
  double draw_ms = 0.0, readback_ms = 0.0, encode_ms = 0.0; ///< durations on the agent's clock
  draw_counts counts;
  view_spec view;                   ///< the frame's, from its token
  std::int64_t dispatched_ns = 0;   ///< the viewpoint's, on dispatch_clock
  std::uint64_t dispatch_clock = 0; ///< the viewpoint's
  std::int64_t sent_ns = 0;         ///< the agent's steady clock (now_ns) as it sent this
  std::uint64_t sent_clock = 0;     ///< the agent's gossip member id (0: no overlay, one process)
};

/// Data server -> compositor: who must deliver which owner set, from which frame on, and the
/// run's description for the statistics.
struct frame_plan {
  static constexpr std::uint64_t until_stopped = std::uint64_t{1} << 62; ///< frames: no last frame (render.frames = 0)
  std::uint32_t version = 0;
  std::uint64_t first_frame = 0, frames = 0;
  std::vector<std::uint64_t> digests; ///< per peer
  std::string run_json;               ///< mesh, owner sets, memory per node
};

/// Compositor -> data server: a web viewer came, went or moved its camera. Inputs are
/// coalesced before they are sent: only each viewer's latest view travels.
struct viewer_input {
  bool connected = true; ///< false: the viewer left (own-camera mode stops rendering for it)
  camera_mode mode = camera_mode::shared; ///< the view's (web.camera)
  view_spec view; ///< view.viewer: who (0: the view started, no viewer yet); view.input: its input's number
};

/// Data server -> compositor: a membership event as it is recorded (lost, joined, rebalanced),
/// as JSON, for the live view's ring panel.
struct ring_event {
  std::string json;
};

/// Data server -> compositor: a long stage's progress before the first frame (progress_report's
/// JSON: node, stage, done, elapsed_s), for the live view's status line.
struct stage_progress {
  std::string json;
};

/// Any node -> data server on connecting, as an agent or the compositor.
struct join_request {
  std::string name;
  node_role role = node_role::agent;
  caf::actor handle; ///< an agent_actor or a compositor_actor, as `role` says
  std::uint64_t gossip_id = 0; ///< its member id on the overlay (0: one process, no overlay)
  /// Its SWIM incarnation once it joined the overlay: a failure the overlay reports about an
  /// earlier incarnation (the process it replaced at the same address) is not about this one.
  std::uint32_t gossip_incarnation = 0;
  /// Rejoining a data server that took over (issue 16): the ring version, position and owner-set
  /// digest the agent holds (held_version 0: nothing, a fresh join), and for a compositor the
  /// frames it has written.
  std::uint32_t held_version = 0, held_peer = 0;
  std::uint64_t held_digest = 0, written = 0;
  bool standby = false; ///< a standby compositor (issue 16): gets frame_done's entries until it takes over
  /// An agent: the most bytes a transfer to it may hold (bulk_in's limit, from its memory); a
  /// scene part beyond it is refused by the data server before it is sent. 0: not said.
  std::uint64_t max_transfer_bytes = 0;
};

/// Primary data server -> each standby data server (issue 16): what the standby needs to take
/// over, whole at its registration and after every ring change (a few KB: fragment ids, not
/// geometry; the standby loaded the scene itself); a frame_done follows each written frame.
struct ds_replica {
  std::uint32_t term = 1; ///< the primary's term: a data server that takes over runs term + 1
  std::uint32_t version = 0;
  std::uint64_t from_frame = 0, done = 0;
  std::vector<std::string> names;                   ///< the ring, in running order
  std::vector<std::uint64_t> gossip_ids;            ///< the same positions
  std::vector<std::uint32_t> gossip_incarnations;
  std::string compositor_name;
  std::uint64_t compositor_gossip = 0;
  std::vector<std::vector<std::uint32_t>> fragments_of; ///< jigsaw: the plan by position
  std::vector<std::vector<std::uint32_t>> faces_of;     ///< classic only (jigsaw: from the fragments)
  std::vector<std::uint64_t> digests;
  std::vector<memory_report> memory;
  std::string events;                               ///< membership events so far (JSON array)
  bool rebalance_pending = false;
  std::uint64_t faces = 0, fragments = 0;           ///< the primary's scene: the standby's copy must match
};

/// The standby's node -> its data server actor: the primary's handle (connected), to register with.
struct standby_of {
  caf::actor primary;
  std::string name;        ///< how the log names it (empty: the config's first data server)
  std::uint64_t gossip = 0; ///< its member on the overlay (0: the config's first data server's)
};

/// A standby data server's node -> the primary, before the standby loads the scene (issue 16):
/// send me the mesh file you loaded unless I hold it. `have`: BLAKE2b-256 digests (hex) of the
/// copies this node holds (its own, its cache's); `requester` takes bulk_chunk and mesh_file and
/// acknowledges the chunks to the primary.
struct mesh_request {
  mesh_receiver_actor requester;
  std::vector<std::string> have;
};

/// Primary -> mesh_request's requester: the file it loaded. Its bytes went ahead as bulk transfer
/// `bulk` (0: none sent, because the requester holds `digest`, the mesh is built from its name
/// (gaea-sphere:N), or `error` says why the primary could not read it).
struct mesh_file {
  std::string name;   ///< the file's base name (its extension names the format), or the built mesh's
  std::string digest; ///< BLAKE2b-256 of the bytes, hex ("" for a built mesh)
  std::uint64_t size = 0;
  std::uint64_t bulk = 0;
  std::string error;
};

/// Data server -> a node whose join_request it refused, naming why. `retry`: the reason may pass
/// (an agent restarted before its former self was declared lost), so the node asks again later;
/// otherwise it ends with the reason.
struct join_refused {
  std::string reason;
  bool retry = false;
  std::uint32_t retry_ms = 0; ///< ask again after this long (0: the joiner's own backoff)
};

/// Agent -> data server: scene uploaded and buddy set in hand.
struct node_ready {
  memory_report memory;
};

/// Compositor -> data server: frame written, complete.
struct frame_done {
  std::uint64_t frame = 0;
  /// With standby compositors (issue 16): the frame's stats.json entry (JSON), which the data
  /// server passes to them, so one that takes over writes every frame's; else empty.
  std::string stats;
};

/// Anyone -> data server: the run cannot go on; the reason names the node.
struct cluster_failure {
  std::string reason;
};

/// The node's signal thread -> its data server or compositor (local only): a stop signal came
/// (stop_signal.hpp); end the run now, writing the statistics of the frames done.
struct stop_request {
  std::int32_t signal = 0;
};

/// Buddy monitor -> its agent and the data server: the watched peer is gone.
struct buddy_down {
  std::uint32_t version = 0; ///< of the ring in which watcher and buddy are positions
  std::uint32_t watcher = 0, buddy = 0;
  std::string reason;
  bool by_gossip = false;        ///< seen by the overlay (else: the connection to it was lost)
  std::uint32_t incarnation = 0; ///< by_gossip: the SWIM incarnation declared dead
};

/// Geometry crosses the wire as one byte blob per block: CAF 0.17 serializes a vector of
/// numbers element by element (about 150 MB/s here) but a byte vector at memory speed, and a
/// middleman busy for seconds misses its heartbeats. Each array is a u64 count and its
/// elements, little-endian (geometry/byte_io.hpp: one memcpy on x86-64 and ARM64).
namespace wire {
template <class T> void put(bytes::writer& w, const std::vector<T>& v) { w.put_array(std::span<const T>(v)); }
template <class T> bool get(bytes::reader& in, std::vector<T>& v) { return in.get_array(v); }
template <class T> std::size_t size_of(const std::vector<T>& v) { return sizeof(std::uint64_t) + v.size() * sizeof(T); }
/// Bytes pack(x) makes, so a caller can reserve them once.
inline std::size_t packed_size(const face_block& x) {
  return size_of(x.fragments) + size_of(x.face_ids) + size_of(x.positions) + size_of(x.normals) + size_of(x.triangles) +
         size_of(x.colors);
}
inline std::size_t packed_size(const mask_block& x) {
  return size_of(x.positions) + size_of(x.triangles) + size_of(x.fragments) + size_of(x.offsets);
}
/// Appends x's arrays (packed_size(x) bytes).
inline void put(bytes::writer& w, const face_block& x) {
  put(w, x.fragments), put(w, x.face_ids), put(w, x.positions), put(w, x.normals), put(w, x.triangles), put(w, x.colors);
}
inline void put(bytes::writer& w, const mask_block& x) {
  put(w, x.positions), put(w, x.triangles), put(w, x.fragments), put(w, x.offsets);
}
template <class Block> std::vector<std::uint8_t> pack(const Block& x) {
  std::vector<std::uint8_t> out;
  out.reserve(packed_size(x));
  bytes::writer w(out);
  put(w, x);
  return out;
}
inline bool unpack(std::span<const std::uint8_t> in, face_block& x) {
  bytes::reader r(in);
  return get(r, x.fragments) && get(r, x.face_ids) && get(r, x.positions) && get(r, x.normals) && get(r, x.triangles) &&
         get(r, x.colors) && r.remaining() == 0;
}
inline bool unpack(std::span<const std::uint8_t> in, mask_block& x) {
  bytes::reader r(in);
  return get(r, x.positions) && get(r, x.triangles) && get(r, x.fragments) && get(r, x.offsets) && r.remaining() == 0;
}
template <class Inspector, class Block> typename Inspector::result_type inspect_block(Inspector& f, Block& x, const char* name) {
  if constexpr (Inspector::writes_state) {
    std::vector<std::uint8_t> bytes;
    return f(caf::meta::type_name(name), bytes, caf::meta::load_callback([&]() -> caf::error {
               return unpack(bytes, x) ? caf::error{} : caf::make_error(caf::sec::invalid_argument);
             }));
  } else {
    std::vector<std::uint8_t> bytes = pack(x);
    return f(caf::meta::type_name(name), bytes);
  }
}
} // namespace wire

template <class Inspector> typename Inspector::result_type inspect(Inspector& f, face_block& x) {
  return wire::inspect_block(f, x, "face_block");
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, mask_block& x) {
  return wire::inspect_block(f, x, "mask_block");
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, render_settings& x) {
  return f(caf::meta::type_name("render_settings"), x.mode, x.masks, x.token, x.tokens, x.width, x.height, x.pitch, x.fov, x.up, x.scissor, x.cull_back,
           x.front_ccw, x.depth_cull, x.occlusion, x.lod, x.lod_error, x.grid_clusters, x.cx, x.cy, x.cz, x.radius);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, scene_part& x) {
  return f(caf::meta::type_name("scene_part"), x.peer, x.agents, x.version, x.from_frame, x.digest, x.settings, x.own, x.exact_masks,
           x.masks, x.next, x.previous, x.compositor, x.next_gossip, x.compositor_gossip, x.silent, x.bulk);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, ring_update& x) {
  return f(caf::meta::type_name("ring_update"), x.version, x.from_frame, x.peer, x.agents, x.digest, x.take_buddy,
           x.buddy_unchanged, x.extra,
           x.new_masks, x.masks, x.next, x.previous, x.compositor, x.next_gossip, x.compositor_gossip, x.bulk);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, packed_block& x) {
  return f(caf::meta::type_name("packed_block"), x.fragments, x.faces, x.vertices, x.has_normals, x.has_colors, x.bytes);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, buddy_set& x) {
  return f(caf::meta::type_name("buddy_set"), x.owner, x.version, x.digest, x.block, x.bulk);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, bulk_chunk& x) {
  return f(caf::meta::type_name("bulk_chunk"), x.transfer, x.total, x.bytes);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, bulk_ack& x) {
  return f(caf::meta::type_name("bulk_ack"), x.transfer, x.received);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, owner_set_version& x) {
  return f(caf::meta::type_name("owner_set_version"), x.node, x.version);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, buddy_set_request& x) {
  return f(caf::meta::type_name("buddy_set_request"), x.version, x.requester);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, gossip_event& x) {
  return f(caf::meta::type_name("gossip_event"), x.what, x.node, x.metadata, x.incarnation, x.wall_ns);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, memory_report& x) {
  return f(caf::meta::type_name("memory_report"), x.peer, x.version, x.own_bytes, x.buddy_bytes, x.mask_bytes,
           x.own_faces, x.buddy_faces, x.mask_triangles);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, view_spec& x) {
  return f(caf::meta::type_name("view_spec"), x.yaw, x.pitch, x.distance, x.viewer, x.input);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, viewpoint& x) {
  return f(caf::meta::type_name("viewpoint"), x.frame, x.view, x.dispatched_ns, x.dispatch_clock);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, frame_token& x) {
  return f(caf::meta::type_name("frame_token"), x.frame, x.version, x.view, x.dispatched_ns, x.dispatch_clock);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, viewer_input& x) {
  return f(caf::meta::type_name("viewer_input"), x.connected, x.mode, x.view);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, ring_event& x) {
  return f(caf::meta::type_name("ring_event"), x.json);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, stage_progress& x) {
  return f(caf::meta::type_name("stage_progress"), x.json);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, send_turn& x) {
  return f(caf::meta::type_name("send_turn"), x.frame, x.version);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, draw_counts& x) {
  return f(caf::meta::type_name("draw_counts"), x.own_triangles, x.mask_triangles, x.clusters, x.culled_frustum, x.culled_cone,
           x.culled_occlusion, x.own_cut, x.lod_level);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, sub_image& x) {
  return f(caf::meta::type_name("sub_image"), x.frame, x.peer, x.version, x.digest, x.width, x.height, x.bytes, x.draw_ms,
           x.readback_ms, x.encode_ms, x.counts, x.view, x.dispatched_ns, x.dispatch_clock, x.sent_ns, x.sent_clock);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, frame_plan& x) {
  return f(caf::meta::type_name("frame_plan"), x.version, x.first_frame, x.frames, x.digests, x.run_json);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, stop_request& x) {
  return f(caf::meta::type_name("stop_request"), x.signal);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, join_refused& x) {
  return f(caf::meta::type_name("join_refused"), x.reason, x.retry, x.retry_ms);
}

template <class Inspector> typename Inspector::result_type inspect(Inspector& f, join_request& x) {
  return f(caf::meta::type_name("join_request"), x.name, x.role, x.handle, x.gossip_id, x.gossip_incarnation, x.held_version,
           x.held_peer, x.held_digest, x.written, x.standby, x.max_transfer_bytes);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, ds_replica& x) {
  return f(caf::meta::type_name("ds_replica"), x.term, x.version, x.from_frame, x.done, x.names, x.gossip_ids,
           x.gossip_incarnations, x.compositor_name, x.compositor_gossip, x.fragments_of, x.faces_of, x.digests, x.memory,
           x.events, x.rebalance_pending, x.faces, x.fragments);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, standby_of& x) {
  return f(caf::meta::type_name("standby_of"), x.primary, x.name, x.gossip);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, mesh_request& x) {
  return f(caf::meta::type_name("mesh_request"), x.requester, x.have);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, mesh_file& x) {
  return f(caf::meta::type_name("mesh_file"), x.name, x.digest, x.size, x.bulk, x.error);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, node_ready& x) {
  return f(caf::meta::type_name("node_ready"), x.memory);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, frame_done& x) {
  return f(caf::meta::type_name("frame_done"), x.frame, x.stats);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, cluster_failure& x) {
  return f(caf::meta::type_name("cluster_failure"), x.reason);
}
template <class Inspector> typename Inspector::result_type inspect(Inspector& f, buddy_down& x) {
  return f(caf::meta::type_name("buddy_down"), x.version, x.watcher, x.buddy, x.reason, x.by_gossip, x.incarnation);
}

/// Registers every type above; call on every node before constructing its actor_system.
void register_messages(caf::actor_system_config& cfg);

/// Steady-clock nanoseconds (CLOCK_MONOTONIC). Comparable only within one clock: not between
/// hosts, nor between processes in different time namespaces (unshare --time); a stamp from
/// another process travels with its gossip member id and is converted with the offset the
/// gossip measured (gossip/clock_offset.hpp).
std::int64_t now_ns();

/// Wall-clock nanoseconds since the epoch: membership events and written frames, comparable
/// with `date +%s%N` in deploy/chaos.sh.
std::int64_t wall_ns();

} // namespace ecove::actors
