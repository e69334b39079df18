#include "actors/web/web_view.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <random>

#include <civetweb.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "actors/view_schedule.hpp"
#include "actors/web/encode_image.hpp"
#include "actors/web/web_page.hpp"

namespace ecove::web {

using nlohmann::json;

/// One connected page. Its sender thread alone writes frames and texts to the connection
/// (civetweb locks the connection per write); `frame` holds at most one frame, so a slow
/// reader's frames are replaced, not queued.
struct web_view::viewer {
  std::uint32_t id = 0;
  mg_connection* conn = nullptr;
  std::mutex m;
  std::condition_variable cv;
  std::shared_ptr<const std::string> frame; ///< the next frame message, if any
  std::chrono::steady_clock::time_point frame_at; ///< when it was put there
  std::deque<std::string> texts;            ///< at most max_texts
  static constexpr std::size_t max_texts = 256;
  actors::image_format image = actors::image_format::jpeg;
  bool owners = false;
  /// Frames sent and not yet acknowledged by the page (it acks each once drawn). A browser
  /// reads its socket eagerly and queues what it cannot draw yet, so without this window a
  /// page that draws slower than the cluster renders would fall seconds behind.
  unsigned in_flight = 0;
  static constexpr unsigned max_in_flight = 2;
  bool closed = false; ///< the connection is ending: the thread stops
  /// The run finished: the thread sends the waiting frame, the texts, final_text and a close
  /// 1000, then stops (finish_sent).
  bool finishing = false, finish_sent = false;
  std::string final_text;
  bool broken = false; ///< a write failed (timed out): nothing more is sent
  std::uint64_t sent = 0, dropped = 0;
  /// Input to picture in the server: the first input not yet seen in a frame, and when it came.
  std::uint64_t waiting_input = 0;
  std::chrono::steady_clock::time_point input_at;
  std::thread sender;
};

namespace {

int request_cb(mg_connection* conn, void* self) { return static_cast<web_view*>(self)->handle_request(conn); }
int ws_connect_cb(const mg_connection* conn, void* self) { return static_cast<web_view*>(self)->handle_ws_connect(conn); }
void ws_ready_cb(mg_connection* conn, void* self) { static_cast<web_view*>(self)->handle_ws_ready(conn); }
int ws_data_cb(mg_connection* conn, int bits, char* data, std::size_t len, void* self) {
  return static_cast<web_view*>(self)->handle_ws_data(conn, bits, data, len);
}
void ws_close_cb(const mg_connection* conn, void* self) { static_cast<web_view*>(self)->handle_ws_close(conn); }

/// civetweb's own log lines (a failed bind, a bad request) go to stderr, prefixed.
int log_cb(const mg_connection*, const char* message) {
  std::cerr << "web view: " << message << std::endl;
  return 1;
}

std::string random_token() {
  std::random_device rd; // /dev/urandom
  static const char hex[] = "0123456789abcdef";
  std::string t;
  for (int i = 0; i < 16; ++i) {
    const unsigned b = rd() & 0xff;
    t += hex[b >> 4];
    t += hex[b & 15];
  }
  return t;
}

bool equal_in_constant_time(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d |= static_cast<unsigned char>(a[i] ^ b[i]);
  return d == 0;
}

/// A close frame: status code (RFC 6455 section 7.4) and a reason the page shows.
void send_close(mg_connection* conn, std::uint16_t code, const std::string& reason) {
  std::string payload;
  payload += static_cast<char>(code >> 8);
  payload += static_cast<char>(code & 0xff);
  payload += reason.substr(0, 120); // a control frame's payload is at most 125 bytes
  mg_websocket_write(conn, MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE, payload.data(), payload.size());
}

void send_plain(mg_connection* conn, int status, const char* status_text, const std::string& body) {
  mg_printf(conn,
            "HTTP/1.1 %d %s\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: %zu\r\n"
            "Cache-Control: no-store\r\nConnection: close\r\n\r\n",
            status, status_text, body.size());
  mg_write(conn, body.data(), body.size());
}

std::string colour_text(std::uint32_t rgb) {
  char t[8];
  std::snprintf(t, sizeof t, "#%06x", static_cast<unsigned>(rgb & 0xffffff));
  return t;
}

json view_json(const actors::view_spec& v) {
  return {{"yaw", v.yaw}, {"pitch", v.pitch}, {"distance", v.distance}, {"viewer", v.viewer}, {"input", v.input}};
}

} // namespace

web_view::web_view(options o) : o_(std::move(o)) {
  if (!o_.address.loopback() && o_.token.empty()) o_.token = random_token();
  static const unsigned features = mg_init_library(MG_FEATURES_WEBSOCKET);
  if (!(features & MG_FEATURES_WEBSOCKET)) throw std::runtime_error("web view: this civetweb has no WebSocket support");
  encoder_ = std::thread([this] { encode_loop(); });
  const std::string listen = o_.address.host + ":" + std::to_string(o_.address.port);
  const std::string threads = std::to_string(o_.max_viewers + 4); // a WebSocket holds a worker thread
  const std::string write_timeout = std::to_string(write_timeout_ms);
  const char* opts[] = {"listening_ports", listen.c_str(), "num_threads", threads.c_str(), "request_timeout_ms",
                        write_timeout.c_str(), "websocket_timeout_ms", "30000", "enable_websocket_ping_pong", "yes",
                        "enable_keep_alive", "no",
                        // A frame leaves as a header write and a payload write: with Nagle the payload's
                        // last segment waited for the page's delayed ACK, 40 ms on Linux.
                        "tcp_nodelay", "1", nullptr};
  mg_callbacks cb{};
  cb.log_message = log_cb;
  char error[256] = "";
  mg_init_data init{};
  init.callbacks = &cb;
  init.user_data = this;
  init.configuration_options = opts;
  mg_error_data err{};
  err.text = error;
  err.text_buffer_size = sizeof error;
  ctx_ = mg_start2(&init, &err);
  if (!ctx_) {
    {
      std::lock_guard lk(frame_mutex_);
      stopping_ = true;
    }
    frame_cv_.notify_all();
    encoder_.join();
    throw std::runtime_error("web view: cannot listen on " + listen + " (web.serve): " + (*error ? error : "civetweb failed to start"));
  }
  mg_server_port ports[4]{};
  if (mg_get_server_ports(ctx_, 4, ports) >= 1) port_ = static_cast<std::uint16_t>(ports[0].port);
  mg_set_request_handler(ctx_, "**", request_cb, this);
  mg_set_websocket_handler(ctx_, "/ws", ws_connect_cb, ws_ready_cb, ws_data_cb, ws_close_cb, this);
}

web_view::~web_view() {
  mg_stop(ctx_); // ends every connection: the close handler joins each viewer's thread
  {
    std::lock_guard lk(frame_mutex_);
    stopping_ = true;
  }
  frame_cv_.notify_all();
  encoder_.join();
}

std::string web_view::url() const {
  std::string host = o_.address.host;
  if (host == "0.0.0.0") {
    char name[256] = "";
    host = ::gethostname(name, sizeof name) == 0 && *name ? name : "127.0.0.1";
  }
  return "http://" + host + ":" + std::to_string(port_) + "/" + (o_.token.empty() ? "" : "?token=" + o_.token);
}

bool web_view::token_ok(const mg_connection* conn) const {
  if (o_.token.empty()) return true;
  const mg_request_info* ri = mg_get_request_info(conn);
  if (!ri->query_string) return false;
  char given[129];
  const int n = mg_get_var(ri->query_string, std::strlen(ri->query_string), "token", given, sizeof given);
  return n > 0 && equal_in_constant_time(std::string(given, static_cast<std::size_t>(n)), o_.token);
}

int web_view::handle_request(mg_connection* conn) {
  const mg_request_info* ri = mg_get_request_info(conn);
  const std::string method = ri->request_method ? ri->request_method : "";
  if (method != "GET" && method != "HEAD") {
    send_plain(conn, 405, "Method Not Allowed", "the live view answers GET and HEAD only\n");
    return 405;
  }
  if (!token_ok(conn)) {
    std::lock_guard lk(mutex_);
    ++counters_.refused_token;
    send_plain(conn, 403, "Forbidden", "wrong or missing viewer token: open the URL ecove printed (it ends in ?token=...)\n");
    return 403;
  }
  // Only the page's own files, by exact name: no path reaches the file system.
  const std::string path = ri->local_uri ? ri->local_uri : "";
  const page_file* file = find_page_file(path == "/" ? "/index.html" : path);
  if (!file) {
    send_plain(conn, 404, "Not Found", "no such file: the live view serves /, /index.html and /view.js\n");
    return 404;
  }
  mg_printf(conn,
            "HTTP/1.1 200 OK\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n"
            "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
            file->content_type, file->size);
  if (method == "GET") mg_write(conn, file->bytes, file->size);
  return 200;
}

int web_view::handle_ws_connect(const mg_connection* conn) {
  std::lock_guard lk(mutex_);
  if (!token_ok(conn)) {
    ++counters_.refused_token;
    return 1; // refused: civetweb closes the connection
  }
  // Full: refused here, before it holds a worker thread (handle_ws_ready closes a late racer).
  if (viewers_.size() >= o_.max_viewers) {
    ++counters_.refused_full;
    return 1;
  }
  return 0;
}

void web_view::handle_ws_ready(mg_connection* conn) {
  auto v = std::make_shared<viewer>();
  v->conn = conn;
  v->image = o_.image;
  json hello;
  {
    std::lock_guard lk(mutex_);
    if (viewers_.size() >= o_.max_viewers) {
      send_close(conn, 1013, "the view has its " + std::to_string(o_.max_viewers) + " viewers already (web.max_viewers)");
      return;
    }
    v->id = next_viewer_++;
    ++counters_.viewers_seen;
    json events = json::array();
    for (const auto& e : events_) events.push_back(json::parse(e));
    hello = {{"type", "hello"},
             {"viewer", v->id},
             {"camera", actors::name_of(o_.camera)},
             {"image", actors::name_of(o_.image)},
             {"jpeg_quality", o_.jpeg_quality},
             {"home", {{"yaw", o_.home.yaw}, {"pitch", o_.home.pitch}, {"distance", o_.home.distance}}},
             {"limits", {{"pitch", actors::max_pitch}, {"min_distance", actors::min_distance}, {"max_distance", actors::max_distance}}},
             {"palette", owner_palette()},
             {"scene", o_.scene.is_object() ? o_.scene : json::object()},
             {"background", colour_text(o_.background)},
             {"ring", ring_json_.empty() ? json(nullptr) : json::parse(ring_json_)},
             {"events", events},
             {"progress", progress_json_.empty() ? json(nullptr) : json::parse(progress_json_)},
             {"finished", finished_json_.empty() ? json(nullptr) : json::parse(finished_json_)}};
    v->texts.push_back(hello.dump()); // before anyone else can find it in viewers_
    if (!finished_json_.empty()) { // a latecomer: it learns how the run ended, and is closed
      v->finishing = true;
      v->final_text = json{{"type", "finished"}, {"finished", json::parse(finished_json_)}}.dump();
    }
    viewers_[conn] = v;
  }
  v->sender = std::thread([this, v] {
    for (;;) {
      std::unique_lock lk(v->m);
      v->cv.wait(lk, [&] {
        return v->closed || v->finishing || !v->texts.empty() || (v->frame && v->in_flight < viewer::max_in_flight);
      });
      if (v->closed) return;
      bool ok;
      // Finishing: the last frame goes out even past the window, before the texts (the end comes last).
      if (v->finishing && v->frame) {
        const auto frame = std::move(v->frame);
        v->frame.reset();
        lk.unlock();
        ok = mg_websocket_write(v->conn, MG_WEBSOCKET_OPCODE_BINARY, frame->data(), frame->size()) > 0;
        if (ok) {
          std::lock_guard c(mutex_);
          ++counters_.sent;
        }
      } else if (v->finishing && v->texts.empty()) {
        const std::string text = v->final_text;
        lk.unlock();
        if (mg_websocket_write(v->conn, MG_WEBSOCKET_OPCODE_TEXT, text.data(), text.size()) > 0)
          send_close(v->conn, 1000, "the run is finished");
        {
          std::lock_guard l2(v->m);
          v->finish_sent = true;
        }
        v->cv.notify_all();
        return; // the page answers the close; handle_ws_close then joins this thread
      } else if (!v->texts.empty()) {
        const std::string text = std::move(v->texts.front());
        v->texts.pop_front();
        lk.unlock();
        ok = mg_websocket_write(v->conn, MG_WEBSOCKET_OPCODE_TEXT, text.data(), text.size()) > 0;
      } else {
        const auto frame = std::move(v->frame);
        const auto waited = std::chrono::steady_clock::now() - v->frame_at;
        v->frame.reset();
        ++v->in_flight;
        lk.unlock();
        const auto t0 = std::chrono::steady_clock::now();
        ok = mg_websocket_write(v->conn, MG_WEBSOCKET_OPCODE_BINARY, frame->data(), frame->size()) > 0;
        if (ok) {
          std::lock_guard c(mutex_);
          ++counters_.sent;
          counters_.wait_ms_total += std::chrono::duration<double, std::milli>(waited).count();
          counters_.write_ms_total += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        }
      }
      if (!ok) { // timed out (not read for write_timeout_ms) or gone: this viewer gets nothing more
        {
          std::lock_guard l2(v->m);
          v->broken = true;
        }
        viewer_gone(v->id); // own mode: its turns go to the others now
        return;
      }
    }
  });
  v->cv.notify_all();
}

void web_view::refuse_input(viewer& v, const std::string& why) {
  {
    std::lock_guard lk(mutex_);
    ++counters_.inputs_refused;
  }
  std::lock_guard lk(v.m);
  if (v.texts.size() < viewer::max_texts) v.texts.push_back(json{{"type", "error"}, {"message", why}}.dump());
  v.cv.notify_all();
}

int web_view::handle_ws_data(mg_connection* conn, int bits, char* data, std::size_t len) {
  const int opcode = bits & 0x0f;
  if (opcode == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (opcode == MG_WEBSOCKET_OPCODE_PING || opcode == MG_WEBSOCKET_OPCODE_PONG) return 1;
  const auto v = find(conn);
  if (!v) return 0;
  {
    std::lock_guard lk(v->m);
    if (v->broken || v->closed) return 0; // it gets nothing more: close
  }
  const auto close_malformed = [&](std::uint16_t code, const std::string& why) {
    {
      std::lock_guard lk(mutex_);
      ++counters_.closed_malformed;
    }
    {
      std::lock_guard lk(v->m);
      v->closed = true; // the sender writes nothing after the close frame
    }
    v->cv.notify_all();
    send_close(conn, code, why); // not under v->m: it may wait for the sender's write to end
    return 0;
  };
  if (opcode != MG_WEBSOCKET_OPCODE_TEXT) return close_malformed(1003, "only text (JSON) messages are understood");
  if (!(bits & 0x80)) return close_malformed(1003, "fragmented messages are not understood");
  if (len > max_message_bytes) return close_malformed(1009, "a message is at most 4096 bytes");
  const json m = json::parse(data, data + len, nullptr, false);
  if (m.is_discarded() || !m.is_object()) return close_malformed(1007, "a message must be a JSON object");
  const std::string type = m.contains("type") && m["type"].is_string() ? m["type"].get<std::string>() : "";
  if (type == "ack") { // a frame was drawn: room for the next
    std::lock_guard lk(v->m);
    if (v->in_flight > 0) --v->in_flight;
    v->cv.notify_all();
    return 1;
  }
  {
    std::lock_guard lk(mutex_);
    ++counters_.inputs;
  }
  if (type == "view") {
    actors::viewer_input in;
    in.mode = o_.camera;
    in.view.viewer = v->id;
    for (const char* k : {"yaw", "pitch", "distance", "input"})
      if (!m.contains(k) || !m[k].is_number()) return refuse_input(*v, std::string("view: \"") + k + "\" must be a number"), 1;
    in.view.yaw = m["yaw"].get<double>();
    in.view.pitch = m["pitch"].get<double>();
    in.view.distance = m["distance"].get<double>();
    const double input = m["input"].get<double>();
    if (!(input >= 1 && input <= 9e15 && input == std::floor(input)))
      return refuse_input(*v, "view: \"input\" must be a whole number from 1"), 1;
    in.view.input = static_cast<std::uint64_t>(input);
    if (const std::string bad = actors::check_view(in.view); !bad.empty()) return refuse_input(*v, "view: " + bad), 1;
    {
      std::lock_guard lk(v->m);
      if (!v->waiting_input) {
        v->waiting_input = in.view.input;
        v->input_at = std::chrono::steady_clock::now();
      }
    }
    queue_input(in);
    return 1;
  }
  if (type == "options") {
    std::lock_guard lk(v->m);
    for (const auto& [k, val] : m.items()) {
      if (k == "type") continue;
      if (k == "image" && val.is_string() && (val == "jpeg" || val == "png"))
        v->image = val == "png" ? actors::image_format::png : actors::image_format::jpeg;
      else if (k == "owners" && val.is_boolean())
        v->owners = val.get<bool>();
      else if (v->texts.size() < viewer::max_texts) {
        v->texts.push_back(json{{"type", "error"}, {"message", "options: \"" + k + "\" is not image (\"jpeg\" or \"png\") or owners (true or false)"}}.dump());
        v->cv.notify_all();
      }
    }
    return 1;
  }
  refuse_input(*v, "unknown message type \"" + type + "\" (expected \"view\", \"options\" or \"ack\")");
  return 1;
}

void web_view::queue_input(const actors::viewer_input& in) {
  std::function<void()> wake;
  {
    std::lock_guard lk(mutex_);
    inputs_[in.view.viewer] = in; // coalesced: only the latest of each viewer waits
    if (!wake_pending_ && wake_) {
      wake_pending_ = true;
      wake = wake_;
    }
  }
  if (wake) wake();
}

void web_view::viewer_gone(std::uint32_t id) {
  actors::viewer_input gone;
  gone.connected = false;
  gone.mode = o_.camera;
  gone.view.viewer = id;
  queue_input(gone);
}

void web_view::handle_ws_close(const mg_connection* conn) {
  std::shared_ptr<viewer> v;
  {
    std::lock_guard lk(mutex_);
    auto it = viewers_.find(conn);
    if (it == viewers_.end()) return;
    v = it->second;
    viewers_.erase(it);
  }
  {
    std::lock_guard lk(v->m);
    v->closed = true;
  }
  v->cv.notify_all();
  if (v->sender.joinable()) v->sender.join(); // the connection stays valid until we return
  viewer_gone(v->id);
}

std::shared_ptr<web_view::viewer> web_view::find(const mg_connection* conn) const {
  std::lock_guard lk(mutex_);
  auto it = viewers_.find(conn);
  return it == viewers_.end() ? nullptr : it->second;
}

void web_view::on_input(std::function<void()> wake) {
  std::function<void()> now;
  {
    std::lock_guard lk(mutex_);
    wake_ = std::move(wake);
    if (!inputs_.empty() && !wake_pending_) {
      wake_pending_ = true;
      now = wake_;
    }
  }
  if (now) now(); // inputs that came before the compositor joined
}

std::vector<actors::viewer_input> web_view::take_inputs() {
  std::lock_guard lk(mutex_);
  std::vector<actors::viewer_input> out;
  for (auto& [id, in] : inputs_) out.push_back(in);
  inputs_.clear();
  wake_pending_ = false;
  return out;
}

void web_view::publish(frame_out f) {
  {
    std::lock_guard lk(frame_mutex_);
    const std::uint32_t key = o_.camera == actors::camera_mode::own ? f.view.viewer : 0;
    if (next_frames_.count(key)) {
      std::lock_guard c(mutex_);
      ++counters_.dropped; // replaced before the encoder took it
    }
    next_frames_[key] = std::make_unique<frame_out>(std::move(f));
  }
  frame_cv_.notify_all(); // the encoder, and finish() waiting for it
  std::lock_guard lk(mutex_);
  ++counters_.published;
}

void web_view::send_text_to_all(const std::string& text) {
  std::vector<std::shared_ptr<viewer>> all;
  {
    std::lock_guard lk(mutex_);
    for (auto& [c, v] : viewers_) all.push_back(v);
  }
  for (auto& v : all) push_text(*v, text);
}

void web_view::push_text(viewer& v, std::string text) {
  std::lock_guard lk(v.m);
  if (v.texts.size() >= viewer::max_texts) v.texts.pop_front();
  v.texts.push_back(std::move(text));
  v.cv.notify_all();
}

void web_view::ring(std::string j) {
  {
    std::lock_guard lk(mutex_);
    ring_json_ = j;
  }
  send_text_to_all(json{{"type", "ring"}, {"ring", json::parse(j)}}.dump());
}

void web_view::event(std::string j) {
  {
    std::lock_guard lk(mutex_);
    events_.push_back(j);
    if (events_.size() > 64) events_.pop_front();
  }
  send_text_to_all(json{{"type", "event"}, {"event", json::parse(j)}}.dump());
}

void web_view::finish(std::string j) {
  json parsed = json::parse(j);
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(finish_wait_ms);
  {
    // The frames published before the end are handed to the viewers first.
    std::unique_lock lk(frame_mutex_);
    frame_cv_.wait_until(lk, until, [&] { return stopping_ || (next_frames_.empty() && !encoding_); });
  }
  const std::string text = json{{"type", "finished"}, {"finished", parsed}}.dump();
  std::vector<std::shared_ptr<viewer>> all;
  {
    std::lock_guard lk(mutex_);
    if (!finished_json_.empty()) return; // once
    finished_json_ = parsed.dump();
    for (auto& [c, v] : viewers_) all.push_back(v);
  }
  for (auto& v : all) {
    std::lock_guard lk(v->m);
    v->finishing = true;
    v->final_text = text;
    v->cv.notify_all();
  }
  for (auto& v : all) {
    std::unique_lock lk(v->m);
    v->cv.wait_until(lk, until, [&] { return v->finish_sent || v->closed || v->broken; });
  }
}

void web_view::progress(std::string j) {
  json parsed = json::parse(j);
  {
    std::lock_guard lk(mutex_);
    progress_json_ = std::move(j);
  }
  send_text_to_all(json{{"type", "progress"}, {"progress", std::move(parsed)}}.dump());
}

web_counters web_view::counters() const {
  std::lock_guard lk(mutex_);
  return counters_;
}

std::size_t web_view::viewers() const {
  std::lock_guard lk(mutex_);
  return viewers_.size();
}

void web_view::encode_loop() {
  std::unique_ptr<jpeg_encoder> jpeg;
  try {
    jpeg = std::make_unique<jpeg_encoder>();
  } catch (const std::exception& e) { // viewers still get PNG frames
    std::cerr << "web view: " << e.what() << "; frames go out as PNG" << std::endl;
  }
  for (;;) {
    std::unique_ptr<frame_out> f;
    {
      std::unique_lock lk(frame_mutex_);
      if (encoding_) { // the last frame taken is in its viewers' slots
        encoding_ = false;
        frame_cv_.notify_all();
      }
      frame_cv_.wait(lk, [&] { return stopping_ || !next_frames_.empty(); });
      if (stopping_) return;
      encoding_ = true;
      auto oldest = next_frames_.begin(); // the lowest frame number first: viewers take turns
      for (auto it = next_frames_.begin(); it != next_frames_.end(); ++it)
        if (it->second->frame < oldest->second->frame) oldest = it;
      f = std::move(oldest->second);
      next_frames_.erase(oldest);
    }
    // Who gets it: everyone in shared mode; in own mode the viewer it was rendered for (a frame
    // for nobody in particular, viewer 0, goes to all).
    std::vector<std::shared_ptr<viewer>> targets;
    {
      std::lock_guard lk(mutex_);
      for (auto& [c, v] : viewers_)
        if (o_.camera == actors::camera_mode::shared || f->view.viewer == 0 || f->view.viewer == v->id) targets.push_back(v);
    }
    if (targets.empty()) continue;
    // Where nothing was drawn the frame is black: one background colour in JPEG and PNG alike.
    const std::uint8_t bg[3] = {static_cast<std::uint8_t>(o_.background >> 16), static_cast<std::uint8_t>(o_.background >> 8),
                                static_cast<std::uint8_t>(o_.background)};
    for (std::size_t i = 0; i + 3 < f->image.pixels.size(); i += 4)
      if (f->image.pixels[i + 3] != render::alpha_owned) std::copy_n(bg, 3, f->image.pixels.data() + i);
    json info = f->info.is_object() ? std::move(f->info) : json::object();
    info["frame"] = f->frame;
    info["view"] = view_json(f->view);
    info["width"] = f->image.width;
    info["height"] = f->image.height;
    // One encoding per variant (format x owner colouring) that some target asked for.
    std::map<std::pair<int, bool>, std::shared_ptr<const std::string>> variants;
    for (auto& v : targets) {
      std::pair<int, bool> key;
      {
        std::lock_guard lk(v->m);
        if (v->closed || v->broken) continue;
        key = {static_cast<int>(v->image), v->owners};
      }
      auto& msg = variants[key];
      if (!msg) {
        const auto t0 = std::chrono::steady_clock::now();
        std::vector<std::uint8_t> bytes;
        try {
          const render::rgba_image tinted = key.second ? tint_by_owner(f->image, f->owners) : render::rgba_image{};
          const render::rgba_image& img = key.second ? tinted : f->image;
          const bool png = key.first == static_cast<int>(actors::image_format::png) || !jpeg;
          key.first = static_cast<int>(png ? actors::image_format::png : actors::image_format::jpeg);
          bytes = png ? encode_png(img) : jpeg->encode(img, o_.jpeg_quality);
        } catch (const std::exception& e) {
          std::cerr << "web view: frame " << f->frame << ": " << e.what() << std::endl;
          continue;
        }
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        info["image"] = key.first == static_cast<int>(actors::image_format::png) ? "png" : "jpeg";
        info["owners"] = key.second;
        info["encode_ms"] = ms;
        info["encoded_wall_ns"] = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                      std::chrono::system_clock::now().time_since_epoch()).count();
        info["image_bytes"] = bytes.size();
        const std::string head = info.dump();
        std::string m;
        m.reserve(4 + head.size() + bytes.size());
        const auto n = static_cast<std::uint32_t>(head.size());
        for (int i = 0; i < 4; ++i) m += static_cast<char>((n >> (8 * i)) & 0xff);
        m += head;
        m.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
        msg = std::make_shared<const std::string>(std::move(m));
        std::lock_guard lk(mutex_);
        ++counters_.encoded;
        counters_.encode_ms_total += ms;
        counters_.encoded_bytes += bytes.size();
      }
      std::lock_guard lk(v->m);
      if (v->waiting_input && f->view.viewer == v->id && f->view.input >= v->waiting_input) {
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - v->input_at).count();
        v->waiting_input = 0;
        std::lock_guard c(mutex_);
        counters_.input_to_encoded_ms.push_back(ms);
        if (counters_.input_to_encoded_ms.size() > 10000) counters_.input_to_encoded_ms.erase(counters_.input_to_encoded_ms.begin());
      }
      if (v->frame) {
        ++v->dropped;
        std::lock_guard c(mutex_);
        ++counters_.dropped;
      }
      v->frame = msg;
      v->frame_at = std::chrono::steady_clock::now();
      v->cv.notify_all();
    }
  }
}

} // namespace ecove::web
