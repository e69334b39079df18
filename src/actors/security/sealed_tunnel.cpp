#include "actors/security/sealed_tunnel.hpp"

#include "geometry/byte_io.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <functional>
#include <initializer_list>
#include <list>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <sodium.h>
#include <system_error>

namespace ecove::security {
namespace {

using clk = std::chrono::steady_clock;
using bytes = std::vector<std::uint8_t>;
namespace tw = tunnel_wire;

constexpr auto handshake_timeout_server = std::chrono::seconds(2); // hello sent -> client frame in
constexpr auto handshake_timeout_client = std::chrono::seconds(5); // connect start -> server frame in
constexpr auto linger_timeout = std::chrono::seconds(2);           // to flush after the other side closed
constexpr auto starved_after = std::chrono::milliseconds(100);     // a poll this late: the host is overloaded
constexpr std::size_t max_frame = tw::max_chunk + wire::min_bytes;  // sealed bytes after a length field
constexpr std::size_t high_water = 4 * tw::max_chunk;              // bytes queued per direction before reading pauses
constexpr std::string_view client_tag = "client", server_tag = "server";
constexpr std::size_t client_plain = client_tag.size() + 2 * tw::challenge_bytes,
                      server_plain = server_tag.size() + tw::challenge_bytes;

std::uint64_t random_u64() {
  std::uint64_t v = 0;
  randombytes_buf(&v, sizeof v);
  return v;
}

void put_u32(std::uint8_t* at, std::uint32_t v) { ecove::bytes::store(at, v); }
std::uint32_t get_u32(const std::uint8_t* at) { return ecove::bytes::load<std::uint32_t>(at); }

std::span<const std::uint8_t> as_bytes(std::string_view s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

bytes concat(std::initializer_list<std::span<const std::uint8_t>> parts) {
  std::size_t n = 0;
  for (const auto& p : parts) n += p.size();
  bytes out(n);
  auto at = out.begin();
  for (const auto& p : parts) at = std::copy(p.begin(), p.end(), at);
  return out;
}

// u32 length + sealed message.
bytes frame_of(sealer& s, std::span<const std::uint8_t> plaintext) {
  const bytes sealed = s.seal(plaintext);
  std::array<std::uint8_t, tw::length_bytes> length{};
  put_u32(length.data(), static_cast<std::uint32_t>(sealed.size()));
  return concat({length, sealed});
}

bool transient(int err) { return err == EAGAIN || err == EWOULDBLOCK || err == EINTR; }

std::string host_port(const std::string& host, std::uint16_t port) { return host + ":" + std::to_string(port); }

using unique_fd = socket_fd;

void set_nodelay(int fd) {
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}

// Milliseconds for poll(): -1 for no deadline, rounded up so that poll never returns early.
int poll_ms(clk::time_point deadline) {
  if (deadline == clk::time_point::max()) return -1;
  const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - clk::now()).count();
  return static_cast<int>(std::clamp<decltype(left)>(left, 0, 60'000));
}

enum class io { ok, eof, timeout, stopped, error };

// Follows a BASP stream's framing through the bytes fed to it, in order.
class basp_meter {
public:
  explicit basp_meter(std::size_t max) : max_(max) {}
  // The payload length of the first header in `b` that announces more than the bound, if any.
  std::optional<std::uint32_t> oversized(std::span<const std::uint8_t> b) {
    if (max_ == 0) return std::nullopt;
    while (!b.empty()) {
      if (payload_left_ > 0) {
        const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(payload_left_, b.size()));
        payload_left_ -= n;
        b = b.subspan(n);
        continue;
      }
      const std::size_t n = std::min(basp_wire::header_bytes - have_, b.size());
      std::copy_n(b.begin(), n, header_.begin() + static_cast<std::ptrdiff_t>(have_));
      have_ += n;
      b = b.subspan(n);
      if (have_ < basp_wire::header_bytes) break;
      have_ = 0;
      std::uint32_t len = 0;
      for (std::size_t i = 0; i < 4; ++i) len = (len << 8) | header_[basp_wire::length_offset + i];
      if (len > max_) return len;
      payload_left_ = len;
    }
    return std::nullopt;
  }

private:
  std::size_t max_;
  std::array<std::uint8_t, basp_wire::header_bytes> header_{};
  std::size_t have_ = 0;           // header bytes so far
  std::uint64_t payload_left_ = 0; // payload bytes still to pass before the next header
};

std::string oversized_text(std::uint32_t announced, std::size_t max, const char* from) {
  return "a BASP message of " + std::to_string(announced) + " bytes from " + from + " exceeds the tunnel's bound of " +
         std::to_string(max) + " bytes; connection closed";
}

} // namespace

socket_fd::~socket_fd() {
  if (fd_ >= 0) ::close(fd_);
}

std::pair<socket_fd, socket_fd> loopback_pair() {
  const auto fail = [](const char* what) {
    throw std::runtime_error(std::string("loopback socket pair: ") + what + ": " + std::strerror(errno));
  };
  socket_fd listener(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!listener.valid()) fail("socket");
  sockaddr_in at{};
  at.sin_family = AF_INET;
  at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof at;
  if (::bind(listener.get(), reinterpret_cast<sockaddr*>(&at), sizeof at) != 0 || ::listen(listener.get(), 16) != 0 ||
      ::getsockname(listener.get(), reinterpret_cast<sockaddr*>(&at), &len) != 0)
    fail("listen on 127.0.0.1");
  socket_fd mine(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (!mine.valid()) fail("socket");
  if (::connect(mine.get(), reinterpret_cast<sockaddr*>(&at), sizeof at) != 0 && errno != EINPROGRESS) fail("connect");
  sockaddr_in from{};
  len = sizeof from;
  if (::getsockname(mine.get(), reinterpret_cast<sockaddr*>(&from), &len) != 0) fail("getsockname");
  const auto deadline = clk::now() + std::chrono::seconds(2);
  socket_fd theirs;
  while (!theirs.valid()) {
    pollfd p{listener.get(), POLLIN, 0};
    if (::poll(&p, 1, poll_ms(deadline)) == 0) {
      errno = ETIMEDOUT;
      fail("accept");
    }
    sockaddr_in peer{};
    len = sizeof peer;
    socket_fd fd(::accept4(listener.get(), reinterpret_cast<sockaddr*>(&peer), &len, SOCK_CLOEXEC));
    if (!fd.valid()) {
      if (transient(errno) || errno == ECONNABORTED) continue;
      fail("accept");
    }
    // Anyone else who connected in the meantime is closed: only our own socket is taken.
    if (peer.sin_addr.s_addr == from.sin_addr.s_addr && peer.sin_port == from.sin_port) theirs = std::move(fd);
  }
  pollfd p{mine.get(), POLLOUT, 0};
  int err = 0;
  len = sizeof err;
  if (::poll(&p, 1, 2000) != 1 || ::getsockopt(mine.get(), SOL_SOCKET, SO_ERROR, &err, &len) != 0 || err != 0) {
    errno = err ? err : ETIMEDOUT;
    fail("connect");
  }
  set_nodelay(mine.get());
  set_nodelay(theirs.get());
  return {std::move(mine), std::move(theirs)};
}

namespace detail {

// What a tunnel_server and a tunnel_client share: the listener, its acceptor thread, one thread
// per accepted connection, the stop pipe and the counters.
struct tunnel_core {
  const keyring& keys;
  std::uint64_t self_id; // not on the wire (ids there are random per connection)
  tunnel_limits limits;
  unique_fd listener, stop_r, stop_w; // stop_r turns readable (and stays so) when stopping
  std::uint16_t port = 0;

  std::atomic<std::uint64_t> accepted{0}, refused{0}, broken{0}, turned_away{0}, oversized{0}, silenced{0},
      keepalives_in{0}, keepalives_out{0}, plain_in{0}, plain_out{0}, sealed_in{0}, sealed_out{0};
  std::atomic<std::uint64_t> rtt_us_max{0};
  std::array<std::atomic<std::uint64_t>, 6> drops{}; // indexed by drop_reason

  mutable std::mutex mutex; // guards last_error, workers and handshaking
  std::string last_error;
  struct worker {
    std::thread thread;
    std::atomic<bool> done{false};
  };
  std::list<worker> workers;
  std::map<std::string, std::size_t> handshaking; // connections in handshake, per source address
  std::size_t handshaking_total = 0;
  std::function<void(unique_fd, std::function<void()>)> handler; // per accepted connection; calls its second
                                                                  // argument once the handshake is over
  std::thread acceptor;

  tunnel_core(const keyring& k, std::uint64_t id, tunnel_limits l) : keys(k), self_id(id), limits(std::move(l)) {
    if (sodium_init() < 0) throw std::runtime_error("libsodium failed to initialise");
    int p[2];
    if (::pipe2(p, O_CLOEXEC | O_NONBLOCK) != 0) throw std::runtime_error(std::string("pipe2: ") + std::strerror(errno));
    stop_r = unique_fd(p[0]);
    stop_w = unique_fd(p[1]);
  }

  // Binds and listens on host:port; throws naming host:port.
  void listen_on(const std::string& host, std::uint16_t want) {
    const std::string where = host_port(host, want);
    addrinfo hints{};
    hints.ai_family = AF_INET; // the overlay names nodes by IPv4 address: the same address here
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_PASSIVE;
    addrinfo* found = nullptr;
    const std::string service = std::to_string(want);
    if (const int rc = ::getaddrinfo(host.empty() ? nullptr : host.c_str(), service.c_str(), &hints, &found); rc != 0)
      throw std::runtime_error("sealed tunnel: cannot listen on " + where + ": " + ::gai_strerror(rc));
    std::string why = "no address";
    for (addrinfo* a = found; a; a = a->ai_next) {
      unique_fd fd(::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol));
      const int one = 1;
      if (fd.get() < 0 || ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0 ||
          ::bind(fd.get(), a->ai_addr, a->ai_addrlen) != 0 || ::listen(fd.get(), 128) != 0) {
        why = std::strerror(errno);
        continue;
      }
      sockaddr_storage bound{};
      socklen_t len = sizeof bound;
      ::getsockname(fd.get(), reinterpret_cast<sockaddr*>(&bound), &len);
      port = ntohs(bound.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6&>(bound).sin6_port
                                                : reinterpret_cast<sockaddr_in&>(bound).sin_port);
      listener = std::move(fd);
      break;
    }
    ::freeaddrinfo(found);
    if (listener.get() < 0) throw std::runtime_error("sealed tunnel: cannot listen on " + where + ": " + why);
  }

  // Runs `f` on a thread of its own, joined by the destructor (or reaped once done). False when
  // no thread is to be had. Call with `mutex` held.
  bool spawn_locked(std::function<void()> f) {
    workers.remove_if([](worker& w) {
      if (!w.done) return false;
      w.thread.join();
      return true;
    });
    worker& w = workers.emplace_back();
    try {
      w.thread = std::thread([&w, f = std::move(f)] {
        try {
          f();
        } catch (...) { // only bad_alloc and the like: the connection closes
        }
        w.done = true;
      });
    } catch (const std::system_error&) {
      workers.pop_back();
      return false;
    }
    return true;
  }

  // Accepts on the listener and runs `handle` on a thread of its own for each connection (which
  // it owns) within the budgets; the others are closed at once.
  void start(std::function<void(unique_fd, std::function<void()>)> handle) {
    handler = std::move(handle);
    acceptor = std::thread([this] {
      for (;;) {
        pollfd p[2] = {{listener.get(), POLLIN, 0}, {stop_r.get(), POLLIN, 0}};
        if (::poll(p, 2, -1) < 0 && errno != EINTR) return;
        if (p[1].revents) return;
        sockaddr_in peer{};
        socklen_t len = sizeof peer;
        unique_fd fd(::accept4(listener.get(), reinterpret_cast<sockaddr*>(&peer), &len, SOCK_CLOEXEC | SOCK_NONBLOCK));
        if (fd.get() < 0) { // EAGAIN, ECONNABORTED; out of fds: retry in 50 ms rather than spin
          if (errno == EMFILE || errno == ENFILE) ::poll(&p[1], 1, 50);
          continue;
        }
        char text[INET_ADDRSTRLEN] = "?";
        ::inet_ntop(AF_INET, &peer.sin_addr, text, sizeof text);
        std::string source = text;
        if (limits.admit && !limits.admit(source)) {
          ++turned_away;
          continue;
        }
        set_nodelay(fd.get());
        std::lock_guard lock(mutex);
        std::size_t open = 0;
        for (const worker& w : workers) open += !w.done;
        // A cluster has at most 64 agents: beyond the budgets it is a flood, closed at once
        // rather than given a thread.
        if (open >= tunnel_server::max_connections || handshaking_total >= tunnel_server::max_handshaking ||
            handshaking[source] >= tunnel_server::max_handshaking_per_source) {
          ++turned_away;
          continue;
        }
        ++handshaking[source];
        ++handshaking_total;
        auto over = std::make_shared<std::once_flag>();
        const auto handshake_over = [this, source, over] {
          std::call_once(*over, [&] {
            std::lock_guard lock(mutex);
            if (--handshaking[source] == 0) handshaking.erase(source);
            --handshaking_total;
          });
        };
        auto conn = std::make_shared<unique_fd>(std::move(fd));
        if (!spawn_locked([this, conn, handshake_over] {
              handler(std::move(*conn), handshake_over);
              handshake_over();
            })) {
          ++turned_away; // no thread to be had: keep serving the others
          if (--handshaking[source] == 0) handshaking.erase(source);
          --handshaking_total;
        }
      }
    });
  }

  ~tunnel_core() {
    const char byte = 1;
    [[maybe_unused]] auto n = ::write(stop_w.get(), &byte, 1);
    if (acceptor.joinable()) acceptor.join(); // before the workers: it adds to them
    for (worker& w : workers) w.thread.join();
  }

  void count(drop_reason r) { ++drops[static_cast<std::size_t>(r)]; }
  void count(std::optional<drop_reason> r) {
    if (r) count(*r);
  }
  bool stopping() const {
    pollfd p{stop_r.get(), POLLIN, 0};
    return ::poll(&p, 1, 0) == 1;
  }
  void set_error(std::string e) {
    std::lock_guard lock(mutex);
    last_error = std::move(e);
  }
  // A handshake's round trip (ms), for the record.
  void measured(double rtt_ms) {
    const auto us = static_cast<std::uint64_t>(std::max(0.0, rtt_ms) * 1e3);
    for (auto old = rtt_us_max.load(); us > old && !rtt_us_max.compare_exchange_weak(old, us);) {}
  }

  tunnel_counters snapshot() const {
    tunnel_counters c;
    c.accepted = accepted;
    c.refused = refused;
    c.broken = broken;
    c.turned_away = turned_away;
    c.oversized = oversized;
    c.silenced = silenced;
    c.keepalives_in = keepalives_in;
    c.keepalives_out = keepalives_out;
    c.rtt_ms_max = double(rtt_us_max.load()) * 1e-3;
    const auto d = [&](drop_reason r) { return drops[static_cast<std::size_t>(r)].load(); };
    c.drops.truncated = d(drop_reason::truncated);
    c.drops.bad_version = d(drop_reason::bad_version);
    c.drops.unknown_key = d(drop_reason::unknown_key);
    c.drops.forged_or_tampered = d(drop_reason::forged_or_tampered);
    c.drops.replayed = d(drop_reason::replayed);
    c.drops.stale_incarnation = d(drop_reason::stale_incarnation);
    c.bytes_plain_in = plain_in;
    c.bytes_plain_out = plain_out;
    c.bytes_sealed_in = sealed_in;
    c.bytes_sealed_out = sealed_out;
    return c;
  }

  // ---- blocking-style I/O on non-blocking sockets, for the handshake: every wait also ends
  // when stopping or at `deadline`.

  io wait(int fd, short events, clk::time_point deadline) const {
    for (;;) {
      pollfd p[2] = {{fd, events, 0}, {stop_r.get(), POLLIN, 0}};
      const int r = ::poll(p, 2, poll_ms(deadline));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) return io::error;
      if (p[1].revents) return io::stopped;
      if (r == 0) return io::timeout;
      return io::ok; // POLLERR/POLLHUP too: the next recv/send says what happened
    }
  }

  // `got` counts the bytes read even when it fails (to tell a frame cut short from none).
  io read_exact(int fd, std::uint8_t* out, std::size_t n, clk::time_point deadline, std::size_t& got) {
    got = 0;
    while (got < n) {
      const ssize_t r = ::recv(fd, out + got, n - got, 0);
      if (r > 0) {
        got += static_cast<std::size_t>(r);
        sealed_in += static_cast<std::uint64_t>(r);
      } else if (r == 0) {
        return io::eof;
      } else if (!transient(errno)) {
        return io::error;
      } else if (const io w = wait(fd, POLLIN, deadline); w != io::ok) {
        return w;
      }
    }
    return io::ok;
  }

  io write_all(int fd, std::span<const std::uint8_t> b, clk::time_point deadline) {
    std::size_t sent = 0;
    while (sent < b.size()) {
      const ssize_t r = ::send(fd, b.data() + sent, b.size() - sent, MSG_NOSIGNAL);
      if (r >= 0) {
        sent += static_cast<std::size_t>(r);
        sealed_out += static_cast<std::uint64_t>(r);
      } else if (!transient(errno)) {
        return io::error;
      } else if (const io w = wait(fd, POLLOUT, deadline); w != io::ok) {
        return w;
      }
    }
    return io::ok;
  }

  struct frame_in {
    io status = io::ok;
    bytes body;
    std::optional<drop_reason> reason; // why it is no frame: too long, or cut short
  };

  // One frame of at most `max` sealed bytes.
  frame_in read_frame(int fd, std::size_t max, clk::time_point deadline) {
    frame_in f;
    std::array<std::uint8_t, tw::length_bytes> len{};
    std::size_t got = 0;
    f.status = read_exact(fd, len.data(), len.size(), deadline, got);
    if (f.status != io::ok) {
      if (got > 0) f.reason = drop_reason::truncated;
      return f;
    }
    const std::uint32_t n = get_u32(len.data());
    if (n > max) {
      f.status = io::error;
      f.reason = drop_reason::forged_or_tampered;
      return f;
    }
    f.body.resize(n);
    f.status = read_exact(fd, f.body.data(), n, deadline, got);
    if (f.status != io::ok && f.status != io::stopped) f.reason = drop_reason::truncated;
    return f;
  }

  // Connects to host:port (non-blocking, until `deadline`); an invalid fd and `why` on failure.
  unique_fd connect_to(const std::string& host, std::uint16_t port_, clk::time_point deadline, std::string& why) {
    addrinfo hints{};
    hints.ai_family = AF_INET; // the overlay names nodes by IPv4 address: the same address here
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    const std::string service = std::to_string(port_);
    if (const int rc = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &found); rc != 0) {
      why = "cannot resolve " + host + ": " + ::gai_strerror(rc);
      return unique_fd();
    }
    why = "cannot connect to " + host_port(host, port_) + ": no address";
    unique_fd out;
    for (addrinfo* a = found; a && out.get() < 0; a = a->ai_next) {
      unique_fd fd(::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol));
      if (fd.get() < 0) continue;
      int err = 0;
      if (::connect(fd.get(), a->ai_addr, a->ai_addrlen) != 0) {
        err = errno;
        if (err == EINPROGRESS) {
          const io w = wait(fd.get(), POLLOUT, deadline);
          socklen_t len = sizeof err;
          if (w == io::ok) ::getsockopt(fd.get(), SOL_SOCKET, SO_ERROR, &err, &len);
          else err = w == io::timeout ? ETIMEDOUT : ECANCELED;
        }
      }
      if (err != 0) {
        why = "cannot connect to " + host_port(host, port_) + ": " + std::strerror(err);
        continue;
      }
      set_nodelay(fd.get());
      out = std::move(fd);
    }
    ::freeaddrinfo(found);
    return out;
  }

