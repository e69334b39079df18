// Sealed TCP tunnel: round trips, wrong keys, rotation, garbage, replays, tampering, secrecy.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <functional>
#include <list>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <sodium.h>

#include "actors/security/sealed_tunnel.hpp"

using namespace ecove::security;
using namespace std::chrono_literals;
using bytes = std::vector<std::uint8_t>;
using steady = std::chrono::steady_clock;

namespace {

constexpr auto io_timeout = 10s; // any single test socket operation

keyring ring_of(const cluster_key& k) { return keyring(cluster_key::from_text(k.to_text())); }
bytes bytes_of(std::string_view s) { return {s.begin(), s.end()}; }

bool contains(const bytes& hay, std::string_view needle) {
  return std::search(hay.begin(), hay.end(), needle.begin(), needle.end()) != hay.end();
}

bool wait_until(const std::function<bool()>& ok, std::chrono::milliseconds limit = 5000ms) {
  const auto end = steady::now() + limit;
  while (!ok()) {
    if (steady::now() > end) return false;
    std::this_thread::sleep_for(2ms);
  }
  return true;
}

class sock {
public:
  explicit sock(int fd = -1) : fd_(fd) {}
  sock(sock&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  sock& operator=(sock&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  ~sock() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }

private:
  int fd_;
};

void set_timeouts(int fd) {
  const timeval tv{static_cast<time_t>(io_timeout.count()), 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
}

sockaddr_in loopback(std::uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  return a;
}

// Invalid when the connect fails. `source`: the local address to connect from (any of 127/8).
sock try_connect(std::uint16_t port, const char* source = nullptr) {
  sock s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (source) {
    sockaddr_in from{};
    from.sin_family = AF_INET;
    ::inet_pton(AF_INET, source, &from.sin_addr);
    if (::bind(s.get(), reinterpret_cast<const sockaddr*>(&from), sizeof from) != 0) return sock();
  }
  const sockaddr_in a = loopback(port);
  if (::connect(s.get(), reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) return sock();
  set_timeouts(s.get());
  const int one = 1;
  ::setsockopt(s.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return s;
}

sock connect_local(std::uint16_t port, const char* source = nullptr) {
  sock s = try_connect(port, source);
  REQUIRE(s.get() >= 0);
  return s;
}

// The plain end of a new sealed connection through `client` (REQUIREd to open).
sock open_via(tunnel_client& client) {
  socket_fd fd = client.open();
  INFO(client.last_error());
  REQUIRE(fd.valid());
  sock s(fd.release());
  set_timeouts(s.get());
  return s;
}

sock listen_local(std::uint16_t& port) {
  sock s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  const sockaddr_in a = loopback(0);
  REQUIRE(::bind(s.get(), reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0);
  REQUIRE(::listen(s.get(), 16) == 0);
  sockaddr_in bound{};
  socklen_t len = sizeof bound;
  ::getsockname(s.get(), reinterpret_cast<sockaddr*>(&bound), &len);
  port = ntohs(bound.sin_port);
  return s;
}

bool send_all(int fd, std::span<const std::uint8_t> b) {
  for (std::size_t at = 0; at < b.size();) {
    const ssize_t n = ::send(fd, b.data() + at, b.size() - at, MSG_NOSIGNAL);
    if (n <= 0) return false;
    at += static_cast<std::size_t>(n);
  }
  return true;
}

std::optional<bytes> recv_exact(int fd, std::size_t n) {
  bytes out(n);
  for (std::size_t at = 0; at < n;) {
    const ssize_t r = ::recv(fd, out.data() + at, n - at, 0);
    if (r <= 0) return std::nullopt;
    at += static_cast<std::size_t>(r);
  }
  return out;
}

// True when the peer closes fd (EOF or reset) within `limit`, discarding anything it still sends.
bool closed_within(int fd, std::chrono::milliseconds limit) {
  const auto end = steady::now() + limit;
  std::array<std::uint8_t, 4096> buf{};
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - steady::now()).count();
    if (left <= 0) return false;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left)) <= 0) continue;
    if (::recv(fd, buf.data(), buf.size(), 0) <= 0) return true;
  }
}

// Runs `body(fd)` on a thread for each connection accepted on 127.0.0.1 (ephemeral port), until
// destroyed. `body` polls `stop`.
class test_listener {
public:
  using body = std::function<void(sock, const std::atomic<bool>& stop)>;
  explicit test_listener(body b) : body_(std::move(b)), listener_(listen_local(port_)) {
    acceptor_ = std::thread([this] {
      while (!stop_) {
        pollfd p{listener_.get(), POLLIN, 0};
        if (::poll(&p, 1, 10) != 1) continue;
        sock s(::accept4(listener_.get(), nullptr, nullptr, SOCK_CLOEXEC));
        if (s.get() < 0) continue;
        set_timeouts(s.get());
        ++connections;
        std::lock_guard lock(mutex_);
        threads_.emplace_back([this, s = std::move(s)]() mutable { body_(std::move(s), stop_); });
      }
    });
  }
  ~test_listener() {
    stop_ = true;
    acceptor_.join();
    for (auto& t : threads_) t.join();
  }
  std::uint16_t port() const { return port_; }
  std::atomic<int> connections{0};

private:
  body body_;
  std::uint16_t port_ = 0;
  sock listener_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::list<std::thread> threads_;
  std::thread acceptor_;
};

// Reads what arrives within 10 ms into `got` (maybe nothing); false at EOF or error.
bool read_some(int from, bytes& got) {
  got.clear();
  pollfd p{from, POLLIN, 0};
  if (::poll(&p, 1, 10) != 1) return true;
  got.resize(65536);
  const ssize_t n = ::recv(from, got.data(), got.size(), 0);
  got.resize(static_cast<std::size_t>(std::max<ssize_t>(n, 0)));
  return n > 0;
}

// The "inner" service: echoes everything, counts connections and bytes.
struct echo_server {
  std::atomic<std::uint64_t> received{0};
  test_listener l{[this](sock s, const std::atomic<bool>& stop) {
    bytes got;
    while (!stop && read_some(s.get(), got)) {
      received += got.size(); // before echoing: once a sender has its echo, this counts it
      if (!send_all(s.get(), got)) break;
    }
  }};
  std::uint16_t port() const { return l.port(); }
};

// A TCP relay to 127.0.0.1:target that records both directions and can flip one bit of the
// client -> server stream.
class relay {
public:
  explicit relay(std::uint16_t target, std::optional<std::size_t> flip_at = {})
      : l_([this, target, flip_at](sock s, const std::atomic<bool>& stop) {
          sock up = try_connect(target); // a failure closes s at once (send/recv fail on -1)
          std::thread back([&] {
            bytes got;
            while (!stop && read_some(up.get(), got)) {
              record(down_, got);
              if (!send_all(s.get(), got)) break;
            }
            ::shutdown(s.get(), SHUT_RDWR);
          });
          bytes got;
          while (!stop && read_some(s.get(), got)) {
            {
              std::lock_guard lock(mutex_);
              const std::size_t at = up_.size();
              if (flip_at && *flip_at >= at && *flip_at < at + got.size()) got[*flip_at - at] ^= 0x10;
              up_.insert(up_.end(), got.begin(), got.end());
            }
            if (!send_all(up.get(), got)) break;
          }
          ::shutdown(up.get(), SHUT_RDWR);
          back.join();
        }) {}
  std::uint16_t port() const { return l_.port(); }
  bytes up() const {
    std::lock_guard lock(mutex_);
    return up_;
  }
  bytes down() const {
    std::lock_guard lock(mutex_);
    return down_;
  }

private:
  void record(bytes& to, const bytes& got) {
    std::lock_guard lock(mutex_);
    to.insert(to.end(), got.begin(), got.end());
  }
  mutable std::mutex mutex_;
  bytes up_, down_;
  test_listener l_; // last: its threads use the members above
};

// Sends `data` into the tunnel on `port` and reads as many bytes back (echoed).
bytes round_trip(int fd, const bytes& data) {
  std::thread writer([&] { send_all(fd, data); });
  auto back = recv_exact(fd, data.size());
  writer.join();
  return back.value_or(bytes{});
}

bytes round_trip(tunnel_client& client, const bytes& data) {
  const sock s = open_via(client);
  return round_trip(s.get(), data);
}

bytes random_bytes(std::size_t n) {
  bytes b(n);
  if (n > 0) randombytes_buf(b.data(), b.size()); // its buffer must not be null (UBSan)
  return b;
}

// A raw TCP connection to the server that has read its hello.
sock raw_after_hello(std::uint16_t port) {
  sock s = connect_local(port);
  const auto hello = recv_exact(s.get(), tunnel_wire::hello_bytes);
  REQUIRE(hello);
  REQUIRE(std::equal(tunnel_wire::magic.begin(), tunnel_wire::magic.end(), hello->begin()));
  return s;
}

bytes with_length(std::uint32_t n, const bytes& body) {
  bytes out(tunnel_wire::length_bytes + body.size());
  for (int i = 0; i < 4; ++i) out[i] = static_cast<std::uint8_t>(n >> (8 * i));
  std::copy(body.begin(), body.end(), out.begin() + tunnel_wire::length_bytes);
  return out;
}

// Bytes of the client's handshake frame on the wire: length + sealed "client" + Cs + Cc.
constexpr std::size_t client_hello_frame = tunnel_wire::length_bytes + wire::min_bytes + 6 + 2 * 32;

} // namespace

