#include <catch2/catch.hpp>

#include <chrono>
#include <cstring>
#include <optional>
#include <random>
#include <string>

#include <arpa/inet.h>
#include <nlohmann/json.hpp>
#include <png.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <turbojpeg.h>
#include <unistd.h>

#include "actors/web/encode_image.hpp"
#include "actors/web/web_view.hpp"
#include "render/composite.hpp"
#include "render/encode_active_pixels.hpp"

using namespace ecove;

namespace {

render::rgba_image gradient(int w, int h) {
  render::rgba_image img{w, h, std::vector<std::uint8_t>(4u * w * h)};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      auto* p = img.at(x, y);
      p[0] = static_cast<std::uint8_t>(x * 255 / (w - 1));
      p[1] = static_cast<std::uint8_t>(y * 255 / (h - 1));
      p[2] = 128;
      p[3] = 255;
    }
  return img;
}

/// (status, body) of `GET path` against 127.0.0.1:port.
std::pair<int, std::string> http_get(std::uint16_t port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  const std::string req = "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  REQUIRE(::send(fd, req.data(), req.size(), 0) == static_cast<ssize_t>(req.size()));
  std::string got;
  char buf[65536];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) got.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  const auto sp = got.find(' ');
  REQUIRE(sp != std::string::npos);
  const auto body = got.find("\r\n\r\n");
  return {std::stoi(got.substr(sp + 1, 3)), body == std::string::npos ? "" : got.substr(body + 4)};
}

/// A WebSocket client (RFC 6455) for these tests: the server's frames come unmasked, ours go
/// masked. Every read gives up after 10 s, so a missing message fails and does not hang.
struct ws_client {
  int fd = -1;
  std::string buf;
  struct message {
    int opcode = 0;
    std::string payload;
  };

  explicit ws_client(std::uint16_t port) {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    timeval tv{10, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    const std::string req = "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
    REQUIRE(::send(fd, req.data(), req.size(), 0) == static_cast<ssize_t>(req.size()));
    while (buf.find("\r\n\r\n") == std::string::npos) REQUIRE(fill());
    const auto end = buf.find("\r\n\r\n") + 4;
    REQUIRE(buf.substr(0, 12) == "HTTP/1.1 101");
    buf.erase(0, end);
  }
  ~ws_client() { ::close(fd); }

  bool fill() {
    char chunk[65536];
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n <= 0) return false;
    buf.append(chunk, static_cast<std::size_t>(n));
    return true;
  }
  /// The next message, or none when the connection ended or was silent for 10 s.
  std::optional<message> next() {
    for (;;) {
      if (auto m = parse()) {
        if (m->opcode == 0x9 || m->opcode == 0xA) continue; // pings
        return m;
      }
      if (!fill()) return std::nullopt;
    }
  }
  std::size_t big_endian(std::size_t at, int bytes) const {
    std::size_t v = 0;
    for (int i = 0; i < bytes; ++i) v = (v << 8) | static_cast<unsigned char>(buf[at + i]);
    return v;
  }
  std::optional<message> parse() {
    if (buf.size() < 2) return std::nullopt;
    std::size_t n = static_cast<unsigned char>(buf[1]) & 0x7f, head = 2;
    if (n == 126) {
      if (buf.size() < 4) return std::nullopt;
      n = big_endian(2, 2), head = 4;
    } else if (n == 127) {
      if (buf.size() < 10) return std::nullopt;
      n = big_endian(2, 8), head = 10;
    }
    if (buf.size() < head + n) return std::nullopt;
    message m{buf[0] & 0x0f, buf.substr(head, n)};
    buf.erase(0, head + n);
    return m;
  }
  void send_text(const std::string& text) {
    std::string f;
    f += static_cast<char>(0x81);
    REQUIRE(text.size() < 126);
    f += static_cast<char>(0x80 | text.size());
    const char mask[4] = {1, 2, 3, 4};
    f.append(mask, 4);
    for (std::size_t i = 0; i < text.size(); ++i) f += static_cast<char>(text[i] ^ mask[i % 4]);
    REQUIRE(::send(fd, f.data(), f.size(), 0) == static_cast<ssize_t>(f.size()));
  }
};

} // namespace

