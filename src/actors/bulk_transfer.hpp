#pragma once
/// Bulk transfers between nodes (issue 14): a message's geometry (a scene part's blocks, a ring
/// update's, a buddy set's) goes ahead of the message in chunks of at most chunk_bytes, at most
/// window_bytes of them sent and not yet acknowledged, then the message itself with its blocks
/// empty and `bulk` naming the transfer. CAF delivers one sender's messages to one receiver in
/// order, so every chunk is in when the message arrives. Each message between nodes thus stays
/// small: a 30 MB scene part no longer occupies a connection for seconds at 100 Mbit/s while a
/// token or a turn waits behind it, and a slow link paces the sender instead of queueing the
/// whole part in its middleman.
///
/// bulk_out (sender) and bulk_in (receiver) are bookkeeping only: the actors send what they return.

#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "actors/messages.hpp"

namespace ecove::actors {

class bulk_out {
public:
  static constexpr std::size_t chunk_bytes = 64 * 1024;     ///< the most per bulk_chunk (52 ms at 10 Mbit/s)
  static constexpr std::size_t min_chunk_bytes = 16 * 1024; ///< the least (13 ms at 10 Mbit/s)
  /// The window is shared by every transfer of this sender (they leave through one link) and
  /// follows the queueing delay its acks show (LEDBAT's idea): it grows while acks come back
  /// within target_delay_ms of the quickest seen, is halved (at most once a round trip) when they
  /// come later. So a slow link holds about target_delay_ms of this sender's bytes, and a
  /// keepalive, token, turn or gossip packet behind them waits no longer. The target is below a
  /// shallow switch buffer's depth (the test LAN's tbf holds 50 ms): a queue the window keeps
  /// growing into that depth overflows, and the UDP gossip of the sender's host is dropped with
  /// it (at 10 Mbit/s and 60 ms, agents declared the data server dead twice while it sent).
  /// Where the base round trip is longer than the target, the queue may grow to one round trip:
  /// a lost segment delays its stream's acks by about that much, which is not a queue.
  /// Chunks are a quarter of the window, within min_chunk_bytes .. chunk_bytes, so a small
  /// window is not one chunk's serialization deep.
  static constexpr std::size_t initial_window_bytes = 4 * min_chunk_bytes;
  static constexpr std::size_t max_window_bytes = 8u << 20; ///< all transfers together (1 Gbit/s x 64 ms)
  static constexpr double target_delay_ms = 20.0;
  /// The queueing delay is the least of this many latest round trips over the least ever seen
  /// (LEDBAT's current-delay filter): one late ack, a lost segment's retransmission holding up the
  /// stream behind it, does not halve the window.
  static constexpr std::size_t delay_filter = 4;
  using send_chunk = std::function<void(bulk_chunk)>;
  /// `now_ms`: the clock acks are timed with (milliseconds, any origin); empty: the steady clock.
  explicit bulk_out(std::function<double()> now_ms = {});
  /// Starts sending `bytes` to `dest` (a key the caller chooses, for drop and ordering): once the
  /// transfers started earlier to `dest` are all sent, what the window allows goes out through
  /// `send`; `finish` is called with the transfer's id once the last chunk went out (send the
  /// message then: maybe before start returns). `bytes` may be empty: then finish runs at its
  /// turn, so a small message sent that way cannot overtake a large one to the same destination.
  /// Returns the id (nonzero).
  std::uint64_t start(std::uint64_t dest, std::vector<std::uint8_t> bytes, send_chunk send,
                      std::function<void(std::uint64_t)> finish);
  /// As start, but the bytes are made by `make` on a worker thread (it must touch nothing the
  /// caller changes meanwhile), and made transfers go out one at a time, in the order they were
  /// started, whatever their destinations: at most two are made at once (the one sending, and
  /// the next, made while it sends), so a sender of many large transfers (a data server's
  /// scene parts) holds two, not all. The sender's thread waits for `make` only when the next
  /// one is not made yet by its turn. A transfer's bytes are freed once all are sent.
  std::uint64_t start_made(std::uint64_t dest, std::function<std::vector<std::uint8_t>()> make, send_chunk send,
                           std::function<void(std::uint64_t)> finish);
  /// The receiver has `ack.received` bytes: adapts the window, sends what it allows now (of any
  /// transfer); forgets a transfer acknowledged in full. Acks of unknown transfers (dropped,
  /// finished) are ignored.
  void on_ack(const bulk_ack& ack);
  /// Forgets every transfer to `dest` (it is gone): nothing more is sent to it.
  void drop(std::uint64_t dest);
  std::size_t transfers() const { return open_.size(); }
  /// True while a transfer to `dest` has chunks not yet sent (a message to it sent directly now
  /// would overtake that transfer's message).
  bool sending_to(std::uint64_t dest) const;
  std::size_t window() const { return window_; }
  std::size_t chunk() const; ///< the size of the next chunk: window / 4 within the chunk bounds
  std::size_t in_flight() const; ///< sent and not acknowledged, all transfers

private:
  struct transfer {
    std::uint64_t dest = 0;
    std::vector<std::uint8_t> bytes; ///< freed once all are sent
    std::size_t total = 0;           ///< bytes.size() until then
    std::size_t sent = 0, acked = 0;
    std::function<std::vector<std::uint8_t>()> make; ///< start_made's, until it is launched
    std::future<std::vector<std::uint8_t>> making;   ///< launched, not yet taken
    bool made = true;                                ///< false until start_made's bytes are in
    std::deque<std::pair<std::size_t, double>> marks; ///< (end offset, time sent) of unacknowledged chunks
    send_chunk send;
    std::function<void(std::uint64_t)> finish;
  };
  /// A new transfer to `dest`, queued behind that destination's others, its bytes not yet set.
  std::uint64_t add(std::uint64_t dest, send_chunk send, std::function<void(std::uint64_t)> finish);
  void pump();
  void launch(); ///< starts making the first two of made_order_ that are not started yet
  std::map<std::uint64_t, transfer> open_;
  std::deque<std::uint64_t> made_order_; ///< start_made's transfers not yet all sent, oldest first
  std::map<std::uint64_t, std::deque<std::uint64_t>> waiting_; ///< per destination: ids not yet all sent, oldest first
  std::mt19937_64 ids_;
  std::function<double()> now_;
  std::size_t window_ = initial_window_bytes;
  double min_rtt_ = -1.0, last_cut_ = -1e300;
  bool slow_start_ = true;    ///< until the first cut
  std::uint64_t last_dest_ = 0; ///< served last: the next pass starts after it (a small window is shared fairly)
  std::deque<double> recent_; ///< the last delay_filter round trips (ms)
};

class bulk_in {
public:
  /// Bytes of all incomplete and untaken transfers together, at most (a peer cannot make this
  /// node hold more).
  explicit bulk_in(std::size_t max_pending) : max_pending_(max_pending) {}
  /// Adds a chunk from sender `from` (a key the caller chooses, for drop). Returns the ack to
  /// send, or why the chunk is refused (then the transfer is forgotten): a total that changed,
  /// bytes beyond the total, another sender's transfer id, or over max_pending.
  std::optional<bulk_ack> add(const bulk_chunk& c, std::string& why, std::uint64_t from = 0);
  /// Forgets the incomplete transfers of sender `from` (it is gone: no more chunks will come).
  void drop(std::uint64_t from);
  /// The bytes of transfer `id`, removed; nullopt (why set) unless every byte is in.
  std::optional<std::vector<std::uint8_t>> take(std::uint64_t id, std::string& why);
  /// Whether every byte of transfer `id` is in (take would give them).
  bool complete(std::uint64_t id) const {
    const auto i = open_.find(id);
    return i != open_.end() && i->second.bytes.size() == i->second.total;
  }
  std::size_t pending_bytes() const { return pending_; }

private:
  struct transfer {
    std::uint64_t total = 0, from = 0;
    std::vector<std::uint8_t> bytes;
  };
  std::map<std::uint64_t, transfer> open_;
  std::size_t max_pending_, pending_ = 0;
};

/// A message's blocks as one byte string (each block's wire bytes, u64-length-prefixed), the
/// blocks left empty; and back. restore_* returns false when the bytes are not exactly such a
/// string. Messages whose blocks pack to at most bulk_out::chunk_bytes are sent whole instead.
std::vector<std::uint8_t> take_blocks(scene_part& m);
std::vector<std::uint8_t> take_blocks(ring_update& m);
std::vector<std::uint8_t> take_blocks(buddy_set& m);
bool restore_blocks(scene_part& m, const std::vector<std::uint8_t>& bytes);
bool restore_blocks(ring_update& m, const std::vector<std::uint8_t>& bytes);
bool restore_blocks(buddy_set& m, const std::vector<std::uint8_t>& bytes);
bool restore_blocks(buddy_set& m, std::vector<std::uint8_t>&& bytes); ///< the bytes moved in, not copied

/// The key of an actor's transfers (bulk_out's destinations, bulk_in's senders): its node and
/// its id. Not std::hash<caf::actor_addr>, which is the id alone: every agent's actor had id 6
/// on its own node, so dropping one lost agent's transfers dropped every agent's (a re-plan's
/// parts never arrived, and the next ring update found "the owner set ... differs from the plan").
/// The node enters whole, as printed: std::hash<caf::node_id> reads a few of its bytes only, and
/// gave two actor systems in one process the same.
inline std::uint64_t actor_key(const caf::actor_addr& a) {
  if (!a) return 0;
  std::uint64_t x = 0xcbf29ce484222325ull; // FNV-1a over the node, then the id mixed in
  for (const char c : caf::to_string(a.node())) x = (x ^ static_cast<unsigned char>(c)) * 0x100000001b3ull;
  x ^= a.id() * 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull; // splitmix64's finalizer: node and id both reach every bit
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

/// send_bulky's second half, for a message whose blocks the caller took already (take_blocks(m),
/// say on a worker thread): `blocks` go as the transfer, or back into m when small.
template <class Self, class Handle, class Msg>
void send_taken(Self self, bulk_out& out, const Handle& to, Msg m, std::vector<std::uint8_t> blocks) {
  const std::uint64_t dest = actor_key(to.address());
  const bool small = blocks.size() <= bulk_out::chunk_bytes;
  if (small) restore_blocks(m, blocks);
  if (small && !out.sending_to(dest)) {
    self->send(to, std::move(m));
    return;
  }
  auto msg = std::make_shared<Msg>(std::move(m));
  // Small behind a transfer still sending: an empty transfer keeps it in order, sent whole.
  out.start(
      dest, small ? std::vector<std::uint8_t>{} : std::move(blocks),
      [self, to](bulk_chunk c) { self->send(to, std::move(c)); },
      [self, to, msg, small](std::uint64_t id) {
        if (!small) msg->bulk = id;
        self->send(to, std::move(*msg));
      });
}

/// Sends `m` to `to` from the actor `self`: whole when its blocks are small, else its blocks as a
/// bulk transfer through `out` and then `m` with `bulk` set; never ahead of an earlier send_bulky
/// to `to` (a ring update sent whole overtook the scene part whose chunks still queued, and the
/// agent applied it to the part before: "the owner set after the takeover differs from the plan"). `Self` is a typed actor's pointer
/// whose interface takes bulk_ack.
template <class Self, class Handle, class Msg> void send_bulky(Self self, bulk_out& out, const Handle& to, Msg m) {
  // In one process the message moves to its receiver as it is: nothing packed, chunked,
  // acknowledged or unpacked (a 400 MB scene part took seconds that way).
  if (to.node() == self->node() && !out.sending_to(actor_key(to.address()))) {
    self->send(to, std::move(m));
    return;
  }
  std::vector<std::uint8_t> blocks = take_blocks(m);
  send_taken(self, out, to, std::move(m), std::move(blocks));
}

/// Sends the message `msg` will hold to `to` as a transfer whose bytes `make` returns, made on a
/// worker thread when its turn nears (bulk_out::start_made); `make` fills *msg (blocks taken).
/// Never ahead of an earlier send_bulky to `to`. A part's bytes are never empty (each block has
/// its length), so the message always names its transfer.
template <class Self, class Handle, class Msg>
void send_made(Self self, bulk_out& out, const Handle& to, std::shared_ptr<Msg> msg, std::function<std::vector<std::uint8_t>()> make) {
  out.start_made(
      actor_key(to.address()), std::move(make), [self, to](bulk_chunk c) { self->send(to, std::move(c)); },
      [self, to, msg](std::uint64_t id) {
        msg->bulk = id;
        self->send(to, std::move(*msg));
      });
}

/// What a node lets all transfers to it hold at once: 3/4 of this machine's memory, at least
/// 256 MiB, or ECOVE_MAX_TRANSFER_BYTES when set (bytes). The bound is on memory, not on a
/// fixed size a large scene exceeds: a part is held whole once in.
std::size_t transfer_limit_bytes();

/// The receiving side of send_bulky: puts the blocks of transfer m.bulk back into `m`; false
/// (why set) when they did not all arrive or do not decode. A message with bulk 0 is left as is.
template <class Msg> bool receive_bulky(bulk_in& in, Msg& m, std::string& why) {
  if (m.bulk == 0) return true;
  auto bytes = in.take(m.bulk, why);
  if (!bytes) return false;
  if (!restore_blocks(m, std::move(*bytes))) {
    why = "bulk transfer " + std::to_string(m.bulk) + " does not decode into the message's blocks";
    return false;
  }
  m.bulk = 0;
  return true;
}

} // namespace ecove::actors