TEST_CASE("sealed tunnel: bytes round trip unchanged, small and 5 MB, sealed bytes exceed plain", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  tunnel_client client(client_ring, 2, "127.0.0.1", server.port());

  const sock s = open_via(client);
  REQUIRE((round_trip(s.get(), bytes_of("hello through the tunnel")) == bytes_of("hello through the tunnel")));
  // Latency: small messages one after another (Nagle or batching would cost ~40 ms each).
  const auto t0 = steady::now();
  for (int i = 0; i < 200; ++i) {
    const bytes msg = random_bytes(100);
    REQUIRE((round_trip(s.get(), msg) == msg));
  }
  CHECK(steady::now() - t0 < 2s);
  const bytes big = random_bytes(5 * 1024 * 1024);
  REQUIRE((round_trip(s.get(), big) == big));
  // A second connection while the first is open: each has its own pipe.
  const bytes other = random_bytes(300000);
  REQUIRE((round_trip(client, other) == other));

  const std::uint64_t plain = 24 + 200 * 100 + big.size() + other.size();
  REQUIRE(wait_until([&] { return server.counters().bytes_plain_out == plain && client.counters().bytes_plain_out == plain; }));
  const tunnel_counters c = client.counters(), sv = server.counters();
  CHECK(c.accepted == 2);
  CHECK(sv.accepted == 2);
  CHECK(c.refused + c.broken + sv.refused + sv.broken == 0);
  CHECK(c.drops.total() + sv.drops.total() == 0);
  CHECK(c.bytes_plain_in == plain);
  CHECK(sv.bytes_plain_in == plain);
  CHECK(c.bytes_sealed_out > c.bytes_plain_in);
  CHECK(c.bytes_sealed_in > c.bytes_plain_out);
  CHECK(sv.bytes_sealed_in == c.bytes_sealed_out);
  CHECK(echo.received == plain);
  CHECK(client.last_error().empty());
}