  // ---- the data phase

  // Pipes plain <-> net until either closes, a frame fails, or stopping. Returns the reason when
  // a frame broke the connection (counted), nullopt otherwise.
  // With limits.max_basp_payload, an oversized BASP header either way counts `oversized` and
  // `broken`, sets last_error (`peer_name` says where the stream came from) and returns nullopt.
  // `rtt_ms`: the handshake's round trip, for the silence bound (tunnel_limits::keepalive_ms).
  std::optional<drop_reason> pipe(int plain, int net, sealer& seal, opener& open, const opened& peer,
                                  const std::string& peer_name, double rtt_ms) {
    struct outbuf {
      bytes b;
      std::size_t at = 0; // b[at..] is still to be sent
      std::size_t pending() const { return b.size() - at; }
      void add(std::span<const std::uint8_t> more) {
        b.erase(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(at));
        at = 0;
        b.insert(b.end(), more.begin(), more.end());
      }
      bool flush(int fd, std::atomic<std::uint64_t>& counter) { // false when fd failed
        while (pending() > 0) {
          const ssize_t r = ::send(fd, b.data() + at, pending(), MSG_NOSIGNAL);
          if (r < 0) return transient(errno);
          at += static_cast<std::size_t>(r);
          counter += static_cast<std::uint64_t>(r);
        }
        return true;
      }
    } to_net, to_plain;
    bytes from_net; // the start of a frame not yet complete
    bytes chunk(tw::max_chunk);
    std::uint64_t expected = 1; // next sequence number from the peer
    basp_meter from_plain(limits.max_basp_payload), from_peer(limits.max_basp_payload);
    std::optional<std::uint32_t> too_big; // a BASP header's payload length beyond the bound
    const auto refuse_oversized = [&](const std::string& from) {
      ++oversized;
      ++broken;
      set_error(oversized_text(*too_big, limits.max_basp_payload, from.c_str()));
      return std::nullopt;
    };
    int closed = -1;            // plain or net once it closed: then only the other's queue is flushed
    clk::time_point linger_until = clk::time_point::max();

    const auto broke = [&](drop_reason r) {
      ++broken;
      count(r);
      return r;
    };
    // Opens every complete frame in from_net into to_plain.
    const auto take_frames = [&]() -> std::optional<drop_reason> {
      std::size_t at = 0;
      while (from_net.size() - at >= tw::length_bytes) {
        const std::uint32_t n = get_u32(from_net.data() + at);
        if (n > max_frame) return drop_reason::forged_or_tampered;
        if (from_net.size() - at - tw::length_bytes < n) break;
        const auto m = open.open({from_net.data() + at + tw::length_bytes, n});
        if (!m) return open.last_drop();
        if (m->sender != peer.sender || m->incarnation != peer.incarnation || m->sequence != expected)
          return drop_reason::replayed; // genuine, but from another connection or out of order
        ++expected;
        if (m->plaintext.empty()) ++keepalives_in;
        if ((too_big = from_peer.oversized(m->plaintext))) return std::nullopt; // not forwarded
        to_plain.add(m->plaintext);
        at += tw::length_bytes + n;
      }
      from_net.erase(from_net.begin(), from_net.begin() + static_cast<std::ptrdiff_t>(at));
      return std::nullopt;
    };
    const auto close_side = [&](int fd) {
      closed = fd;
      linger_until = clk::now() + linger_timeout;
    };

    // Liveness: last_sent is when a frame was last queued for the peer, last_heard when bytes
    // last came from it (or when this side last stopped reading for its own backlog).
    const bool live = limits.keepalive_ms > 0;
    const auto keepalive = std::chrono::milliseconds(limits.keepalive_ms);
    const auto silence = std::chrono::milliseconds(silence_for(limits, rtt_ms));
    auto last_sent = clk::now(), last_heard = last_sent;
    const auto send_frame = [&](std::span<const std::uint8_t> plaintext) {
      to_net.add(frame_of(seal, plaintext));
      last_sent = clk::now();
    };

    for (;;) {
      if (closed >= 0 && (closed == plain ? to_net : to_plain).pending() == 0) return std::nullopt;
      pollfd p[3] = {{closed == plain ? -1 : plain, 0, 0}, {closed == net ? -1 : net, 0, 0}, {stop_r.get(), POLLIN, 0}};
      if (closed < 0 && to_net.pending() < high_water) p[0].events |= POLLIN;
      const bool reading_net = closed < 0 && to_plain.pending() < high_water;
      if (reading_net) p[1].events |= POLLIN;
      if (to_plain.pending() > 0) p[0].events |= POLLOUT;
      if (to_net.pending() > 0) p[1].events |= POLLOUT;
      // A keepalive is due only with nothing queued (a full send buffer is not idleness, and a
      // deadline in the past would make this a busy loop).
      auto wake = linger_until;
      if (live && closed < 0) {
        wake = std::min(wake, last_heard + silence);
        if (to_net.pending() == 0) wake = std::min(wake, last_sent + keepalive);
      }
      const auto polled_at = clk::now();
      const int r = ::poll(p, 3, poll_ms(wake));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0 || p[2].revents) return std::nullopt; // error, or stopping
      const auto now = clk::now();
      if (now >= linger_until) return std::nullopt;
      if (!reading_net) last_heard = now; // our own backlog: the peer's frames wait in the kernel
      // Woken far past the deadline: this host is starved of CPU, and a silence measured across
      // it says nothing about the peer (its frames may be waiting unread, or it as starved).
      if (live && wake != clk::time_point::max() && wake > polled_at && now - wake > starved_after) last_heard = now;

      constexpr short readable = POLLIN | POLLHUP | POLLERR;
      if (closed < 0 && (p[0].revents & readable)) {
        const ssize_t n = ::recv(plain, chunk.data(), chunk.size(), 0);
        if (n > 0) {
          plain_in += static_cast<std::uint64_t>(n);
          if ((too_big = from_plain.oversized({chunk.data(), static_cast<std::size_t>(n)})))
            return refuse_oversized("this process");
          send_frame({chunk.data(), static_cast<std::size_t>(n)});
        } else if (n == 0 || !transient(errno)) {
          close_side(plain);
        }
      }
      if (closed < 0 && (p[1].revents & readable)) {
        const std::size_t old = from_net.size();
        from_net.resize(old + tw::length_bytes + max_frame);
        const ssize_t n = ::recv(net, from_net.data() + old, from_net.size() - old, 0);
        from_net.resize(old + static_cast<std::size_t>(std::max<ssize_t>(n, 0)));
        if (n > 0) {
          sealed_in += static_cast<std::uint64_t>(n);
          last_heard = clk::now();
          if (const auto bad = take_frames()) return broke(*bad);
          if (too_big) return refuse_oversized(peer_name);
        } else if (n == 0 || !transient(errno)) {
          if (!from_net.empty()) return broke(drop_reason::truncated);
          close_side(net);
        }
      }
      if (live && closed < 0) {
        const auto at = clk::now();
        if (at - last_heard >= silence) {
          ++silenced;
          set_error(peer_name + " sent nothing for " + std::to_string(silence.count()) +
                    " ms (frozen, or cut off): connection closed");
          return std::nullopt;
        }
        if (to_net.pending() == 0 && at - last_sent >= keepalive) {
          send_frame({});
          ++keepalives_out;
        }
      }
      // Sent at once, not on the next poll: each chunk leaves as soon as it was read.
      if (closed != net && !to_net.flush(net, sealed_out)) return std::nullopt;
      if (closed != plain && !to_plain.flush(plain, plain_out)) return std::nullopt;
    }
  }
};

} // namespace detail

