#include <catch2/catch.hpp>

#include <cstring>
#include <random>
#include <string>

#include <arpa/inet.h>
#include <png.h>
#include <sys/socket.h>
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