TEST_CASE("sealed tunnel: a client with another cluster key is refused before reaching the inner service", "[security][tunnel]") {
  const cluster_key ours = cluster_key::generate(), theirs = cluster_key::generate();
  const keyring server_ring = ring_of(ours), client_ring = ring_of(theirs);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  tunnel_client client(client_ring, 2, "127.0.0.1", server.port());

  CHECK_FALSE(client.open().valid());
  REQUIRE(wait_until([&] { return server.counters().refused == 1; }));
  const tunnel_counters sv = server.counters();
  CHECK(sv.drops.unknown_key + sv.drops.forged_or_tampered == 1);
  CHECK(sv.accepted == 0);
  CHECK(echo.l.connections == 0);
  CHECK(client.counters().refused == 1);
  const std::string e = client.last_error();
  INFO(e);
  CHECK(e.find("handshake") != std::string::npos);
  CHECK(e.find("127.0.0.1:" + std::to_string(server.port())) != std::string::npos);
  for (const cluster_key* k : {&ours, &theirs}) {
    const std::string text = k->to_text();
    CHECK(e.find(text) == std::string::npos);
    CHECK(e.find(text.substr(cluster_key::text_prefix.size())) == std::string::npos);
  }
}

TEST_CASE("sealed tunnel: rotation, a server with primary K2 and accepted K1 takes a K1 client", "[security][tunnel]") {
  const cluster_key k1 = cluster_key::generate(), k2 = cluster_key::generate();
  keyring server_ring = ring_of(k2);
  server_ring.accept(cluster_key::from_text(k1.to_text()));
  const keyring client_ring = ring_of(k1);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  tunnel_client client(client_ring, 2, "127.0.0.1", server.port());
  const bytes msg = random_bytes(100000);
  REQUIRE((round_trip(client, msg) == msg));
  CHECK(server.counters().accepted == 1);
  CHECK(client.counters().accepted == 1);
  CHECK(server.counters().drops.total() == 0);

  // And the other way round: a server still on K1 that accepts K2 takes a client already on K2.
  keyring old_server_ring = ring_of(k1), new_client_ring = ring_of(k1);
  old_server_ring.accept(cluster_key::from_text(k2.to_text()));
  new_client_ring.rotate(cluster_key::from_text(k2.to_text()));
  tunnel_server old_server(old_server_ring, 3, "127.0.0.1", 0, echo.port());
  tunnel_client new_client(new_client_ring, 4, "127.0.0.1", old_server.port());
  REQUIRE((round_trip(new_client, msg) == msg));
  CHECK(old_server.counters().accepted == 1);
}

