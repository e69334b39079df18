#pragma once
/// The live view (issue 15): the compositor's node serves one static page and a WebSocket
/// (civetweb). Composited frames go out as JPEG or PNG; viewers' drags and wheel turns come back
/// as views, coalesced to the latest per viewer, for the data server to render. Every viewer has
/// its own sender thread holding at most one frame: a viewer that reads slowly, or not at all,
/// has its frames replaced (counted as dropped) and never holds up the compositor or the others:
/// a page acknowledges each frame it has drawn, and at most two go unacknowledged. A write
/// that cannot finish within web_view::write_timeout_ms ends what that viewer is sent.
///
/// What travels on the socket (docs/web.md has the whole protocol):
/// - server -> page, binary: a frame, u32 little-endian n, n bytes of JSON (frame number, view,
///   eq. 3.3's stages, bytes per owner), then the image (image/jpeg or image/png);
/// - server -> page, text JSON: "hello" (viewer id, camera mode, what is rendered, ring, recent
///   events), "ring" (each re-formed ring), "event" (lost, joined, rebalanced, as they happen),
///   "progress" (a stage before the first frame: loading, partitioning, mask proxies), "error",
///   and "finished" (the run ended normally; a close 1000 follows);
/// - page -> server, text JSON: {"type":"view", "yaw", "pitch", "distance", "input"} and
///   {"type":"options", "image":"jpeg"|"png", "owners":bool} and {"type":"ack"} (a frame drawn).

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <condition_variable>
#include <vector>

#include <nlohmann/json.hpp>

#include "actors/cluster_config.hpp"
#include "actors/messages.hpp"
#include "render/image.hpp"

struct mg_context;
struct mg_connection;

namespace ecove::web {

struct options {
  actors::serve_address address;
  std::string token; ///< required of every request when not empty
  actors::camera_mode camera = actors::camera_mode::shared;
  actors::image_format image = actors::image_format::jpeg;
  int jpeg_quality = 80;
  unsigned max_viewers = 16;
  actors::view_spec home{0.0, 20.0, 3.09, 0, 0}; ///< the view a reset returns to (view_schedule.hpp's home_view)
  /// What is rendered, for the page's panel (an object: mesh, width, height, agents, frames).
  nlohmann::json scene = nlohmann::json::object();
  /// Where no surface was drawn, frames are sent in this colour (0xRRGGBB), and the page's
  /// canvas area has it too.
  std::uint32_t background = 0x303030;
};

/// One composited frame as the compositor hands it over.
struct frame_out {
  std::uint64_t frame = 0;
  actors::view_spec view;
  nlohmann::json info;                ///< stages and counters for the page (an object)
  render::rgba_image image;
  std::vector<std::uint8_t> owners;   ///< per pixel: the owning sub-image's index, 255 none
};

/// What the view has done so far (for stats.json and the tests).
struct web_counters {
  std::uint64_t published = 0, encoded = 0, sent = 0, dropped = 0;
  std::uint64_t viewers_seen = 0, inputs = 0, inputs_refused = 0, closed_malformed = 0, refused_token = 0, refused_full = 0;
  double encode_ms_total = 0;
  double wait_ms_total = 0;  ///< frames sent: from encoded to their write's start (a viewer's acks pace it)
  double write_ms_total = 0; ///< frames sent: their writes
  /// Input to picture as the server sees it: from a view's arrival to the encoding of the first
  /// frame rendered for it (or a later input of the same viewer), ms; the last 10000.
  std::vector<double> input_to_encoded_ms;
  std::uint64_t encoded_bytes = 0;
};

class web_view {
public:
  static constexpr int write_timeout_ms = 10000;
  static constexpr std::size_t max_message_bytes = 4096; ///< of a message from a page

  /// Listens at o.address (port 0: any free one, see port()); std::runtime_error naming the
  /// address when it cannot.
  explicit web_view(options o);
  ~web_view(); ///< closes every viewer and stops serving
  web_view(const web_view&) = delete;
  web_view& operator=(const web_view&) = delete;

  std::uint16_t port() const { return port_; }
  /// The URL to open, with the token when there is one.
  std::string url() const;

  /// Called (on a connection's thread) when viewer inputs wait in take_inputs; not again until
  /// they were taken.
  void on_input(std::function<void()> wake);
  /// Each viewer's latest input since the last call (and who left), in viewer order.
  std::vector<actors::viewer_input> take_inputs();

  /// From the compositor, never blocking on a viewer: the encoder takes the latest frame.
  void publish(frame_out f);
  /// The ring as it stands (JSON object: version, nodes), sent to all and to every newcomer.
  void ring(std::string json);
  /// A membership event (JSON object), sent to all; the last 64 go to every newcomer.
  void event(std::string json);
  /// Progress of a stage before the first frame (JSON object: node, stage, done, elapsed_s;
  /// progress_report's), sent to all; the latest goes to every newcomer in its hello.
  void progress(std::string json);
  /// The run ended normally (JSON object: frames, frames_asked, stopped_by when a signal ended
  /// it). Each viewer gets the frame still waiting for it, then {"type":"finished", "finished"},
  /// then a close 1000; a page that connects later gets the same after its hello. Waits until
  /// they are written, at most finish_wait_ms (a viewer that does not read is not waited for).
  void finish(std::string json);
  static constexpr int finish_wait_ms = 2000;

  web_counters counters() const;
  std::size_t viewers() const;

  // civetweb's callbacks (public for the C trampolines in web_view.cpp).
  int handle_request(mg_connection* conn);
  int handle_ws_connect(const mg_connection* conn);
  void handle_ws_ready(mg_connection* conn);
  int handle_ws_data(mg_connection* conn, int bits, char* data, std::size_t len);
  void handle_ws_close(const mg_connection* conn);

private:
  struct viewer;
  bool token_ok(const mg_connection* conn) const;
  void encode_loop();
  void send_text_to_all(const std::string& text);
  std::shared_ptr<viewer> find(const mg_connection* conn) const;
  void refuse_input(viewer& v, const std::string& why);
  void push_text(viewer& v, std::string text); ///< bounded: a viewer this far behind loses the oldest
  void queue_input(const actors::viewer_input& in); ///< the viewer's latest; wakes the compositor once
  void viewer_gone(std::uint32_t id);         ///< tells the data server (own mode: no more turns)

  options o_;
  std::uint16_t port_ = 0;
  mg_context* ctx_ = nullptr;

  mutable std::mutex mutex_; ///< guards everything below
  std::map<const mg_connection*, std::shared_ptr<viewer>> viewers_;
  std::uint32_t next_viewer_ = 1;
  std::map<std::uint32_t, actors::viewer_input> inputs_;
  std::function<void()> wake_;
  bool wake_pending_ = false;
  std::string ring_json_;
  std::deque<std::string> events_;
  std::string progress_json_; ///< the latest progress report (empty: none yet)
  std::string finished_json_; ///< finish()'s report (empty: the run goes on)
  web_counters counters_;

  std::mutex frame_mutex_;
  std::condition_variable frame_cv_;
  /// The latest published frame not yet encoded, per viewer it is for (own-camera mode: each
  /// viewer's latest, so one viewer's frames cannot crowd out another's; shared: key 0 only).
  std::map<std::uint32_t, std::unique_ptr<frame_out>> next_frames_;
  bool stopping_ = false;
  bool encoding_ = false; ///< the encoder holds a frame it took from next_frames_
  std::thread encoder_;
};

} // namespace ecove::web
