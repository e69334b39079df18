#pragma once
/// A sealed TCP tunnel between cluster nodes, CAF-free: every byte between nodes goes through a
/// tunnel_client on one node and the tunnel_server of the other, authenticated and encrypted with
/// the cluster key (sealed_channel.hpp). Neither side listens locally: each end of a tunnel inside
/// a process is one socket of a loopback_pair() made by that process, handed to CAF's middleman as
/// a connection (runtime.cpp), so no other local process can reach CAF or a tunnel unsealed:
///
///   CAF (client end) == loopback pair == tunnel_client.open() ==sealed==> tunnel_server
///   (host:port) -> inner() == loopback pair == CAF (server end)
///
/// Protocol on each network connection (integers little-endian; "frame" = u32 length n followed
/// by an n-byte sealed message, sealed_channel.hpp's wire format):
///
///   1. server -> client, 40 bytes plaintext: magic "ECVTUN01" (8 bytes) + random challenge Cs
///      (32 bytes).
///   2. client -> server, one frame, plaintext "client" + Cs + Cc (70 bytes), Cc the client's own
///      random 32-byte challenge; sealed with the primary key, sequence 0, sender id and
///      incarnation random per connection.
///   3. server -> client, one frame, plaintext "server" + Cc (38 bytes), sequence 0, the server's
///      own random sender id and incarnation per connection. It is sealed with the key that
///      sealed the client's frame (the server's primary or an accepted older key, so a client not
///      yet given the new primary keeps connecting during a rotation), and so are the server's
///      data frames; the client seals with its primary throughout. The server sends nothing, and
///      opens nothing inside, until the client's frame has opened: a peer without the key
///      reaches nothing behind it. The server allows 2 s for steps 1-2, the client 5 s for the
///      connect and steps 1-3.
///   4. Data, both ways: frames whose plaintext is 1 .. max_chunk bytes of the piped stream, in
///      order, and keepalives: frames with an empty plaintext (nothing forwarded). Each side
///      accepts only frames from the sender id and incarnation of the peer's handshake frame,
///      with sequence numbers exactly 1, 2, 3, ...; anything else closes the connection pair.
///      A length field above max_chunk + wire::min_bytes counts as tampered.
///
/// The challenges make a recorded handshake useless on another connection (its Cs differs), the
/// exact sequence makes dropping, reordering, replaying or splicing frames of one connection
/// fatal, and the "client"/"server" prefixes keep a frame from being reflected back to its sender.
/// A close at a frame boundary is an ordinary close (anyone on the path can cut a connection);
/// an EOF inside a frame counts as truncated. An EOF or error on either side of a pipe closes the
/// other side too (no half-close), after forwarding what was already received (for up to 2 s).
///
/// Liveness (tunnel_limits::keepalive_ms): in the data phase each side sends a keepalive when it
/// has sent nothing for keepalive_ms, and closes the pair when nothing arrived for silence_ms
/// (silence_for: at least min_silence_ms, and more on a slow link: it follows the round trip the
/// handshake measured). Any frame counts, so a connection busy with a long transfer stays up, and
/// a handshake never times out on liveness (its own deadlines apply). Time spent unable to read
/// because this process is slow to take the bytes (the plain side's queue is full) does not count
/// as silence: the peer is not to blame for it. A frozen peer (SIGSTOP) or a silent partition
/// ends the pair after silence_ms; CAF then sees an ordinary connection loss.
///
/// Budgets (tunnel_server): connections not yet through the handshake are few and short-lived
/// (max_handshaking in all, max_handshaking_per_source from one address, 2 s each), so idle or
/// keyless connections cannot crowd out a node's rejoin; limits.admit can turn away addresses
/// that are no cluster member before any byte is sent. With limits.max_basp_payload set, the
/// piped streams are read as CAF BASP and a header announcing a larger payload closes the
/// connection before the header is forwarded: CAF 0.17 allocates (and zero-fills) a payload's
/// buffer when its header arrives.
///
/// Counting (tunnel_counters): a connection closed before its handshake completed counts
/// `refused`, an established one closed over a bad frame counts `broken`; either adds one drop
/// reason: the opener's, or for frames that open but do not belong (wrong challenge, prefix, size,
/// sender, incarnation or sequence: genuine messages where they do not belong) `replayed`; a
/// length field too large counts `forged_or_tampered`, a frame cut short by EOF or the handshake
/// timeout `truncated`; a handshake timeout before any byte of the frame counts no reason. A
/// connection closed at accept (not admitted, over a budget) counts `turned_away`; one closed over
/// an oversized BASP header counts `oversized` (and `broken`), with no drop reason: it opened.
///
/// Both classes hold a reference to the keyring, which must outlive them and not change while
/// they run (it is read from several threads; rotation is by rollout, docs/security.md).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>