TEST_CASE("sealed tunnel: raw garbage, truncated frames and silence after the hello are refused", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  tunnel_client client(client_ring, 2, "127.0.0.1", server.port());
  const std::size_t frame = client_hello_frame - tunnel_wire::length_bytes;

  // Silence: refused at the 2 s handshake timeout; meanwhile the server serves others.
  const auto t0 = steady::now();
  const sock silent = raw_after_hello(server.port());

  struct bad {
    const char* what;
    bytes sent;
    drop_reason reason;
  };
  bytes keyless(frame, 0x55);
  keyless[0] = wire::magic;
  keyless[1] = wire::version;
  const bad cases[] = {
      {"garbage", with_length(frame, bytes(frame, 'x')), drop_reason::bad_version},
      {"garbage with our magic", with_length(frame, keyless), drop_reason::unknown_key},
      {"huge length field", with_length(0xffffffffu, bytes(16, 'x')), drop_reason::forged_or_tampered},
      {"truncated frame", with_length(frame, bytes(50, 'x')), drop_reason::truncated},
      {"too short to be sealed", with_length(10, bytes(10, 'x')), drop_reason::truncated},
  };
  std::uint64_t refused = 0;
  for (const bad& b : cases) {
    INFO(b.what);
    const drop_counts before = server.counters().drops;
    const sock s = raw_after_hello(server.port());
    send_all(s.get(), b.sent);
    if (b.reason == drop_reason::truncated && b.sent.size() < frame) ::shutdown(s.get(), SHUT_WR);
    CHECK(closed_within(s.get(), 5000ms));
    ++refused;
    REQUIRE(wait_until([&] { return server.counters().refused >= refused; })); // + silence, if it is over already
    const drop_counts after = server.counters().drops;
    CHECK(after.of(b.reason) == before.of(b.reason) + 1);
    CHECK(after.total() == before.total() + 1);
    const bytes msg = random_bytes(1000);
    CHECK((round_trip(client, msg) == msg)); // still serving
  }
  CHECK(echo.l.connections == static_cast<int>(std::size(cases)));

  REQUIRE(closed_within(silent.get(), 5000ms));
  CHECK(steady::now() - t0 >= 1900ms);
  REQUIRE(wait_until([&] { return server.counters().refused == refused + 1; }));
  CHECK(server.counters().drops.total() == std::size(cases)); // silence has no drop reason
  CHECK(server.counters().accepted == std::size(cases));
}

