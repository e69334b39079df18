#pragma once
/// A member_list on the network: one UDP socket, one thread, every datagram sealed.
///
/// Node ids are IPv4 addresses: id = ip << 16 | port (48 bits used), so a member's address
/// follows from its id. Each datagram carries exactly one encoded message, sealed
/// (security::sealer) by the sending node with sender id = its id | boot_id << 48 (boot_id: 16
/// random bits per process, never 0) and the wall-clock ns of its construction as incarnation.
/// The opener keeps its replay state per sender id, so a restarted process is a new sender
/// whatever its wall clock says (issue 14: one restarted 30 s behind had every datagram dropped
/// as a stale incarnation and was declared dead); the former process's datagrams stay subject
/// to the former sender's replay window. A datagram is accepted only when it opens
/// (security::opener, which counts the drops), decodes, names the sealer's node (its low 48
/// bits) as message.from, came from the address of message.from, and names this node as
/// message.to (sealed, so a datagram recorded on its way to one member is refused by another).
/// Pings and acks carry steady-clock stamps (message::t1..t3): every ack answering one of this
/// node's pings gives a round trip, and clock_offset() says, per member, how far its steady
/// clock is from this node's (clock_offset.hpp).
/// A push-pull whose full state exceeds options::max_packet_bytes goes as several datagrams
/// (parts of one exchange, reassembled before the member_list sees them; an exchange not
/// complete within 10 s is dropped, and at most 16 are pending). Time for the member_list is
/// steady_clock milliseconds. docs/gossip.md, "On the network".

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "actors/gossip/clock_offset.hpp"
#include "actors/gossip/membership.hpp"
#include "actors/security/sealed_channel.hpp"

namespace ecove::gossip {

/// ipv4_host_order << 16 | port.
node_id address_id(std::uint32_t ipv4_host_order, std::uint16_t port);
/// A dotted IPv4 address ("localhost" is 127.0.0.1). Throws std::invalid_argument naming the text.
node_id address_id(const std::string& dotted_ipv4, std::uint16_t port);
/// "a.b.c.d:port".
std::string address_text(node_id id);

/// Metadata convention (gossiped as member_info::owner_set_version): the role in the top 8
/// bits, a version in the low 56.
namespace role {
inline constexpr std::uint8_t unknown = 0, data_server = 1, agent = 2, compositor = 3;
/// A standby data server (issue 16) until it takes over (then data_server, its term the version).
inline constexpr std::uint8_t standby = 4;
}
inline constexpr std::uint64_t version_mask = (std::uint64_t{1} << 56) - 1;
inline std::uint64_t pack_metadata(std::uint8_t role, std::uint64_t version) {
  return std::uint64_t{role} << 56 | (version & version_mask);
}
inline std::uint8_t role_of(std::uint64_t metadata) { return static_cast<std::uint8_t>(metadata >> 56); }
inline std::uint64_t version_of(std::uint64_t metadata) { return metadata & version_mask; }
/// The alive members in the data-server role, highest term (version) first, ties in the order
/// given: the first is the data server acting now (issue 16: a standby that took over).
inline std::vector<member_info> data_servers_by_term(const std::vector<member_info>& members) {
  std::vector<member_info> out;
  for (const auto& m : members)
    if (m.state == member_state::alive && role_of(m.owner_set_version) == role::data_server) out.push_back(m);
  std::stable_sort(out.begin(), out.end(),
                   [](const member_info& a, const member_info& b) { return version_of(a.owner_set_version) > version_of(b.owner_set_version); });
  return out;
}

/// A node's clocks, injectable for tests; empty functions mean the real ones.
struct node_clocks {
  /// Monotonic ns: member-list time (its ms) and the round trips' stamps. steady_clock
  /// (CLOCK_MONOTONIC, what actors::now_ns reads) when empty.
  std::function<std::int64_t()> steady;
  /// Wall-clock ns since the epoch: the first incarnation, a head start only (correctness does
  /// not rest on it). system_clock when empty.
  std::function<std::int64_t()> wall;
};

class udp_node {
public:
  /// Binds a UDP socket on host:port (port 0: an ephemeral one, which id() then names). `host`
  /// must be the address the others reach this node at (it becomes the id), so not 0.0.0.0.
  /// `keys` must outlive the node. Throws std::runtime_error naming host:port on failure.
  udp_node(const security::keyring& keys, std::string host, std::uint16_t port, options opt,
           std::uint64_t metadata, node_clocks clocks = {});
  udp_node(const udp_node&) = delete;
  udp_node& operator=(const udp_node&) = delete;
  /// Stops the thread (woken through an eventfd, so promptly) and closes the socket. No
  /// goodbye: to others this is a crash (call leave() first for a graceful exit).
  ~udp_node();

  /// Starts the thread. on_event runs on it for every member_list event (never about self); it
  /// must not throw and may call this node's thread-safe methods. Call once.
  void start(std::function<void(const event&)> on_event);