using detail::tunnel_core;

namespace {

// The server's side of one network connection: handshake, then a pipe to the socket `inner`
// gives. `handshake_over` frees the connection's place in the handshake budget.
void serve(tunnel_core& c, unique_fd net, const std::string& source, const std::function<socket_fd()>& inner,
           const std::function<void()>& handshake_over) {
  const auto deadline = clk::now() + handshake_timeout_server;
  const auto refuse = [&](std::optional<drop_reason> r) {
    ++c.refused;
    c.count(r);
  };
  std::array<std::uint8_t, tw::challenge_bytes> cs{};
  randombytes_buf(cs.data(), cs.size());
  if (const io w = c.write_all(net.get(), concat({as_bytes(tw::magic), cs}), deadline); w != io::ok) {
    if (w != io::stopped) refuse(std::nullopt);
    return;
  }

  const auto hello_sent = clk::now();
  const auto f = c.read_frame(net.get(), client_plain + wire::min_bytes, deadline);
  const double rtt_ms = std::chrono::duration<double, std::milli>(clk::now() - hello_sent).count();
  if (f.status != io::ok) {
    if (f.status != io::stopped) refuse(f.reason);
    return;
  }
  opener open(c.keys);
  const auto m = open.open(f.body);
  if (!m) return refuse(open.last_drop());
  const auto& p = m->plaintext;
  if (p.size() != client_plain || m->sequence != 0 || !std::equal(client_tag.begin(), client_tag.end(), p.begin()) ||
      !std::equal(cs.begin(), cs.end(), p.begin() + static_cast<std::ptrdiff_t>(client_tag.size())))
    return refuse(drop_reason::replayed); // genuine, but not for this connection (another challenge)

  // Sealed with the key that sealed the client's frame, maybe an accepted older one: a client not
  // yet given the new primary keeps connecting during a rotation.
  sealer seal(*c.keys.find(m->key), random_u64(), random_u64());
  const bytes answer = concat({as_bytes(server_tag), std::span(p).last(tw::challenge_bytes)}); // + Cc
  if (const io w = c.write_all(net.get(), frame_of(seal, answer), deadline); w != io::ok) {
    if (w != io::stopped) refuse(std::nullopt);
    return;
  }
  ++c.accepted;
  c.measured(rtt_ms);
  handshake_over();

  unique_fd plain;
  try {
    plain = inner();
  } catch (const std::exception& e) {
    c.set_error(std::string("no inner connection for ") + source + ": " + e.what());
  }
  if (!plain.valid()) return; // closing net tells the client
  c.pipe(plain.get(), net.get(), seal, open, *m, source, rtt_ms);
}

// The client's side of one connection: connect and handshake. An invalid fd (last_error set)
// on failure.
struct opened_connection {
  unique_fd net;
  std::optional<sealer> seal;
  std::optional<opener> open;
  std::optional<opened> peer;
  double rtt_ms = 0.0; // client frame sent -> server frame in
};

opened_connection connect_out(tunnel_core& c, const std::string& host, std::uint16_t port) {
  const std::string where = host_port(host, port);
  const auto deadline = clk::now() + handshake_timeout_client;
  opened_connection out;
  std::string why;
  unique_fd net = c.connect_to(host, port, deadline, why);
  if (net.get() < 0) {
    if (!c.stopping()) c.set_error(why);
    return out;
  }
  const auto refuse = [&](std::optional<drop_reason> r, std::string e) {
    ++c.refused;
    c.count(r);
    c.set_error(where + " " + e);
    return opened_connection{};
  };
  const auto lost = [&](io w, const char* during) {
    if (w == io::stopped) return opened_connection{};
    return refuse(std::nullopt, w == io::timeout ? std::string("did not complete the handshake in time (") + during + ")"
                                                 : std::string("closed the connection during the handshake (") + during + ")");
  };

  bytes hello(tw::hello_bytes);
  std::size_t got = 0;
  if (const io w = c.read_exact(net.get(), hello.data(), hello.size(), deadline, got); w != io::ok)
    return lost(w, "before its hello: not an ecove tunnel, or it turned this address away?");
  if (!std::equal(tw::magic.begin(), tw::magic.end(), hello.begin()))
    return refuse(std::nullopt, "is not an ecove tunnel (its hello has no \"ECVTUN01\")");

  std::array<std::uint8_t, tw::challenge_bytes> cc{};
  randombytes_buf(cc.data(), cc.size());
  const bytes mine = concat({as_bytes(client_tag), std::span(hello).last(tw::challenge_bytes), cc}); // + Cs + Cc
  out.seal.emplace(c.keys, random_u64(), random_u64());
  const auto sent = clk::now();
  if (const io w = c.write_all(net.get(), frame_of(*out.seal, mine), deadline); w != io::ok)
    return lost(w, "wrong cluster key?");
  const auto f = c.read_frame(net.get(), server_plain + wire::min_bytes, deadline);
  if (f.status != io::ok) {
    if (f.reason && f.status != io::stopped) c.count(f.reason);
    return lost(f.status, "wrong cluster key?");
  }
  out.open.emplace(c.keys);
  auto m = out.open->open(f.body);
  if (!m)
    return refuse(out.open->last_drop(), std::string("answered the handshake with a frame that does not open (") +
                                             to_string(*out.open->last_drop()) + "): wrong cluster key?");
  const auto& p = m->plaintext;
  if (p.size() != server_plain || m->sequence != 0 || !std::equal(server_tag.begin(), server_tag.end(), p.begin()) ||
      !std::equal(cc.begin(), cc.end(), p.begin() + static_cast<std::ptrdiff_t>(server_tag.size())))
    return refuse(drop_reason::replayed, "answered the handshake with another connection's frame (replayed?)");
  ++c.accepted;
  out.rtt_ms = std::chrono::duration<double, std::milli>(clk::now() - sent).count();
  c.measured(out.rtt_ms);
  out.peer = std::move(*m);
  out.net = std::move(net);
  return out;
}

} // namespace