TEST_CASE("sealed tunnel: a recorded connection replayed on a new one is refused and reveals no plaintext", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  relay tap(server.port());
  tunnel_client client(client_ring, 2, "127.0.0.1", tap.port());

  const std::string marker = "ECOVE-MARKER-7f3a-this-must-never-travel-in-clear";
  std::string text;
  for (int i = 0; i < 100; ++i) text += marker;
  const bytes msg = bytes_of(text);
  REQUIRE((round_trip(client, msg) == msg));
  const bytes recorded = tap.up();
  REQUIRE(recorded.size() > client_hello_frame + msg.size());
  CHECK_FALSE(contains(recorded, marker));
  CHECK_FALSE(contains(tap.down(), marker));
  CHECK_FALSE(contains(recorded, marker.substr(0, 12)));

  const std::uint64_t echoed = echo.received;
  const sock s = raw_after_hello(server.port());
  send_all(s.get(), recorded);
  REQUIRE(closed_within(s.get(), 5000ms));
  REQUIRE(wait_until([&] { return server.counters().refused == 1; }));
  CHECK(server.counters().drops.replayed == 1);
  CHECK(server.counters().accepted == 1);
  CHECK(echo.l.connections == 1);
  CHECK(echo.received == echoed);
}

TEST_CASE("sealed tunnel: one flipped bit in an established connection breaks it", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  // The first data frame follows the client's handshake frame: flip a ciphertext bit of it.
  relay tamper(server.port(), client_hello_frame + tunnel_wire::length_bytes + wire::header_bytes + 3);
  tunnel_client client(client_ring, 2, "127.0.0.1", tamper.port());

  const sock s = open_via(client);
  send_all(s.get(), bytes_of("a frame that will be tampered with"));
  REQUIRE(closed_within(s.get(), 5000ms));
  REQUIRE(wait_until([&] { return server.counters().broken == 1; }));
  CHECK(server.counters().drops.forged_or_tampered == 1);
  CHECK(server.counters().accepted == 1);
  CHECK(server.counters().refused == 0);
  CHECK(echo.received == 0);
}

TEST_CASE("sealed tunnel: stopping closes connections promptly, a busy port names host and port", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  auto server = std::make_unique<tunnel_server>(server_ring, 1, "127.0.0.1", 0, echo.port());
  const std::uint16_t port = server->port();
  try {
    tunnel_server clash(server_ring, 1, "127.0.0.1", port, echo.port());
    FAIL("a second server bound the same port");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find("127.0.0.1:" + std::to_string(port)) != std::string::npos);
  }

  tunnel_client client(client_ring, 2, "127.0.0.1", port);
  const sock s = open_via(client);
  REQUIRE((round_trip(s.get(), bytes_of("ping")) == bytes_of("ping")));
  const sock idle = raw_after_hello(port); // mid-handshake too
  const auto t0 = steady::now();
  server.reset(); // the remote goes away: the local side must see it
  CHECK(steady::now() - t0 < 300ms);
  CHECK(closed_within(s.get(), 1000ms));
  CHECK(closed_within(idle.get(), 1000ms));

  // Nothing listens now: the client reports why.
  CHECK_FALSE(client.open().valid());
  CHECK(client.last_error().find("refused") != std::string::npos);
}