  /// Push-pull with the seed (member_list::join), retried every probe_interval until it answers.
  /// Thread-safe. A host name is resolved to its first IPv4 address; throws std::invalid_argument
  /// naming the host when it does not resolve.
  void join(const std::string& seed_host, std::uint16_t seed_port);
  /// Thread-safe; gossiped from the next tick on.
  void set_metadata(std::uint64_t metadata);
  /// Gossips "left", then blocks until it has gone out the retransmit limit's number of times
  /// (member_list::leave_spread), at most 25 gossip intervals. Thread-safe.
  void leave();

  /// Snapshot of the member list, self included. Thread-safe.
  std::vector<member_info> members() const;
  node_id id() const { return id_; }
  /// The 16 random bits that tell this process from others at the same address (never 0).
  std::uint16_t boot_id() const { return boot_id_; }
  /// Whether the seed has answered join() (false before join() too). Until then this member
  /// may not know its former self's incarnation, so its own is not settled. Thread-safe.
  bool joined() const;
  /// This node's own incarnation now. Thread-safe.
  std::uint32_t incarnation() const;
  /// `member`'s steady clock minus this node's, from round trips (offset 0, error 0 for self);
  /// nullopt before the first ack from it. Thread-safe.
  std::optional<clock_estimate> clock_offset(node_id member) const;
  /// This node's steady clock (the injected one in tests), ns.
  std::int64_t steady_ns() const { return steady_(); }

  struct counters {
    std::uint64_t packets_in = 0, packets_out = 0; ///< datagrams, whatever their content
    std::uint64_t bytes_in = 0, bytes_out = 0;     ///< UDP payload bytes (sealed size)
    std::uint64_t largest_out = 0;                 ///< the largest datagram sent, bytes (sealed)
    std::uint64_t undecodable = 0; ///< opened, but not one well-formed message
    std::string last_undecodable;  ///< why the latest undecodable one was refused (gossip::decode)
    std::uint64_t round_trips = 0; ///< acks that gave a clock sample
    std::uint64_t bad_stamps = 0;  ///< acks whose stamps were impossible (clock_offset.hpp)
    std::uint64_t spoofed = 0;     ///< opened and decoded, but from != sealer or source address
    std::uint64_t misdirected = 0; ///< genuine, but for another member (message.to)
    security::drop_counts drops;   ///< the opener's: not opened at all
  };
  counters stats() const;

  /// For tests only: while paused the thread neither reads nor sends nor ticks (like SIGSTOP);
  /// datagrams pile up in the socket buffer and are processed on resume, late.
  void pause(bool paused);

private:
  void run();
  /// Reads what is waiting (if `readable`), ticks when due, sends; returns the new events.
  std::vector<event> step(bool readable, std::vector<std::uint8_t>& buf);
  void handle_datagram(std::span<const std::uint8_t> bytes, std::uint32_t src_ip, std::uint16_t src_port,
                       std::int64_t arrived_ns, std::vector<outgoing>& out);
  time_ms now_ms() const { return steady_() / 1'000'000; }
  void send_all(const std::vector<outgoing>& out); // under mu_
  void wake();                                     // interrupts the thread's poll()

  struct bound {
    int fd;     ///< the UDP socket
    node_id id; ///< its address
  };
  static bound bind_udp(const std::string& host, std::uint16_t port); // throws, leaks nothing

  const options opt_;
  const std::function<std::int64_t()> steady_;
  const std::uint16_t boot_id_;
  const std::uint64_t incarnation_; ///< wall-clock ns at construction: the sealer's incarnation
  const bound sock_;
  const node_id id_;
  int wake_fd_ = -1; ///< eventfd: written to interrupt the thread's poll()

  mutable std::mutex mu_; // guards everything below
  member_list list_;
  security::sealer sealer_;
  security::opener opener_;
  counters counters_;
  clock_offsets offsets_;
  bool join_started_ = false;  ///< join() was called
  std::uint32_t exchange_ = 0; ///< the last split push-pull's number (its parts' seq)
  struct partial {             ///< a split push-pull being reassembled
    time_ms first = 0;
    message whole;             ///< parts' state so far, in part order once complete
    std::vector<std::vector<member_update>> parts;
    std::size_t have = 0;
  };
  std::map<std::pair<node_id, std::uint32_t>, partial> partials_; ///< by (from, exchange)
  std::map<std::pair<node_id, std::uint32_t>, std::int64_t> pings_out_; ///< (to, seq) -> t1 sent, until acked
  /// The whole message once `m` completes its exchange (m itself when it has one part).
  std::optional<message> reassemble(message m, time_ms now);

  std::atomic<bool> stop_{false}, paused_{false};
  std::function<void(const event&)> on_event_;
  std::thread thread_;
};

} // namespace ecove::gossip