TEST_CASE("live view images: JPEG and PNG decode back to the frame", "[actors][web]") {
  const auto img = gradient(64, 48);
  web::jpeg_encoder jpeg;
  const auto j = jpeg.encode(img, 95);
  tjhandle d = tjInitDecompress();
  int w = 0, h = 0, sub = 0, space = 0;
  REQUIRE(tjDecompressHeader3(d, j.data(), j.size(), &w, &h, &sub, &space) == 0);
  CHECK(w == 64);
  CHECK(h == 48);
  std::vector<std::uint8_t> back(4u * w * h);
  REQUIRE(tjDecompress2(d, j.data(), j.size(), back.data(), w, 0, h, TJPF_RGBX, 0) == 0);
  tjDestroy(d);
  int worst = 0;
  for (std::size_t i = 0; i < back.size(); i += 4)
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(int(back[i + c]) - int(img.pixels[i + c])));
  CHECK(worst < 24); // quality 95 on a smooth gradient
  CHECK(jpeg.encode(img, 10).size() < j.size()); // lower quality, fewer bytes

  const auto p = web::encode_png(img);
  png_image pi{};
  pi.version = PNG_IMAGE_VERSION;
  REQUIRE(png_image_begin_read_from_memory(&pi, p.data(), p.size()));
  pi.format = PNG_FORMAT_RGBA;
  std::vector<std::uint8_t> rgba(PNG_IMAGE_SIZE(pi));
  REQUIRE(png_image_finish_read(&pi, nullptr, rgba.data(), 0, nullptr));
  CHECK(rgba == img.pixels); // lossless (alpha was 255)
  CHECK_THROWS_WITH(jpeg.encode(render::rgba_image{}, 80), Catch::Contains("empty image"));
}

TEST_CASE("compositing reports each pixel's owner: the part whose colour it took", "[actors][web][render]") {
  // Three parts over a 32x16 frame with random ownership; the owner map must name, per pixel,
  // the first part (in order) that shaded it, found here by brute force over the parts' images.
  std::mt19937 rng(7);
  const int w = 32, h = 16;
  std::vector<render::rgba_image> images;
  std::vector<render::encoded_sub_image> parts;
  for (int k = 0; k < 3; ++k) {
    render::rgba_image img{w, h, std::vector<std::uint8_t>(4u * w * h, 0)};
    for (std::size_t i = 0; i < std::size_t(w) * h; ++i) {
      const unsigned r = rng() % 4;
      img.pixels[4 * i + 3] = r == 0 ? render::alpha_owned : r == 1 ? render::alpha_masked : render::alpha_empty;
      img.pixels[4 * i] = static_cast<std::uint8_t>(50 * k + 10);
    }
    parts.push_back(render::encode_active_pixels(img));
    images.push_back(std::move(img));
  }
  std::vector<std::uint8_t> owners;
  const auto frame = render::composite_jigsaw(parts, nullptr, &owners);
  REQUIRE(owners.size() == std::size_t(w) * h);
  for (std::size_t i = 0; i < owners.size(); ++i) {
    std::uint8_t expected = 255;
    for (std::size_t k = 0; k < images.size() && expected == 255; ++k)
      if (images[k].pixels[4 * i + 3] == render::alpha_owned) expected = static_cast<std::uint8_t>(k);
    INFO("pixel " << i);
    CHECK(owners[i] == expected);
    if (expected != 255) CHECK(frame.pixels[4 * i] == images[expected].pixels[4 * i]);
  }
  const auto tinted = web::tint_by_owner(frame, owners);
  for (std::size_t i = 0; i < owners.size(); ++i)
    if (owners[i] == 255) CHECK(std::memcmp(&tinted.pixels[4 * i], &frame.pixels[4 * i], 4) == 0);
}

TEST_CASE("live view server: the page's two files and nothing else, the token when one is set", "[actors][web]") {
  web::options o;
  o.address = actors::parse_serve_address("127.0.0.1:0");
  {
    web::web_view v(o);
    REQUIRE(v.port() != 0);
    CHECK(v.url() == "http://127.0.0.1:" + std::to_string(v.port()) + "/");
    const auto [s1, index] = http_get(v.port(), "/");
    CHECK(s1 == 200);
    CHECK_THAT(index, Catch::Contains("<canvas id=\"frame\"") && Catch::Contains("view.js"));
    CHECK(http_get(v.port(), "/view.js").first == 200);
    CHECK(http_get(v.port(), "/index.html").first == 200);
    for (const char* bad : {"/../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/web_view.cpp", "/page/view.js", "/view.js/"}) {
      INFO(bad);
      const auto [s, body] = http_get(v.port(), bad);
      CHECK(s == 404);
      CHECK_THAT(body, Catch::Contains("serves /, /index.html and /view.js"));
    }
    CHECK(v.viewers() == 0);
  }
  o.token = "abc";
  web::web_view v(o);
  CHECK(v.url() == "http://127.0.0.1:" + std::to_string(v.port()) + "/?token=abc");
  CHECK(http_get(v.port(), "/").first == 403);
  CHECK(http_get(v.port(), "/?token=abd").first == 403);
  CHECK(http_get(v.port(), "/?token=abcd").first == 403);
  CHECK(http_get(v.port(), "/?token=abc").first == 200);
  CHECK(v.counters().refused_token == 3);
  // A port in use is refused by name.
  o.address.port = v.port();
  CHECK_THROWS_WITH(web::web_view(o), Catch::Contains("cannot listen on 127.0.0.1:" + std::to_string(v.port())));
}