namespace {

// A CAF BASP header (32 bytes) announcing `payload` bytes: operation 1 (client handshake), the
// length big-endian at bytes 4..7, the rest zero. The 1 GiB case is the exploit.
bytes basp_header(std::uint32_t payload) {
  bytes h(basp_wire::header_bytes, 0);
  h[0] = 1;
  for (int i = 0; i < 4; ++i) h[basp_wire::length_offset + i] = static_cast<std::uint8_t>(payload >> (8 * (3 - i)));
  return h;
}

bytes basp_message(std::size_t payload) {
  bytes m = basp_header(static_cast<std::uint32_t>(payload));
  const bytes body = random_bytes(payload);
  m.insert(m.end(), body.begin(), body.end());
  return m;
}

} // namespace

TEST_CASE("loopback_pair: two connected sockets, and nothing left listening", "[security][tunnel]") {
  auto [a, b] = loopback_pair();
  REQUIRE(a.valid());
  REQUIRE(b.valid());
  sockaddr_in a_local{}, b_peer{};
  socklen_t len = sizeof a_local;
  REQUIRE(::getsockname(a.get(), reinterpret_cast<sockaddr*>(&a_local), &len) == 0);
  len = sizeof b_peer;
  REQUIRE(::getpeername(b.get(), reinterpret_cast<sockaddr*>(&b_peer), &len) == 0);
  CHECK(a_local.sin_port == b_peer.sin_port);
  CHECK(a_local.sin_addr.s_addr == b_peer.sin_addr.s_addr);
  // The listener was closed: its port (b's local one) takes no connection.
  sockaddr_in b_local{};
  len = sizeof b_local;
  REQUIRE(::getsockname(b.get(), reinterpret_cast<sockaddr*>(&b_local), &len) == 0);
  CHECK(try_connect(ntohs(b_local.sin_port)).get() < 0);
  const bytes msg = random_bytes(1000);
  REQUIRE(send_all(b.get(), msg));
  pollfd p{a.get(), POLLIN, 0};
  REQUIRE(::poll(&p, 1, 5000) == 1);
  bytes got(2000);
  CHECK(::recv(a.get(), got.data(), got.size(), 0) == 1000);
}

TEST_CASE("sealed tunnel: a BASP header announcing more than the bound closes the connection before CAF sees it", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_limits bounded;
  bounded.max_basp_payload = 1 << 20;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port(), bounded);
  tunnel_client raw(client_ring, 2, "127.0.0.1", server.port()); // does not check what it sends

  // Messages within the bound pass, split anywhere: a header spread over two sends, a payload
  // at the bound.
  {
    const sock s = open_via(raw);
    bytes stream = basp_message(100);
    const bytes at_bound = basp_message(1 << 20), empty = basp_message(0);
    stream.insert(stream.end(), at_bound.begin(), at_bound.end());
    stream.insert(stream.end(), empty.begin(), empty.end());
    REQUIRE((round_trip(s.get(), bytes(stream.begin(), stream.begin() + 10)) == bytes(stream.begin(), stream.begin() + 10)));
    REQUIRE((round_trip(s.get(), bytes(stream.begin() + 10, stream.end())) == bytes(stream.begin() + 10, stream.end())));
  }
  const std::uint64_t echoed = echo.received;
  // The 32 bytes: 1 GiB announced. Closed, nothing of it forwarded.
  const sock s = open_via(raw);
  REQUIRE(send_all(s.get(), basp_header(0x40000000)));
  CHECK(closed_within(s.get(), 5000ms));
  REQUIRE(wait_until([&] { return server.counters().oversized == 1; }));
  CHECK(server.counters().broken == 1);
  CHECK(server.counters().drops.total() == 0);
  CHECK(echo.received == echoed);
  INFO(server.last_error());
  CHECK(server.last_error().find("1073741824 bytes") != std::string::npos);
  CHECK(server.last_error().find("1048576") != std::string::npos);

  // A bounded client refuses to send one itself, naming this process.
  tunnel_client careful(client_ring, 3, "127.0.0.1", server.port(), bounded);
  const sock c = open_via(careful);
  REQUIRE(send_all(c.get(), basp_header((1 << 20) + 1)));
  CHECK(closed_within(c.get(), 5000ms));
  REQUIRE(wait_until([&] { return careful.counters().oversized == 1; }));
  CHECK(careful.last_error().find("from this process") != std::string::npos);
  CHECK(server.counters().oversized == 1);
}

