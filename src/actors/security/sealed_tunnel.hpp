#pragma once
/// A sealed TCP tunnel between cluster nodes, CAF-free: CAF's middleman listens and connects on
/// 127.0.0.1 only, and every byte between nodes goes through a tunnel_client on one node and the
/// tunnel_server of the other, authenticated and encrypted with the cluster key
/// (sealed_channel.hpp). Data flows both ways through one connection pair:
///
///   CAF remote_actor -> tunnel_client (127.0.0.1:local_port) ==sealed==> tunnel_server
///   (host:port) -> CAF middleman (127.0.0.1:inner_port)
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
///      connects to nothing inside, until the client's frame has opened: a peer without the key
///      reaches nothing behind it. The server allows 2 s for steps 1-2, the client 5 s for the
///      connect and steps 1-3.
///   4. Data, both ways: frames whose plaintext is 1 .. max_chunk bytes of the piped stream, in
///      order. Each side accepts only frames from the sender id and incarnation of the peer's
///      handshake frame, with sequence numbers exactly 1, 2, 3, ...; anything else closes the
///      connection pair. A length field above max_chunk + wire::min_bytes counts as tampered.
///
/// The challenges make a recorded handshake useless on another connection (its Cs differs), the
/// exact sequence makes dropping, reordering, replaying or splicing frames of one connection
/// fatal, and the "client"/"server" prefixes keep a frame from being reflected back to its sender.
/// A close at a frame boundary is an ordinary close (anyone on the path can cut a connection);
/// an EOF inside a frame counts as truncated. An EOF or error on either side of a pipe closes the
/// other side too (no half-close), after forwarding what was already received (for up to 2 s).
///
/// Counting (tunnel_counters): a connection closed before its handshake completed counts
/// `refused`, an established one closed over a bad frame counts `broken`; either adds one drop
/// reason: the opener's, or for frames that open but do not belong (wrong challenge, prefix, size,
/// sender, incarnation or sequence: genuine messages where they do not belong) `replayed`; a
/// length field too large counts `forged_or_tampered`, a frame cut short by EOF or the handshake
/// timeout `truncated`; a handshake timeout before any byte of the frame counts no reason.
///
/// Both classes hold a reference to the keyring, which must outlive them and not change while
/// they run (it is read from several threads; rotation is by rollout, docs/security.md).

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "actors/security/sealed_channel.hpp"

namespace ecove::security {

namespace tunnel_wire {
inline constexpr std::string_view magic = "ECVTUN01";
inline constexpr std::size_t challenge_bytes = 32, hello_bytes = 8 + challenge_bytes, length_bytes = 4,
                             max_chunk = 64 * 1024; ///< plaintext bytes per data frame
} // namespace tunnel_wire

/// A snapshot. Bytes: "plain" on the local side (CAF's sockets), "sealed" on the network side
/// (everything: hello, length fields, sealed messages); "in" read from a socket, "out" written.
struct tunnel_counters {
  std::uint64_t accepted = 0; ///< connections whose handshake passed
  std::uint64_t refused = 0;  ///< connections closed during the handshake
  std::uint64_t broken = 0;   ///< established connections closed over a frame that failed to open or belong
  drop_counts drops;          ///< per reason, handshake and data frames
  std::uint64_t bytes_plain_in = 0, bytes_plain_out = 0, bytes_sealed_in = 0, bytes_sealed_out = 0;
};

namespace detail {
struct tunnel_core;
}

/// Public side of a node: listens on host:port (the node's configured address); every accepted
/// connection that passes the handshake is piped to a new TCP connection to 127.0.0.1:inner_port
/// (where CAF's middleman listens). Throws std::runtime_error naming host:port when it cannot
/// bind. `self_id` is not sent: the protocol uses random ids per connection.
class tunnel_server {
public:
  tunnel_server(const keyring& keys, std::uint64_t self_id, std::string host, std::uint16_t port,
                std::uint16_t inner_port);
  ~tunnel_server(); ///< closes the listener and every connection, joins threads (~100 ms at most)
  tunnel_server(const tunnel_server&) = delete;
  tunnel_server& operator=(const tunnel_server&) = delete;

  /// The port listened on (`port`, or the one the system chose for port 0).
  std::uint16_t port() const;
  tunnel_counters counters() const;
  /// Connections in handshake or piping now (at most 256: more are refused at once).
  std::size_t open_connections() const;

private:
  std::unique_ptr<detail::tunnel_core> core_;
};

/// Local side of the connections to one remote node: listens on 127.0.0.1 (ephemeral port,
/// local_port()); each local connection accepted (from CAF's remote_actor) is piped, sealed, to
/// remote_host:remote_port (resolved on each connection).
class tunnel_client {
public:
  tunnel_client(const keyring& keys, std::uint64_t self_id, std::string remote_host, std::uint16_t remote_port);
  ~tunnel_client(); ///< closes the listener and every connection, joins threads (~100 ms at most)
  tunnel_client(const tunnel_client&) = delete;
  tunnel_client& operator=(const tunnel_client&) = delete;

  std::uint16_t local_port() const;
  tunnel_counters counters() const;
  /// Why the latest outgoing connection failed, e.g. "127.0.0.1:4700 closed the connection during
  /// the handshake (wrong cluster key?)"; empty if none failed. Never contains key bytes.
  std::string last_error() const;

private:
  std::unique_ptr<detail::tunnel_core> core_;
};

} // namespace ecove::security
