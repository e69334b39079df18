#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <set>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "actors/exit_words.hpp"
#include "actors/actors.hpp"
#include "actors/stop_signal.hpp"
#include "actors/frame_assembler.hpp"
#include "actors/gossip/udp_node.hpp"
#include "actors/messages.hpp"
#include "actors/web/web_view.hpp"
#include "geometry/write_file_atomically.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/egl_context.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::actors {
namespace {

namespace fs = std::filesystem;
using clock_type = std::chrono::steady_clock;

/// Eq. 3.3's times of one sub-image, kept until its frame is written. Every time is on one
/// clock: RT and encode are durations on the agent's; CLT is the arrival on ours minus the send
/// converted from the agent's clock to ours (offset from the gossip's round trips).
struct part_timing {
  std::uint32_t peer, version;
  double rt, encode;              ///< ms
  std::optional<double> clt;      ///< ms; none while no offset to the agent's clock is known
  double clt_error = 0;           ///< ms: |clt - the true CLT| <= this (the offset's bound)
  std::int64_t dispatched_ns;
  std::uint64_t dispatch_clock;
  view_spec view;
  draw_counts counts;
};

/// A stamp of `clock`'s (a gossip member id) converted to this process's steady clock.
struct local_time {
  std::int64_t ns;
  double error_ms; ///< the offset's error bound
};

struct compositor_state {
  std::string node;
  cluster_config cfg;
  data_server_actor ds;
  std::shared_ptr<const scene> ref_scene;
  std::unique_ptr<render::egl_context> egl;
  std::unique_ptr<render::gl_renderer> gl;
  std::optional<frame_assembler> assembler;
  nlohmann::json run = nlohmann::json::object();
  nlohmann::json frames = nlohmann::json::array();
  std::map<std::string, std::size_t> rejected;
  std::map<std::uint64_t, std::vector<part_timing>> timings; ///< per frame, in arrival order
  std::uint64_t gossip_id = 0;                      ///< this node's member: stamps of it need no offset
  std::shared_ptr<const gossip::udp_node> overlay;  ///< the offsets to other members' clocks (null: one process)
  std::set<std::uint64_t> clocks_used;              ///< other members whose stamps were converted
  std::uint64_t clt_unconverted = 0, latency_unconverted = 0; ///< times left out: no offset yet
  std::int64_t last_written_ns = 0, first_written_ns = 0;
  std::uint64_t mismatched_total = 0, holes_total = 0, conflicts_total = 0, bytes_total = 0;
  bool failed = false;
  bool stats_written = false;
  bool joined = false;                           ///< joined a data server once (later: after a takeover)
  // -- standby compositors (issue 16)
  bool standby = false;          ///< holds the written frames' entries until a frame_plan makes it the compositor
  bool has_standbys = false;     ///< the config has standby compositors: frame_done carries each frame's entry
  std::uint64_t adopted = 0;     ///< frames written by the compositor before this one (entries only)
  std::int64_t next_flush_ns = 0; ///< stats.json is written again then (about every second while running)
  std::shared_ptr<web::web_view> web;            ///< the live view (null: none)
  std::map<std::string, std::uint64_t> sent_bytes; ///< sub-image bytes received, by node name
  std::uint64_t written = 0;                     ///< frames written
  std::uint64_t inputs_forwarded = 0;            ///< viewer inputs sent to the data server (after coalescing) (frames keeps the last 1000 of a run until stopped)
  bool until_stopped() const { return cfg.frames == 0; }
  static inline const char* name = "ecove.compositor";
};

using compositor_self = compositor_actor::stateful_pointer<compositor_state>;

/// `remote_ns`, read on member `clock`'s steady clock, on ours; none while no offset is known.
std::optional<local_time> to_local(compositor_state& st, std::uint64_t clock, std::int64_t remote_ns) {
  if (clock == 0 || clock == st.gossip_id) return local_time{remote_ns, 0.0}; // this process's own clock
  if (!st.overlay) return std::nullopt;
  const auto e = st.overlay->clock_offset(clock);
  if (!e) return std::nullopt;
  st.clocks_used.insert(clock);
  return local_time{e->to_local(remote_ns), double(e->error_ns) * 1e-6};
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// stats.json, atomically (a reader never sees half of it). `final`: the run's last, with its
/// summary printed; otherwise the frames so far, quietly (a compositor killed mid-run leaves them).
void write_stats(compositor_state& st, bool final = true) {
  if (final) st.stats_written = true;
  std::vector<double> interval, rt, clt, cmp, latency;
  for (const auto& f : st.frames) {
    if (f.contains("interval_ms")) interval.push_back(f["interval_ms"]);
    rt.push_back(f["timings_ms"]["RT_max"]);
    if (!f["timings_ms"]["CLT_max"].is_null()) clt.push_back(f["timings_ms"]["CLT_max"]);
    cmp.push_back(f["timings_ms"]["CMP"]);
    if (!f["timings_ms"]["latency"].is_null()) latency.push_back(f["timings_ms"]["latency"]);
  }
  // Which clocks the times are on, and the offsets used (issue 14: one clock per measurement).
  nlohmann::json members = nlohmann::json::array();
  for (const std::uint64_t c : st.clocks_used) {
    nlohmann::json m = {{"member", gossip::address_text(c)}};
    if (const auto e = st.overlay ? st.overlay->clock_offset(c) : std::nullopt)
      m.update({{"offset_ms", double(e->offset_ns) * 1e-6}, {"error_ms", double(e->error_ns) * 1e-6},
                {"rtt_ms", double(e->rtt_ns) * 1e-6}, {"samples", e->samples}});
    members.push_back(std::move(m));
  }
  const nlohmann::json clocks = {
      {"reference", "the compositor's steady clock" + (st.gossip_id ? " (member " + gossip::address_text(st.gossip_id) + ")" : std::string())},
      {"method", "CLT = arrival - send, latency = written - dispatch; a send or dispatch time from another process is "
                 "converted with that member's clock offset (NTP-style, from the gossip's ping/ack round trips: "
                 "the lowest-RTT recent sample, error bound rtt/2 plus 500 ppm drift since); a frame's "
                 "clock_error_ms bounds each of its times' error (0: one clock)"},
      {"members", members},
      {"left_out", {{"CLT", st.clt_unconverted}, {"latency", st.latency_unconverted}}}};
  const double span_s = double(st.last_written_ns - st.first_written_ns) * 1e-9;
  nlohmann::json summary = {
      {"frames", st.written},
      {"fps", st.written - st.adopted > 1 && span_s > 0 ? double(st.written - st.adopted - 1) / span_s : 0.0},
      {"frames_written_here", st.written - st.adopted},
      {"median_ms", {{"frame_interval", median(interval)}, {"RT_max", median(rt)}, {"CLT_max", clt.empty() ? nlohmann::json(nullptr) : nlohmann::json(median(clt))},
                     {"CMP", median(cmp)}, {"latency", latency.empty() ? nlohmann::json(nullptr) : nlohmann::json(median(latency))}}},
      {"bytes_per_frame", st.written == 0 ? 0.0 : double(st.bytes_total) / double(st.written)},
      {"mismatched_pixels", st.mismatched_total}, {"holes", st.holes_total}, {"conflicts", st.conflicts_total},
      {"rejected_parts", st.rejected}, {"clocks", clocks}};
  if (st.web) {
    const auto w = st.web->counters();
    summary["web"] = {{"url", st.web->url()}, {"viewers_seen", w.viewers_seen}, {"frames_published", w.published},
                      {"frames_encoded", w.encoded}, {"frames_sent", w.sent}, {"frames_dropped", w.dropped},
                      {"encode_ms_mean", w.encoded ? w.encode_ms_total / double(w.encoded) : 0.0},
                      {"image_bytes_mean", w.encoded ? double(w.encoded_bytes) / double(w.encoded) : 0.0},
                      {"send_wait_ms_mean", w.sent ? w.wait_ms_total / double(w.sent) : 0.0},
                      {"input_to_encoded_ms_median", w.input_to_encoded_ms.empty() ? nlohmann::json(nullptr) : nlohmann::json(median(w.input_to_encoded_ms))},
                      {"input_to_encoded_ms", w.input_to_encoded_ms},
                      {"send_write_ms_mean", w.sent ? w.write_ms_total / double(w.sent) : 0.0},
                      {"inputs", w.inputs}, {"inputs_refused", w.inputs_refused}, {"inputs_forwarded", st.inputs_forwarded},
                      {"closed_malformed", w.closed_malformed}, {"refused_token", w.refused_token}};
  }
  nlohmann::json doc = st.run;
  doc["summary"] = summary;
  doc["frames"] = st.frames;
  geometry::write_file_atomically(fs::path(st.cfg.out_dir) / "stats.json", doc.dump(2) + "\n");
  if (!final) return;
  std::printf("%s: %llu frames, %.2f fps; median frame interval %.1f ms, RT (slowest agent) %.1f ms, CLT %.2f ms, "
              "CMP %.2f ms, %.0f bytes a frame\n",
              st.node.c_str(), static_cast<unsigned long long>(st.written), summary["fps"].get<double>(), median(interval), median(rt), median(clt),
              median(cmp), summary["bytes_per_frame"].get<double>());
  if (st.gl)
    std::printf("%s: against the single-node reference: %llu mismatched pixels in all, %llu holes, %llu conflicts\n",
                st.node.c_str(), static_cast<unsigned long long>(st.mismatched_total),
                static_cast<unsigned long long>(st.holes_total), static_cast<unsigned long long>(st.conflicts_total));
  std::printf("%s: wrote %s/stats.json%s\n", st.node.c_str(), st.cfg.out_dir.c_str(),
              st.cfg.png && !st.until_stopped() ? " and frame_NNNN.png (with reference_, diff_ when checking)" : "");
  std::fflush(stdout);
}

/// How long a frame may stay incomplete: runtime.frame_timeout, plus 5 us for each triangle the
/// busiest agent of the ring draws (own and masks): 200 k triangles a second, ten times below one
/// llvmpipe core's rate, so that a first frame of 14 M triangles an agent on a shared core is not
/// taken for a silent agent (dragon x64, 4 agents: 70 s more; the bunny: 0.1 s).
struct frame_bound {
  double seconds = 0.0;
  std::string why; ///< "12.5 s (runtime.frame_timeout 10 s + 5 us a triangle, 0.5 M at agent-2)"
};
frame_bound frame_bound_of(const compositor_state& st) {
  std::uint64_t most = 0;
  std::string busiest;
  if (const auto it = st.run.find("nodes"); it != st.run.end() && it->is_array())
    for (const auto& n : *it) {
      const std::uint64_t t = n.value("own_faces", std::uint64_t{0}) + n.value("mask_triangles", std::uint64_t{0});
      if (t > most) {
        most = t;
        busiest = n.value("name", std::string());
      }
    }
  frame_bound b;
  const double extra = 5e-6 * double(most);
  b.seconds = st.cfg.frame_timeout + extra;
  char text[160];
  if (most == 0) std::snprintf(text, sizeof text, "%g s (runtime.frame_timeout)", st.cfg.frame_timeout);
  else
    std::snprintf(text, sizeof text, "%.3g s (runtime.frame_timeout %g s + 5 us a triangle, %.3g M at %s)", b.seconds,
                  st.cfg.frame_timeout, double(most) * 1e-6, busiest.c_str());
  b.why = text;
  return b;
}

void write_frame(compositor_self self, complete_frame& cf) {
  auto& st = self->state;
  const std::int64_t t_now = now_ns();
  std::vector<render::encoded_sub_image> parts;
  double rt_max = 0.0, encode_max = 0.0, clt_max = 0.0, clt_error = 0.0;
  bool clt_missing = false;
  std::int64_t dispatched = 0;
  std::uint64_t dispatch_clock = 0;
  std::size_t bytes = 0;
  const std::uint32_t version = cf.parts.empty() ? 0 : cf.parts[0].version;
  nlohmann::json arrivals = nlohmann::json::array();
  const nlohmann::json& nodes = st.run["nodes"];
  std::vector<std::uint32_t> peer_of; // part index -> peer
  for (auto& p : cf.parts) {
    bytes += p.image.bytes.size();
    st.sent_bytes[p.peer < nodes.size() ? nodes[p.peer]["name"].get<std::string>() : "peer " + std::to_string(p.peer)] +=
        p.image.bytes.size();
    peer_of.push_back(p.peer);
    parts.push_back(std::move(p.image));
  }
  const auto c0 = clock_type::now();
  render::jigsaw_counts counts;
  const bool classic = st.cfg.mode == render_mode::classic;
  std::vector<std::uint8_t> owners; // the live view's colouring by owner: part index per pixel
  auto* owners_out = st.web ? &owners : nullptr;
  render::rgba_image frame =
      classic ? render::composite_depth(parts, owners_out) : render::composite_jigsaw(parts, &counts, owners_out);
  const double cmp = std::chrono::duration<double, std::milli>(clock_type::now() - c0).count();
  nlohmann::json f = {{"frame", cf.frame}, {"version", version}, {"bytes", bytes},
                      {"covered_pixels", render::covered_pixels(frame)}, {"conflicts", counts.conflicts},
                      {"holes", counts.holes}, {"written_wall_ns", wall_ns()}};
  view_spec view;
  nlohmann::json drawn = nlohmann::json::array(); // per agent, in arrival order
  for (const auto& t : st.timings[cf.frame]) {
    if (t.version != version) continue; // a part of an earlier ring, dropped by a later plan
    view = t.view;
    drawn.push_back({{"peer", t.peer}, {"rt_ms", t.rt}, {"own_triangles", t.counts.own_triangles},
                     {"mask_triangles", t.counts.mask_triangles}, {"clusters", t.counts.clusters},
                     {"culled_frustum", t.counts.culled_frustum}, {"culled_cone", t.counts.culled_cone},
                     {"culled_occlusion", t.counts.culled_occlusion}, {"own_cut", t.counts.own_cut},
                     {"lod_level", t.counts.lod_level}});
    rt_max = std::max(rt_max, t.rt);
    if (t.clt) {
      clt_max = std::max(clt_max, *t.clt);
      clt_error = std::max(clt_error, t.clt_error);
    } else {
      clt_missing = true;
    }
    encode_max = std::max(encode_max, t.encode);
    dispatched = t.dispatched_ns;
    dispatch_clock = t.dispatch_clock;
    arrivals.push_back(t.peer);
  }
  st.timings.erase(cf.frame);
  f["arrival_order"] = arrivals;
  f["agents"] = std::move(drawn);
  // CLT_max is null when a part's CLT could not be converted (the max would be a guess).
  if (clt_missing) ++st.clt_unconverted;
  const nlohmann::json clt_json = clt_missing ? nlohmann::json(nullptr) : nlohmann::json(clt_max);
  std::optional<local_time> dispatched_here;
  if (dispatched && !(dispatched_here = to_local(st, dispatch_clock, dispatched))) ++st.latency_unconverted;
  f["timings_ms"] = {{"RT_max", rt_max}, {"encode_max", encode_max}, {"CLT_max", clt_json}, {"CMP", cmp},
                     {"latency", dispatched_here ? nlohmann::json(double(now_ns() - dispatched_here->ns) * 1e-6)
                                 : dispatched    ? nlohmann::json(nullptr)
                                                 : nlohmann::json(0.0)}};
  f["clock_error_ms"] = {{"CLT_max", clt_missing ? nlohmann::json(nullptr) : nlohmann::json(clt_error)},
                         {"latency", dispatched_here ? nlohmann::json(dispatched_here->error_ms) : nlohmann::json(nullptr)}};
  if (st.written > st.adopted) f["interval_ms"] = double(t_now - st.last_written_ns) * 1e-6;
  if (st.written == st.adopted) st.first_written_ns = t_now;
  st.last_written_ns = t_now;
  const fs::path out(st.cfg.out_dir);
  const bool png = st.cfg.png && !st.until_stopped(); // a run until stopped would fill the disk
  if (st.gl) {
    const auto& sc = *st.ref_scene;
    const auto cam =
        render::orbit_camera(sc.bounds, view.yaw, view.pitch, double(st.cfg.width) / st.cfg.height, view.distance, st.cfg.lens());
    const auto reference = st.gl->render_reference(cam);
    const auto diff = render::compare_images(reference, frame);
    f["mismatched_pixels"] = diff.mismatched;
    f["visibly_wrong_pixels"] = diff.visibly_wrong;
    f["psnr_db"] = std::isfinite(diff.psnr_db) ? nlohmann::json(diff.psnr_db) : nlohmann::json("inf");
    st.mismatched_total += diff.mismatched;
    if (png) {
      render::write_png(out / render::frame_file_name("reference", cf.frame), reference);
      render::write_png(out / render::frame_file_name("diff", cf.frame), render::difference_image(reference, frame));
    }
  }
  if (png) render::write_png(out / render::frame_file_name("frame", cf.frame), frame);
  st.holes_total += counts.holes;
  st.conflicts_total += counts.conflicts;
  st.bytes_total += bytes;
  if (st.web) {
    web::frame_out w;
    w.frame = cf.frame;
    w.view = view;
    nlohmann::json info = {{"timings_ms", f["timings_ms"]}, {"interval_ms", f.contains("interval_ms") ? f["interval_ms"] : nlohmann::json(nullptr)},
                           {"version", version}, {"sub_image_bytes", bytes}, {"agents", parts.size()},
                           {"written_wall_ns", f["written_wall_ns"]}};
    if (f.contains("mismatched_pixels")) info["mismatched_pixels"] = f["mismatched_pixels"];
    nlohmann::json sent = nlohmann::json::array();
    for (const auto& n : nodes) sent.push_back(st.sent_bytes[n["name"].get<std::string>()]);
    info["sent_bytes_by_peer"] = sent;
    std::vector<std::uint8_t> peer_owners(owners.size(), 255); // part index -> the peer's ring position
    for (std::size_t i = 0; i < owners.size(); ++i)
      if (owners[i] < peer_of.size()) peer_owners[i] = static_cast<std::uint8_t>(std::min<std::uint32_t>(peer_of[owners[i]], 254));
    w.info = std::move(info);
    w.image = std::move(frame);
    w.owners = std::move(peer_owners);
    st.web->publish(std::move(w));
  }
  st.frames.push_back(std::move(f));
  if (st.until_stopped() && st.frames.size() > 20000) st.frames.erase(st.frames.begin(), st.frames.begin() + 10000);
  const std::uint64_t n = ++st.written;
  const std::string of = st.until_stopped() ? "" : "/" + std::to_string(st.cfg.frames);
  if (::isatty(STDERR_FILENO)) std::cerr << "\rframe " << n << of << std::flush;
  else if (n == 1 || n == st.cfg.frames || n % (st.until_stopped() ? 100 : std::clamp<std::uint64_t>(st.cfg.frames / 10, 1, 100)) == 0)
    std::cerr << "frame " << n << of << "\n";
  if (n == st.cfg.frames) {
    if (::isatty(STDERR_FILENO)) std::cerr << "\r\033[K";
    write_stats(st);
    if (st.web) st.web->finish(nlohmann::json{{"frames", st.written}, {"frames_asked", st.cfg.frames}}.dump());
  } else if (t_now >= st.next_flush_ns) {
    // At most 5% of the compositor's time: a long run's stats.json takes long to write.
    write_stats(st, false);
    const std::int64_t took = now_ns() - t_now;
    st.next_flush_ns = now_ns() + std::max<std::int64_t>(1'000'000'000, 20 * took);
  }
}

compositor_actor::behavior_type compositor(compositor_self self, std::string node, cluster_config cfg, std::shared_ptr<const scene> ref,
                         std::uint64_t gossip_id, std::shared_ptr<run_outcome> ended,
                         std::shared_ptr<const gossip::udp_node> overlay, std::shared_ptr<web::web_view> web,
                         std::function<void()> reconnect, bool standby) {
  auto& st = self->state;
  st.web = std::move(web);
  st.gossip_id = gossip_id;
  st.overlay = std::move(overlay);
  st.node = std::move(node);
  st.cfg = std::move(cfg);
  st.ref_scene = std::move(ref);
  st.standby = standby;
  st.has_standbys = !st.cfg.standby_compositors().empty();
  self->set_down_handler([=](caf::down_msg& msg) {
    auto& st = self->state;
    if (msg.source != st.ds.address()) return;
    if (!reconnect) return self->quit(msg.reason);
    // A standby takes over (issue 16): frames go on being written; the node connects this
    // compositor to the data server that acts now, which it tells how far it got.
    std::cerr << st.node << ": the data server went down (" << exit_in_words(msg.reason) << "); waiting for its standby\n";
    st.ds = nullptr;
    reconnect();
  });
  // Promise: an exception in a handler ends the compositor with its name and what failed as the
  // exit reason; the data server, which monitors it, ends the run with that reason.
  self->set_exception_handler([=](caf::scheduled_actor*, std::exception_ptr& e) -> caf::error {
    const std::string why = "compositor " + self->state.node + ": " + describe(e);
    std::cerr << why << std::endl;
    if (ended) ended->set(1, why);
    return caf::make_error(caf::sec::runtime_error, why);
  });
  return {
      [=](join_refused& r) {
        auto& st = self->state;
        if (r.retry && st.ds) {
          // A standby not yet taking over (issue 16): ask again.
          self->delayed_send(self, std::chrono::milliseconds(r.retry_ms ? r.retry_ms : 500), st.ds);
          return;
        }
        const std::string why = "compositor " + self->state.node + ": the data server refused it: " + r.reason;
        std::cerr << why << std::endl;
        if (ended) ended->set(1, why);
        self->quit(caf::make_error(caf::sec::runtime_error, why));
      },
      [=](data_server_actor& ds) {
        auto& st = self->state;
        const bool again = static_cast<bool>(st.assembler) || st.joined;
        st.ds = ds;
        st.joined = true;
        self->monitor(ds);
        if (again) { // after a takeover: how far this compositor got, and whether a view is live
          join_request j{st.node, node_role::compositor, caf::actor_cast<caf::actor>(self), gossip_id};
          j.written = st.assembler ? st.assembler->next_frame() : 0;
          j.standby = st.standby;
          self->send(ds, j);
          if (st.web) {
            viewer_input live;
            live.mode = st.cfg.camera;
            self->send(ds, live);
          }
          return;
        }
        try {
          std::error_code ec;
          fs::create_directories(st.cfg.out_dir, ec);
          if (ec || !fs::is_directory(st.cfg.out_dir))
            throw std::runtime_error(st.cfg.out_dir + ": cannot create the output folder (output.dir)");
          if (st.cfg.reference && st.ref_scene) {
            st.egl = std::make_unique<render::egl_context>();
            st.gl = std::make_unique<render::gl_renderer>(st.cfg.width, st.cfg.height);
            st.gl->set_scene(st.ref_scene->mesh, st.ref_scene->normals, st.ref_scene->bounds);
            const cull_choice cull = choose_cull(st.cfg.cull, st.ref_scene->closure); // as every agent draws
            st.gl->set_cull(cull.back, cull.front_ccw);
          }
        } catch (const std::exception& e) {
          self->send(ds, cluster_failure{st.node + ": " + e.what()});
          return;
        }
        join_request j{st.node, node_role::compositor, caf::actor_cast<caf::actor>(self), gossip_id};
        j.standby = st.standby;
        self->send(ds, j);
        if (st.standby) return; // no view: the compositor's node serves it
        if (st.web) {
          // The cameras are the viewers' from now on; their inputs come through us.
          viewer_input live;
          live.mode = st.cfg.camera;
          self->send(ds, live);
          // Weak: the view outlives nothing it wakes (a strong handle would keep this detached
          // actor, and so the actor system, from ever ending).
          st.web->on_input([w = caf::actor_cast<caf::weak_actor_ptr>(self)] {
            if (auto s = caf::actor_cast<caf::strong_actor_ptr>(w)) caf::anon_send(caf::actor_cast<compositor_actor>(s), web_input_atom::value);
          });
        }
      },
      // Promise: each viewer's latest input goes to the data server once (coalesced by the view).
      [=](web_input_atom) {
        auto& st = self->state;
        if (!st.web || !st.ds) return;
        for (auto& in : st.web->take_inputs()) {
          ++st.inputs_forwarded;
          self->send(st.ds, std::move(in));
        }
      },
      // Standby: a frame the compositor wrote, its stats.json entry kept in order.
      [=](frame_done& d) {
        auto& st = self->state;
        if (!st.standby || d.frame != st.written || d.stats.empty()) return;
        try {
          auto e = nlohmann::json::parse(d.stats);
          st.mismatched_total += e.value("mismatched_pixels", std::uint64_t{0});
          st.holes_total += e.value("holes", std::uint64_t{0});
          st.conflicts_total += e.value("conflicts", std::uint64_t{0});
          st.bytes_total += e.value("bytes", std::uint64_t{0});
          st.frames.push_back(std::move(e));
          st.written = st.adopted = d.frame + 1;
        } catch (const std::exception& ex) {
          std::cerr << st.node << ": frame " << d.frame << "'s entry does not parse: " << ex.what() << "\n";
        }
      },
      [=](ring_event& e) {
        if (self->state.web) self->state.web->event(std::move(e.json));
      },
      [=](stage_progress& p) {
        if (self->state.web) self->state.web->progress(std::move(p.json));
      },
      // The first plan, and each re-formed ring's from its first frame on.
      [=](frame_plan& plan) {
        auto& st = self->state;
        // Only the data server it is joined to plans (a superseded one may still send, issue 16).
        if (!st.ds || caf::actor_cast<caf::actor_addr>(self->current_sender()) != st.ds.address()) return;
        const bool first = !st.assembler;
        if (first) st.assembler.emplace(st.cfg.width, st.cfg.height);
        if (st.standby) {
          // A standby made the compositor: frames before the plan's are written (their entries in).
          st.standby = false;
          if (plan.first_frame != st.written)
            std::cerr << st.node << ": taking over at frame " << plan.first_frame << " with the entries of " << st.written
                      << " frames (stats.json lacks those between)\n";
          std::cerr << st.node << ": the compositor now, from frame " << plan.first_frame << std::endl;
          st.assembler->start_at(plan.first_frame);
          st.written = st.adopted = plan.first_frame;
        }
        st.assembler->expect(plan.first_frame, plan.frames, plan.digests, plan.version);
        st.run = nlohmann::json::parse(plan.run_json);
        if (st.web) st.web->ring(nlohmann::json{{"version", plan.version}, {"first_frame", plan.first_frame}, {"nodes", st.run["nodes"]},
                                                {"mesh", st.run["mesh"]}, {"faces", st.run["faces"]}, {"mode", st.run["mode"]},
                                                {"masks", st.run["masks"]}}.dump());
        if (first) self->delayed_send(self, std::chrono::milliseconds(100), tick_atom::value);
      },
      // Promise: frames are written in order, each only with every planned owner set's pixels;
      // anything else is counted by reason and dropped.
      [=](sub_image& img) {
        auto& st = self->state;
        if (!st.assembler || st.failed) return;
        const std::int64_t arrived = now_ns();
        const auto frame = img.frame;
        const auto peer = img.peer;
        part_timing timing{peer, img.version, img.draw_ms + img.readback_ms, img.encode_ms, std::nullopt, 0.0,
                           img.dispatched_ns, img.dispatch_clock, img.view, img.counts};
        if (const auto sent = to_local(st, img.sent_clock, img.sent_ns)) {
          timing.clt = double(arrived - sent->ns) * 1e-6;
          timing.clt_error = sent->error_ms;
        }
        arriving_part part{img.frame, img.peer, img.version, img.digest, {img.width, img.height, std::move(img.bytes)}, arrived};
        const auto v = st.assembler->add(std::move(part));
        if (v != part_verdict::accepted) {
          ++st.rejected[to_string(v)];
          // After a ring re-forms, frames already written and parts of the old ring are expected.
          if (v != part_verdict::already_written && v != part_verdict::stale_version)
            std::cerr << st.node << ": dropped frame " << frame << " from peer " << peer << ": " << to_string(v) << "\n";
          return;
        }
        st.timings[frame].push_back(timing);
        while (auto cf = st.assembler->pop_ready()) {
          try {
            write_frame(self, *cf);
          } catch (const std::exception& e) {
            st.failed = true;
            self->send(st.ds, cluster_failure{st.node + ": frame " + std::to_string(cf->frame) + ": " + e.what()});
            return;
          }
          self->send(st.ds, frame_done{cf->frame, st.has_standbys ? st.frames.back().dump() : std::string()});
        }
      },
      [=](tick_atom) {
        auto& st = self->state;
        if (st.failed || !st.assembler) return;
        const frame_bound bound = frame_bound_of(st);
        if (auto o = st.assembler->overdue(now_ns(), static_cast<std::int64_t>(bound.seconds * 1e9))) {
          std::string who;
          const auto& nodes = st.run["nodes"];
          for (auto q : o->missing)
            who += (who.empty() ? "" : ", ") + (q < nodes.size() ? nodes[q]["name"].get<std::string>() : "peer " + std::to_string(q));
          st.failed = true;
          self->send(st.ds, cluster_failure{"frame " + std::to_string(o->frame) + " still incomplete after " + bound.why +
                                            ": no sub-image from " + who});
          return;
        }
        self->delayed_send(self, std::chrono::milliseconds(100), tick_atom::value);
      },
      [=](stop_atom) { self->quit(); },
      // A stop signal: the statistics of the frames written so far, marked as stopped early.
      [=](stop_request& r) {
        auto& st = self->state;
        if (!st.stats_written && st.assembler) {
          st.run["stopped_early"] = {{"signal", stop_signal::name(r.signal)}, {"frames_done", st.frames.size()},
                                     {"frames_asked", st.cfg.frames}};
          write_stats(st);
        }
        // The live view's pages read the end as an end, not as a lost cluster.
        if (st.web && !st.standby)
          st.web->finish(nlohmann::json{{"frames", st.written}, {"frames_asked", st.cfg.frames},
                                        {"stopped_by", stop_signal::name(r.signal)}}.dump());
        // A run until stopped (render.frames = 0) ends as it should: status 0.
        if (ended) ended->set(st.until_stopped() ? 0 : 128 + r.signal, "stopped by " + stop_signal::name(r.signal));
        self->quit();
      },
  };
}

} // namespace

compositor_actor spawn_compositor(caf::actor_system& sys, const std::string& name, const cluster_config& config,
                            std::shared_ptr<const scene> reference_scene, std::uint64_t gossip_id,
                            std::shared_ptr<run_outcome> ended, std::shared_ptr<const gossip::udp_node> overlay,
                            std::shared_ptr<web::web_view> web, std::function<void()> reconnect, bool standby) {
  return sys.spawn<caf::detached>(compositor, name, config, std::move(reference_scene), gossip_id, std::move(ended),
                                  std::move(overlay), std::move(web), std::move(reconnect), standby);
}

} // namespace ecove::actors