TEST_CASE("sealed tunnel: keyless connections get a small, short handshake budget and cannot lock a node out", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port());
  tunnel_client client(client_ring, 2, "127.0.0.1", server.port()); // connects from 127.0.0.1
  const bytes msg = random_bytes(1000);

  // The flood: 256 idle connections, here from one other address. Its budget holds
  // 8 of them in handshake; the rest are closed at once, and a member still gets in.
  std::vector<sock> idle;
  for (int i = 0; i < 256; ++i) idle.push_back(connect_local(server.port(), "127.0.0.2"));
  REQUIRE(wait_until([&] { return server.counters().turned_away == 256 - tunnel_server::max_handshaking_per_source; }));
  const auto t0 = steady::now();
  CHECK((round_trip(client, msg) == msg));
  CHECK(steady::now() - t0 < 1s);

  // From many addresses the flood fills the whole handshake budget; each of its connections
  // is closed after 2 s, and the member's retry gets in then.
  idle.clear();
  REQUIRE(wait_until([&] { return server.open_connections() == 0; }));
  const std::uint64_t before = server.counters().turned_away;
  for (int a = 0; a < 8; ++a) {
    const std::string from = "127.0.1." + std::to_string(a + 1);
    for (std::size_t i = 0; i < tunnel_server::max_handshaking_per_source; ++i) idle.push_back(connect_local(server.port(), from.c_str()));
  }
  REQUIRE(wait_until([&] { return server.counters().turned_away == before + 64 - tunnel_server::max_handshaking; }));
  const auto t1 = steady::now();
  socket_fd in;
  while (!in.valid() && steady::now() - t1 < 5s) {
    in = client.open();
    if (!in.valid()) std::this_thread::sleep_for(100ms);
  }
  REQUIRE(in.valid());
  CHECK(steady::now() - t1 > 1500ms); // it had to wait for the 2 s handshake deadline
  CHECK(steady::now() - t1 < 3s);
}

TEST_CASE("sealed tunnel: an address the server does not admit is closed before any byte", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_limits members_only;
  members_only.admit = [](const std::string& ip) { return ip == "127.0.0.1"; };
  tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port(), members_only);
  const sock stranger = connect_local(server.port(), "127.0.0.9");
  CHECK(closed_within(stranger.get(), 5000ms));
  CHECK(server.counters().turned_away == 1);
  CHECK(server.counters().bytes_sealed_out == 0);
  tunnel_client member(client_ring, 2, "127.0.0.1", server.port());
  const bytes msg = random_bytes(1000);
  CHECK((round_trip(member, msg) == msg));
}

TEST_CASE("sealed tunnel: silence_for follows the handshake's round trip above the configured least", "[security][tunnel]") {
  tunnel_limits l;
  l.keepalive_ms = 100;
  l.min_silence_ms = 500;
  CHECK(silence_for(l, 0.2) == 500);          // loopback: 2*100 + 0.8 + 200 < 500
  CHECK(silence_for(l, 40.0) == 560);         // 40 ms round trip: 200 + 160 + 200
  CHECK(silence_for(l, 100.0) == 800);        // 200 + 400 + 200
  CHECK(silence_for(l, -5.0) == 500);         // a clock step backwards counts as 0
  l.min_silence_ms = 0;
  CHECK(silence_for(l, 0.0) == 400);
  CHECK(silence_for(l, 1e9) == 600000);       // bounded: 10 minutes
}