// ---- tunnel_server / tunnel_client

unsigned silence_for(const tunnel_limits& l, double rtt_ms) {
  constexpr double min_rto_ms = 200.0; // Linux's least TCP retransmission timeout
  const double bound = 2.0 * l.keepalive_ms + 4.0 * std::max(0.0, rtt_ms) + min_rto_ms;
  return std::max(l.min_silence_ms, static_cast<unsigned>(std::min(bound, 600'000.0)));
}

tunnel_server::tunnel_server(const keyring& keys, std::uint64_t self_id, std::string host, std::uint16_t port,
                             std::function<socket_fd()> inner, tunnel_limits limits)
    : core_(std::make_unique<tunnel_core>(keys, self_id, std::move(limits))) {
  core_->listen_on(host, port);
  core_->start([c = core_.get(), inner = std::move(inner)](unique_fd fd, std::function<void()> handshake_over) {
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    char text[INET_ADDRSTRLEN] = "?";
    if (::getpeername(fd.get(), reinterpret_cast<sockaddr*>(&peer), &len) == 0)
      ::inet_ntop(AF_INET, &peer.sin_addr, text, sizeof text);
    std::string source(text);
    source.push_back(':');
    source += std::to_string(ntohs(peer.sin_port));
    serve(*c, std::move(fd), source, inner, handshake_over);
  });
}

tunnel_server::tunnel_server(const keyring& keys, std::uint64_t self_id, std::string host, std::uint16_t port,
                             std::uint16_t inner_port, tunnel_limits limits)
    : tunnel_server(keys, self_id, std::move(host), port, std::function<socket_fd()>([this, inner_port] {
                      std::string why;
                      socket_fd fd = core_->connect_to("127.0.0.1", inner_port, clk::now() + handshake_timeout_client, why);
                      if (!fd.valid()) core_->set_error(why);
                      return fd;
                    }),
                    std::move(limits)) {}

tunnel_server::~tunnel_server() = default;
std::uint16_t tunnel_server::port() const { return core_->port; }
tunnel_counters tunnel_server::counters() const { return core_->snapshot(); }
std::size_t tunnel_server::open_connections() const {
  std::lock_guard lock(core_->mutex);
  std::size_t n = 0;
  for (const auto& w : core_->workers) n += !w.done;
  return n;
}
std::string tunnel_server::last_error() const {
  std::lock_guard lock(core_->mutex);
  return core_->last_error;
}

tunnel_client::tunnel_client(const keyring& keys, std::uint64_t self_id, std::string remote_host,
                             std::uint16_t remote_port, tunnel_limits limits)
    : core_(std::make_unique<tunnel_core>(keys, self_id, std::move(limits))), host_(std::move(remote_host)),
      port_(remote_port) {}

tunnel_client::~tunnel_client() = default;

socket_fd tunnel_client::open() {
  auto conn = std::make_shared<opened_connection>(connect_out(*core_, host_, port_));
  if (!conn->net.valid()) return socket_fd();
  auto [ours, theirs] = loopback_pair();
  auto plain = std::make_shared<unique_fd>(std::move(ours));
  std::lock_guard lock(core_->mutex);
  const bool started = core_->spawn_locked([c = core_.get(), conn, plain, where = host_port(host_, port_)] {
    if (const auto bad = c->pipe(plain->get(), conn->net.get(), *conn->seal, *conn->open, *conn->peer, where, conn->rtt_ms))
      c->set_error(where + ": a frame failed to open (" + to_string(*bad) + "), connection closed");
  });
  if (!started) {
    core_->last_error = "no thread to be had for the tunnel to " + host_port(host_, port_);
    return socket_fd();
  }
  return std::move(theirs);
}

tunnel_counters tunnel_client::counters() const { return core_->snapshot(); }

tunnel_counters& tunnel_counters::operator+=(const tunnel_counters& o) {
  accepted += o.accepted, refused += o.refused, broken += o.broken, turned_away += o.turned_away;
  oversized += o.oversized, silenced += o.silenced, keepalives_in += o.keepalives_in, keepalives_out += o.keepalives_out;
  rtt_ms_max = std::max(rtt_ms_max, o.rtt_ms_max);
  drops += o.drops;
  bytes_plain_in += o.bytes_plain_in, bytes_plain_out += o.bytes_plain_out;
  bytes_sealed_in += o.bytes_sealed_in, bytes_sealed_out += o.bytes_sealed_out;
  return *this;
}
std::size_t tunnel_client::open_connections() const {
  std::lock_guard lock(core_->mutex);
  std::size_t n = 0;
  for (const auto& w : core_->workers) n += !w.done;
  return n;
}

std::string tunnel_client::last_error() const {
  std::lock_guard lock(core_->mutex);
  return core_->last_error;
}

} // namespace ecove::security