#include "actors/security/sealed_channel.hpp"

namespace ecove::security {

namespace tunnel_wire {
inline constexpr std::string_view magic = "ECVTUN01";
inline constexpr std::size_t challenge_bytes = 32, hello_bytes = 8 + challenge_bytes, length_bytes = 4,
                             max_chunk = 64 * 1024; ///< plaintext bytes per data frame
} // namespace tunnel_wire

/// CAF 0.17's BASP framing, as the tunnel checks it: a 32-byte header, its bytes 4..7 the
/// payload length (big-endian, CAF's binary serializer), then the payload.
namespace basp_wire {
inline constexpr std::size_t header_bytes = 32, length_offset = 4;
} // namespace basp_wire

/// An owned file descriptor, closed on destruction.
class socket_fd {
public:
  socket_fd() = default;
  explicit socket_fd(int fd) : fd_(fd) {}
  socket_fd(socket_fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  socket_fd& operator=(socket_fd&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  ~socket_fd();
  int get() const { return fd_; }
  bool valid() const { return fd_ >= 0; }
  int release() { return std::exchange(fd_, -1); } ///< the caller closes it now

private:
  int fd_ = -1;
};

/// Two TCP sockets on 127.0.0.1 connected to each other, both this process's: the throwaway
/// listener takes only the connection whose address is the connector's (a local process racing
/// in is closed) and is closed before this returns. TCP, not a Unix socketpair: CAF 0.17 aborts
/// when asked the port of a non-IP socket. First: non-blocking (for a pipe), second: blocking.
/// Throws std::runtime_error when the system has no socket to give.
std::pair<socket_fd, socket_fd> loopback_pair();

struct tunnel_limits {
  /// Larger BASP payloads close the connection (see the top of this file); 0: the stream is
  /// not read as BASP (raw bytes).
  std::size_t max_basp_payload = 0;
  /// Server only: called on the acceptor thread with each new connection's IPv4 address
  /// ("10.77.0.3"); false closes it at once. Empty: every address.
  std::function<bool(const std::string&)> admit;
  /// Data phase: a keepalive after this long with nothing sent (ms); 0: no keepalives and no
  /// silence check.
  unsigned keepalive_ms = 0;
  /// The least silence (ms) that closes the pair; see silence_for.
  unsigned min_silence_ms = 0;
};

/// How long a peer may stay silent (ms) on a connection whose handshake took `rtt_ms`: two
/// keepalive intervals (one lost keepalive), four round trips and Linux's least retransmission
/// timeout (200 ms) for a segment lost on the way, and never less than min_silence_ms.
unsigned silence_for(const tunnel_limits& l, double rtt_ms);

/// A snapshot. Bytes: "plain" on the local side (CAF's sockets), "sealed" on the network side
/// (everything: hello, length fields, sealed messages); "in" read from a socket, "out" written.
struct tunnel_counters {
  std::uint64_t accepted = 0; ///< connections whose handshake passed
  std::uint64_t refused = 0;  ///< connections closed during the handshake
  std::uint64_t broken = 0;   ///< established connections closed over a frame that failed to open or belong
  std::uint64_t turned_away = 0; ///< closed at accept: not admitted, or over a budget
  std::uint64_t oversized = 0;   ///< closed over a BASP header beyond limits.max_basp_payload
  std::uint64_t silenced = 0;    ///< established connections closed because the peer fell silent
  std::uint64_t keepalives_in = 0, keepalives_out = 0;
  double rtt_ms_max = 0.0;       ///< the longest handshake round trip measured (ms)
  drop_counts drops;          ///< per reason, handshake and data frames
  std::uint64_t bytes_plain_in = 0, bytes_plain_out = 0, bytes_sealed_in = 0, bytes_sealed_out = 0;
  /// Sums every count; rtt_ms_max is the larger of the two.
  tunnel_counters& operator+=(const tunnel_counters& o);
};

namespace detail {
struct tunnel_core;
}

/// Public side of a node: listens on host:port (the node's configured address); every accepted
/// connection that passes the handshake is piped to the socket `inner` returns for it (an
/// invalid one closes the connection), called on that connection's thread. Throws
/// std::runtime_error naming host:port when it cannot bind. `self_id` is not sent: the
/// protocol uses random ids per connection.
class tunnel_server {
public:
  static constexpr std::size_t max_connections = 256;          ///< open or in handshake
  static constexpr std::size_t max_handshaking = 32;           ///< in handshake, from all addresses
  static constexpr std::size_t max_handshaking_per_source = 8; ///< in handshake, from one address

  tunnel_server(const keyring& keys, std::uint64_t self_id, std::string host, std::uint16_t port,
                std::function<socket_fd()> inner, tunnel_limits limits = {});
  /// Pipes each connection to a new TCP connection to 127.0.0.1:inner_port (tests, tools).
  tunnel_server(const keyring& keys, std::uint64_t self_id, std::string host, std::uint16_t port,
                std::uint16_t inner_port, tunnel_limits limits = {});
  ~tunnel_server(); ///< closes the listener and every connection, joins threads (~100 ms at most)
  tunnel_server(const tunnel_server&) = delete;
  tunnel_server& operator=(const tunnel_server&) = delete;

  /// The port listened on (`port`, or the one the system chose for port 0).
  std::uint16_t port() const;
  tunnel_counters counters() const;
  /// Connections in handshake or piping now.
  std::size_t open_connections() const;
  /// Why the latest connection was closed over its content (an oversized BASP header, the
  /// inner side not to be had); empty if none. Never contains key bytes.
  std::string last_error() const;

private:
  std::unique_ptr<detail::tunnel_core> core_;
};

/// Local side of the connections to one remote node. Each open() is one sealed connection to
/// remote_host:remote_port (resolved on each call).
class tunnel_client {
public:
  tunnel_client(const keyring& keys, std::uint64_t self_id, std::string remote_host, std::uint16_t remote_port,
                tunnel_limits limits = {});
  ~tunnel_client(); ///< closes every connection, joins threads (~100 ms at most)
  tunnel_client(const tunnel_client&) = delete;
  tunnel_client& operator=(const tunnel_client&) = delete;

  /// Connects and runs the handshake (at most 5 s, on the caller's thread), then pipes in the
  /// background: returns the plain end of that pipe, a blocking socket of a loopback_pair, or
  /// an invalid one with last_error() saying why.
  socket_fd open();
  tunnel_counters counters() const;
  /// Connections piping now (a closed one, by either side or for silence, no longer counts).
  std::size_t open_connections() const;
  /// Why the latest connection failed, e.g. "127.0.0.1:4700 closed the connection during the
  /// handshake (wrong cluster key?)"; empty if none failed. Never contains key bytes.
  std::string last_error() const;

private:
  std::unique_ptr<detail::tunnel_core> core_;
  std::string host_;
  std::uint16_t port_;
};

} // namespace ecove::security