TEST_CASE("sealed tunnel: keepalives hold an idle connection open, a silent peer is closed after the bound", "[security][tunnel]") {
  const cluster_key k = cluster_key::generate();
  const keyring server_ring = ring_of(k), client_ring = ring_of(k);
  echo_server echo;
  tunnel_limits live;
  live.keepalive_ms = 20; // so that min_silence_ms is the bound on loopback (2*20 + 4 rtt + 200 < 300)
  live.min_silence_ms = 300;

  SECTION("both sides send keepalives: idle for 6 silence bounds, still open and echoing") {
    tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port(), live);
    tunnel_client client(client_ring, 2, "127.0.0.1", server.port(), live);
    const sock s = open_via(client);
    std::this_thread::sleep_for(1800ms);
    REQUIRE((round_trip(s.get(), bytes_of("still there")) == bytes_of("still there")));
    const tunnel_counters c = client.counters(), sv = server.counters();
    CHECK(c.silenced + sv.silenced == 0);
    // One keepalive per 20 ms idle, each way: about 90 in 1.8 s (at least half, allowing for a
    // loaded machine's late wake-ups).
    CHECK(c.keepalives_out >= 45);
    CHECK(sv.keepalives_in <= c.keepalives_out); // one may still be on its way
    CHECK(sv.keepalives_in + 2 >= c.keepalives_out);
    CHECK(sv.keepalives_out >= 45);
    CHECK(echo.received == 11);
    CHECK(c.rtt_ms_max > 0.0);
    CHECK(c.rtt_ms_max < 100.0);
  }

  SECTION("the server sends nothing (as a frozen peer): the client closes after 300..2000 ms") {
    tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port()); // no keepalives
    tunnel_client client(client_ring, 2, "127.0.0.1", server.port(), live);
    const sock s = open_via(client);
    const auto t0 = steady::now();
    std::uint8_t b = 0;
    const ssize_t n = ::recv(s.get(), &b, 1, 0); // EOF when the client's pipe gives up
    const auto waited = steady::now() - t0;
    CHECK(n == 0);
    CHECK(waited >= 300ms);
    CHECK(waited < 2000ms);
    REQUIRE(wait_until([&] { return client.counters().silenced == 1; }));
    INFO(client.last_error());
    CHECK(client.last_error().find("sent nothing for 300 ms") != std::string::npos);
    CHECK(client.counters().broken == 0);
  }

  SECTION("a transfer far longer than the bound, with the receiver slow to read, is not silence") {
    tunnel_server server(server_ring, 1, "127.0.0.1", 0, echo.port(), live);
    tunnel_client client(client_ring, 2, "127.0.0.1", server.port(), live);
    const sock s = open_via(client);
    // 24 MB out and back while this thread reads the echo in pieces with pauses: the pipes back
    // up (our own backlog) for well over 300 ms at a time.
    const bytes big = random_bytes(24 << 20);
    const auto cpu_s = [] {
      rusage u{};
      ::getrusage(RUSAGE_SELF, &u);
      return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
    };
    const double cpu0 = cpu_s();
    const auto wall0 = steady::now();
    std::thread writer([&] { send_all(s.get(), big); });
    bytes back;
    back.reserve(big.size());
    std::vector<std::uint8_t> piece(1 << 20);
    std::this_thread::sleep_for(1500ms); // nothing read: every buffer on the way fills up
    while (back.size() < big.size()) {
      const ssize_t n = ::recv(s.get(), piece.data(), piece.size(), 0);
      if (n <= 0) break;
      back.insert(back.end(), piece.begin(), piece.begin() + n);
      if (back.size() % (4 << 20) < static_cast<std::size_t>(n)) std::this_thread::sleep_for(400ms);
    }
    writer.join();
    // While the pipes are backed up nobody spins: a keepalive is not due with bytes queued
    // (a past deadline made poll return at once, a whole core per blocked pipe). Sealing and
    // opening 4 x 24 MB take well under half the 3.9 s of pauses.
    const double cpu = cpu_s() - cpu0, wall = std::chrono::duration<double>(steady::now() - wall0).count();
    INFO("cpu " << cpu << " s in " << wall << " s");
    CHECK(cpu < 0.5 * wall);
    CHECK(back.size() == big.size());
    CHECK((back == big));
    CHECK(client.counters().silenced + server.counters().silenced == 0);
  }
}
