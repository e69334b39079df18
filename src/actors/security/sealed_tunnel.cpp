#include "actors/security/sealed_tunnel.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <functional>
#include <initializer_list>
#include <list>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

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

void put_u32(std::uint8_t* at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) at[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

std::uint32_t get_u32(const std::uint8_t* at) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= std::uint32_t{at[i]} << (8 * i);
  return v;
}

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

class unique_fd {
public:
  explicit unique_fd(int fd = -1) : fd_(fd) {}
  unique_fd(unique_fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  unique_fd& operator=(unique_fd&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  ~unique_fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }

private:
  int fd_;
};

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

} // namespace

namespace detail {

// What a tunnel_server and a tunnel_client share: the listener, its acceptor thread, one thread
// per accepted connection, the stop pipe and the counters.
struct tunnel_core {
  const keyring& keys;
  std::uint64_t self_id; // not on the wire (ids there are random per connection)
  unique_fd listener, stop_r, stop_w; // stop_r turns readable (and stays so) when stopping
  std::uint16_t port = 0;

  std::atomic<std::uint64_t> accepted{0}, refused{0}, broken{0}, plain_in{0}, plain_out{0}, sealed_in{0},
      sealed_out{0};
  std::array<std::atomic<std::uint64_t>, 6> drops{}; // indexed by drop_reason

  mutable std::mutex mutex; // guards last_error and workers
  std::string last_error;
  struct worker {
    std::thread thread;
    std::atomic<bool> done{false};
  };
  std::list<worker> workers;
  static constexpr std::size_t max_connections = 256; ///< open or in handshake, per listener
  std::function<void(unique_fd)> handler; // runs on a worker thread per accepted connection
  std::thread acceptor;