TEST_CASE("live view server: off loopback a token is made up when none is given", "[actors][web]") {
  web::options o;
  o.address = actors::parse_serve_address("0.0.0.0:0");
  web::web_view v(o);
  const std::string url = v.url();
  const auto at = url.find("?token=");
  REQUIRE(at != std::string::npos);
  CHECK(url.size() - at - 7 == 32);
  CHECK(http_get(v.port(), "/").first == 403);
  const std::string with_token = url.substr(url.find('/', 7)); // "/?token=..."
  CHECK(http_get(v.port(), with_token).first == 200);
}

TEST_CASE("live view server: the hello says what is rendered and the end of a run comes before a close 1000", "[actors][web]") {
  web::options o;
  o.address = actors::parse_serve_address("127.0.0.1:0");
  o.image = actors::image_format::png;
  o.scene = {{"mesh", "knot.ply"}, {"width", 8}, {"height", 4}, {"agents", 3}, {"frames", 1}};
  o.background = 0x112233;
  web::web_view v(o);
  ws_client a(v.port());
  const auto hello_msg = a.next();
  REQUIRE(hello_msg);
  REQUIRE(hello_msg->opcode == 0x1);
  const auto hello = nlohmann::json::parse(hello_msg->payload);
  CHECK(hello["type"] == "hello");
  CHECK(hello["scene"] == o.scene);
  CHECK(hello["background"] == "#112233");
  CHECK(hello["finished"].is_null());

  // A frame, its left half drawn (red), its right half not (black, alpha 0), then the end.
  web::frame_out f;
  f.frame = 0;
  f.image = {8, 4, std::vector<std::uint8_t>(4 * 8 * 4, 0)};
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      f.image.at(x, y)[0] = 200;
      f.image.at(x, y)[3] = render::alpha_owned;
    }
  v.publish(std::move(f));
  v.finish(R"({"frames":1,"frames_asked":1})");
  const auto frame = a.next();
  REQUIRE(frame);
  REQUIRE(frame->opcode == 0x2); // the frame published before the end comes before it
  std::uint32_t n = 0;
  for (int i = 0; i < 4; ++i) n |= std::uint32_t(static_cast<unsigned char>(frame->payload[i])) << (8 * i);
  const auto info = nlohmann::json::parse(frame->payload.substr(4, n));
  CHECK(info["frame"] == 0);
  CHECK(info["image"] == "png");
  const std::string png = frame->payload.substr(4 + n);
  png_image pi{};
  pi.version = PNG_IMAGE_VERSION;
  REQUIRE(png_image_begin_read_from_memory(&pi, png.data(), png.size()));
  pi.format = PNG_FORMAT_RGB;
  std::vector<std::uint8_t> rgb(PNG_IMAGE_SIZE(pi));
  REQUIRE(png_image_finish_read(&pi, nullptr, rgb.data(), 0, nullptr));
  REQUIRE(rgb.size() == 3u * 8 * 4);
  CHECK((rgb[0] == 200 && rgb[1] == 0 && rgb[2] == 0));                                  // drawn: as it was
  CHECK((rgb[3 * 7] == 0x11 && rgb[3 * 7 + 1] == 0x22 && rgb[3 * 7 + 2] == 0x33));       // not drawn: the background
  const auto end = a.next();
  REQUIRE(end);
  REQUIRE(end->opcode == 0x1);
  const auto finished = nlohmann::json::parse(end->payload);
  CHECK(finished["type"] == "finished");
  CHECK(finished["finished"]["frames"] == 1);
  const auto close = a.next();
  REQUIRE(close);
  CHECK(close->opcode == 0x8);
  REQUIRE(close->payload.size() >= 2);
  CHECK(((static_cast<unsigned char>(close->payload[0]) << 8) | static_cast<unsigned char>(close->payload[1])) == 1000);

  // A page that connects after the end hears how it ended, and is closed the same way.
  ws_client b(v.port());
  const auto late = b.next();
  REQUIRE(late);
  CHECK(nlohmann::json::parse(late->payload)["finished"]["frames"] == 1);
  const auto late_end = b.next();
  REQUIRE(late_end);
  CHECK(nlohmann::json::parse(late_end->payload)["type"] == "finished");
  const auto late_close = b.next();
  REQUIRE(late_close);
  CHECK(late_close->opcode == 0x8);
  // Once: a second end (a stop signal after the last frame) changes nothing and does not wait.
  const auto t0 = std::chrono::steady_clock::now();
  v.finish(R"({"frames":5,"frames_asked":1,"stopped_by":"SIGINT"})");
  CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(web::web_view::finish_wait_ms / 2));
}