  tunnel_core(const keyring& k, std::uint64_t id) : keys(k), self_id(id) {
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

  // Runs `handle` on a thread of its own for each accepted connection (which it owns).
  void start(std::function<void(unique_fd)> handle) {
    handler = std::move(handle);
    acceptor = std::thread([this] {
      for (;;) {
        pollfd p[2] = {{listener.get(), POLLIN, 0}, {stop_r.get(), POLLIN, 0}};
        if (::poll(p, 2, -1) < 0 && errno != EINTR) return;
        if (p[1].revents) return;
        unique_fd fd(::accept4(listener.get(), nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK));
        if (fd.get() < 0) { // EAGAIN, ECONNABORTED; out of fds: retry in 50 ms rather than spin
          if (errno == EMFILE || errno == ENFILE) ::poll(&p[1], 1, 50);
          continue;
        }
        set_nodelay(fd.get());
        std::lock_guard lock(mutex);
        workers.remove_if([](worker& w) {
          if (!w.done) return false;
          w.thread.join();
          return true;
        });
        // A cluster has at most 64 agents: more connections than this are a flood, refused
        // (closed at once) rather than given a thread each.
        if (workers.size() >= max_connections) {
          ++refused;
          continue;
        }
        worker& w = workers.emplace_back();
        try {
          w.thread = std::thread([this, &w, fd = std::move(fd)]() mutable {
            try {
              handler(std::move(fd));
            } catch (...) { // only bad_alloc and the like: the connection closes
            }
            w.done = true;
          });
        } catch (const std::system_error&) { // no thread to be had: refuse this one, keep serving
          workers.pop_back();
          ++refused;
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

  tunnel_counters snapshot() const {
    tunnel_counters c;
    c.accepted = accepted;
    c.refused = refused;
    c.broken = broken;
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
  std::optional<drop_reason> pipe(int plain, int net, sealer& seal, opener& open, const opened& peer) {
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

    for (;;) {
      if (closed >= 0 && (closed == plain ? to_net : to_plain).pending() == 0) return std::nullopt;
      pollfd p[3] = {{closed == plain ? -1 : plain, 0, 0}, {closed == net ? -1 : net, 0, 0}, {stop_r.get(), POLLIN, 0}};
      if (closed < 0 && to_net.pending() < high_water) p[0].events |= POLLIN;
      if (closed < 0 && to_plain.pending() < high_water) p[1].events |= POLLIN;
      if (to_plain.pending() > 0) p[0].events |= POLLOUT;
      if (to_net.pending() > 0) p[1].events |= POLLOUT;
      const int r = ::poll(p, 3, poll_ms(linger_until));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0 || p[2].revents) return std::nullopt; // error, linger timed out, or stopping

      constexpr short readable = POLLIN | POLLHUP | POLLERR;
      if (closed < 0 && (p[0].revents & readable)) {
        const ssize_t n = ::recv(plain, chunk.data(), chunk.size(), 0);
        if (n > 0) {
          plain_in += static_cast<std::uint64_t>(n);
          to_net.add(frame_of(seal, {chunk.data(), static_cast<std::size_t>(n)}));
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
          if (const auto bad = take_frames()) return broke(*bad);
        } else if (n == 0 || !transient(errno)) {
          if (!from_net.empty()) return broke(drop_reason::truncated);
          close_side(net);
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

// The server's side of one network connection: handshake, then a pipe to 127.0.0.1:inner_port.
void serve(tunnel_core& c, unique_fd net, std::uint16_t inner_port) {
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

  const auto f = c.read_frame(net.get(), client_plain + wire::min_bytes, deadline);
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

  std::string why;
  const unique_fd inner = c.connect_to("127.0.0.1", inner_port, clk::now() + handshake_timeout_client, why);
  if (inner.get() < 0) return; // closing net tells the client
  c.pipe(inner.get(), net.get(), seal, open, *m);
}

// The client's side of one local connection: connect, handshake, then a pipe.
void connect_out(tunnel_core& c, unique_fd local, const std::string& host, std::uint16_t port) {
  const std::string where = host_port(host, port);
  const auto deadline = clk::now() + handshake_timeout_client;
  std::string why;
  const unique_fd net = c.connect_to(host, port, deadline, why);
  if (net.get() < 0) {
    if (!c.stopping()) c.set_error(why);
    return;
  }
  const auto refuse = [&](std::optional<drop_reason> r, std::string e) {
    ++c.refused;
    c.count(r);
    c.set_error(where + " " + e);
  };
  const auto lost = [&](io w, const char* during) {
    if (w == io::stopped) return;
    refuse(std::nullopt, w == io::timeout ? std::string("did not complete the handshake in time (") + during + ")"
                                          : std::string("closed the connection during the handshake (") + during + ")");
  };

  bytes hello(tw::hello_bytes);
  std::size_t got = 0;
  if (const io w = c.read_exact(net.get(), hello.data(), hello.size(), deadline, got); w != io::ok)
    return lost(w, "before its hello: not an ecove tunnel?");
  if (!std::equal(tw::magic.begin(), tw::magic.end(), hello.begin()))
    return refuse(std::nullopt, "is not an ecove tunnel (its hello has no \"ECVTUN01\")");

  std::array<std::uint8_t, tw::challenge_bytes> cc{};
  randombytes_buf(cc.data(), cc.size());
  const bytes mine = concat({as_bytes(client_tag), std::span(hello).last(tw::challenge_bytes), cc}); // + Cs + Cc
  sealer seal(c.keys, random_u64(), random_u64());
  if (const io w = c.write_all(net.get(), frame_of(seal, mine), deadline); w != io::ok)
    return lost(w, "wrong cluster key?");
  const auto f = c.read_frame(net.get(), server_plain + wire::min_bytes, deadline);
  if (f.status != io::ok) {
    if (f.reason && f.status != io::stopped) c.count(f.reason);
    return lost(f.status, "wrong cluster key?");
  }
  opener open(c.keys);
  const auto m = open.open(f.body);
  if (!m)
    return refuse(open.last_drop(), std::string("answered the handshake with a frame that does not open (") +
                                        to_string(*open.last_drop()) + "): wrong cluster key?");
  const auto& p = m->plaintext;
  if (p.size() != server_plain || m->sequence != 0 || !std::equal(server_tag.begin(), server_tag.end(), p.begin()) ||
      !std::equal(cc.begin(), cc.end(), p.begin() + static_cast<std::ptrdiff_t>(server_tag.size())))
    return refuse(drop_reason::replayed, "answered the handshake with another connection's frame (replayed?)");
  ++c.accepted;

  if (const auto bad = c.pipe(local.get(), net.get(), seal, open, *m))
    c.set_error(where + ": a frame failed to open (" + to_string(*bad) + "), connection closed");
}

} // namespace

// ---- tunnel_server / tunnel_client

tunnel_server::tunnel_server(const keyring& keys, std::uint64_t self_id, std::string host, std::uint16_t port,
                             std::uint16_t inner_port)
    : core_(std::make_unique<tunnel_core>(keys, self_id)) {
  core_->listen_on(host, port);
  core_->start([c = core_.get(), inner_port](unique_fd fd) { serve(*c, std::move(fd), inner_port); });
}

tunnel_server::~tunnel_server() = default;
std::uint16_t tunnel_server::port() const { return core_->port; }
tunnel_counters tunnel_server::counters() const { return core_->snapshot(); }
std::size_t tunnel_server::open_connections() const {
  std::lock_guard lock(core_->mutex);
  std::size_t n = 0;
  for (const auto& w : core_->workers) n += !w.done;
  return n;
}

tunnel_client::tunnel_client(const keyring& keys, std::uint64_t self_id, std::string remote_host,
                             std::uint16_t remote_port)
    : core_(std::make_unique<tunnel_core>(keys, self_id)) {
  core_->listen_on("127.0.0.1", 0);
  core_->start([c = core_.get(), host = std::move(remote_host), remote_port](unique_fd fd) {
    connect_out(*c, std::move(fd), host, remote_port);
  });
}

tunnel_client::~tunnel_client() = default;
std::uint16_t tunnel_client::local_port() const { return core_->port; }
tunnel_counters tunnel_client::counters() const { return core_->snapshot(); }

std::string tunnel_client::last_error() const {
  std::lock_guard lock(core_->mutex);
  return core_->last_error;
}

} // namespace ecove::security
