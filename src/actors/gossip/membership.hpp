#pragma once
/// SWIM membership (Das, Gupta, Motivala 2002) as hashicorp/memberlist runs it, with Lifeguard's
/// local health and suspicion confirmations (Dadgar et al. 2018). CAF-free and driven by
/// explicit time: the caller delivers messages (receive), calls tick at or after next_deadline,
/// and sends what both return. No threads, no clock, no I/O; one seed makes a run reproducible.
///
/// Each protocol period (probe_interval, times the local health multiplier) one member, taken
/// round-robin from a list shuffled at every wrap, gets a ping. No ack within probe_timeout:
/// ping-req through indirect_checks other alive members, who ping it and relay the ack (or nack
/// after probe_timeout). No ack of either kind by the end of the period: the member is
/// suspected; probes of a suspect carry the suspicion to it (Lifeguard's buddy system), so it
/// hears in time to refute. A suspicion turns into death after a timeout of
///     min = suspicion_mult * max(1, log10(N)) * probe_interval,
/// starting at max = suspicion_max_timeout_mult * min and shrinking towards min with each
/// independent accuser heard (Lifeguard; k = suspicion_confirmations accusers, by default
/// suspicion_mult - 2, bring it to min, and with k < 1 it is min from the start). The suspect, once it hears, refutes by raising its
/// incarnation and gossiping alive.
///
/// Precedence (SWIM, as memberlist): about a member at incarnation i,
///   alive(j) wins iff j > i;  suspect(j) wins over alive iff j >= i;  dead(j)/left(j) win over
///   alive or suspect iff j >= i. Nothing beats dead/left except alive with a higher incarnation.
/// Every accepted change is queued for gossip and piggybacked on every message (up to
/// max_packet_bytes), fewest transmissions first, retransmit_mult * ceil(log10(N + 1)) times;
/// a newer change about a member replaces the queued one. Every gossip_interval, when anything
/// is queued, gossip_nodes random members (alive, suspect, or dead for under gossip_to_the_dead)
/// get a gossip message. N is the number of alive or suspect members, self included.
///
/// Join: a push-pull of full state with one seed (join -> join_reply, retried every
/// probe_interval until a reply comes); the seed then gossips the newcomer like any change. The
/// same exchange repeats every push_pull_interval with a random member (anti-entropy), scaled
/// like memberlist past 32 members. State merged from a push-pull cannot kill: dead entries
/// arrive as suspicions. A member held dead is pinged now and then (serf's reconnect); if it
/// answers, a push-pull with it makes the side that was wrong refute, which heals partitions
/// that outlived the suspicion timeout. Unlike memberlist, members new to the receiver are
/// gossiped on only when they are the push-pull peer itself (the joiner, at the seed): a
/// push-pull repairs its two ends, and a joiner of a 10^4-member cluster does not re-gossip 10^4
/// alive messages.
///
/// Local health (Lifeguard): a failed probe without the relays' nacks, or having to refute,
/// raises a score; a successful probe lowers it; the period is probe_interval * (score + 1).
///
/// Metadata: owner_set_version is gossiped with alive, like memberlist's node meta: set_metadata
/// bumps the incarnation, so one order (the incarnation) covers liveness and metadata, and a
/// newer version always wins.

#include <cmath>
#include <cstdint>
#include <deque>
#include <map>
#include <tuple>
#include <functional>
#include <optional>
#include <queue>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

namespace ecove::gossip {

using node_id = std::uint64_t;
/// Milliseconds on any monotonic clock; only differences matter.
using time_ms = std::int64_t;

enum class member_state : std::uint8_t { alive = 0, suspect = 1, dead = 2, left = 3 };
const char* to_string(member_state s);

struct options {
  time_ms probe_interval = 1000;         ///< one probe per period (times the health multiplier)
  time_ms probe_timeout = 500;           ///< direct-ack wait before ping-req; a relay's nack timer
  int indirect_checks = 3;               ///< members asked to ping-req
  int suspicion_mult = 4;                ///< min suspicion = this * max(1, log10 N) * probe_interval
  int suspicion_max_timeout_mult = 6;    ///< a suspicion starts at this * min (Lifeguard)
  /// k: independent accusers besides the first that bring a suspicion down to min; -1:
  /// suspicion_mult - 2 (memberlist). Fewer live members than k + 2: 0.
  int suspicion_confirmations = -1;
  int retransmit_mult = 4;               ///< each change is sent this * ceil(log10(N + 1)) times
  time_ms gossip_interval = 200;
  int gossip_nodes = 3;                  ///< gossip targets per gossip_interval
  time_ms gossip_to_the_dead = 30000;    ///< the dead still get gossip this long (so they can refute)
  time_ms push_pull_interval = 30000;    ///< full-state exchange with a random member; 0: never
  time_ms reconnect_interval = 30000;    ///< ping one random dead member (serf's reconnect); 0: never
  int awareness_max_multiplier = 8;      ///< local health: the period grows to at most this * interval
  std::size_t max_packet_bytes = 1400;   ///< piggybacked gossip stops at this encoded size (UDP-safe)

  /// memberlist's DefaultLANConfig: a crash is dead everywhere after about 5.6 s (N = 10) to 18 s
  /// (N = 10^4); 150 B/s (N = 10) to 1.9 KB/s (N = 10^4, mostly push-pull) per member when idle.
  /// Measured in docs/gossip.md.
  static options lan();
  /// Loopback / one switch: 10x faster probes, dead everywhere in ~0.5 s for 8 members, 10x the
  /// probe traffic (~1.5 KB/s per member at N = 8); a member that cannot answer for ~0.3 s (a
  /// long render, a stalled process) is suspected and, unless it refutes within
  /// 2 * max(1, log10 N) periods once a second member accuses it too (8 * that on one member's
  /// word: that one may be the slow side, its link full), declared dead (it then rejoins by
  /// refuting with a higher incarnation). Use for tests and a single host.
  static options fast();
};

struct member_info {
  node_id id = 0;
  std::uint64_t owner_set_version = 0; ///< application metadata, opaque here
  time_ms state_change = 0;            ///< when `state` last changed, in this member's view
  std::uint32_t incarnation = 0;
  member_state state = member_state::alive;
  bool operator==(const member_info&) const = default;
};

/// One change about a member: piggybacked gossip, or one entry of a push-pull's full state.
struct member_update {
  member_state state = member_state::alive;
  node_id node = 0;
  std::uint32_t incarnation = 0;
  std::uint64_t owner_set_version = 0;
  node_id from = 0; ///< suspect/dead: the accuser (Lifeguard counts distinct ones); else = node
  bool operator==(const member_update&) const = default;
};

enum class message_type : std::uint8_t {
  ping = 1,         ///< are you `target`? answer ack(seq)
  ack = 2,          ///< `target` (the sender) answers ping `seq`
  ping_req = 3,     ///< please ping `target` for me and relay its ack as indirect_ack(seq)
  indirect_ack = 4, ///< `target` answered the ping the sender made for my ping_req `seq`
  nack = 5,         ///< `target` did not answer the sender's ping for my ping_req `seq` in time
  join = 6,         ///< push-pull request: `state` is the sender's full member list
  join_reply = 7,   ///< push-pull answer, with the receiver's full member list
  gossip = 8,       ///< nothing but piggybacked updates
};
const char* to_string(message_type t);

struct message {
  message_type type = message_type::gossip;
  node_id from = 0;                   ///< the sender
  node_id to = 0;                     ///< the recipient (the transport sets it; a receiver drops messages for another)
  node_id target = 0;                 ///< ping, ack, ping_req, indirect_ack, nack: the probed member
  std::uint32_t seq = 0;              ///< probe sequence number (the prober's for ping_req/acks); join parts: the exchange
  std::uint16_t part = 0, parts = 1;  ///< a push-pull's state split over datagrams: part `part` of `parts` (else 0 of 1)
  std::vector<member_update> state;   ///< join / join_reply only
  std::vector<member_update> gossip;  ///< piggybacked changes (all types but join / join_reply)
  /// Clock stamps for offset estimation (clock_offset.hpp), ns on the stamping node's steady
  /// clock, set by the transport (udp_node), 0 when unset: a ping's t1 is when it left; an ack
  /// echoes its ping's t1 and t2 (when the ping arrived) and carries t3 (when the ack left).
  /// Only ping (t1) and ack (t1, t2, t3) carry them; the member list copies t1, t2 into its ack.
  std::int64_t t1 = 0, t2 = 0, t3 = 0;
  bool operator==(const message&) const = default;
};

struct outgoing {
  node_id to = 0;
  message msg;
};

struct event {
  enum kind : std::uint8_t {
    joined,           ///< new to this member, or back from dead/left
    suspected,
    alive,            ///< a suspicion refuted
    failed,           ///< dead: a suspicion timed out (here or at the member who said so)
    left,             ///< said goodbye
    metadata_changed, ///< owner_set_version changed while alive or suspect
  } what;
  node_id node = 0;
  std::uint32_t incarnation = 0;
  std::uint64_t owner_set_version = 0;
  time_ms at = 0;
  bool operator==(const event&) const = default;
};
const char* to_string(event::kind k);

/// Wire format, little-endian: header (66 bytes) u8 version (= wire_version), u8 type, u64 from,
/// u64 to, u64 target, u32 seq, u16 part, u16 parts, u32 #state, u32 #gossip, i64 t1, i64 t2,
/// i64 t3; then each update (29 bytes) u8 state, u64 node, u32 incarnation, u64
/// owner_set_version, u64 from. encoded_size(m) == encode(m).size(). Only join and join_reply
/// may have parts > 1; part < parts. t2, t3 are 0 on all but ack; t1 on all but ping and ack.
/// (Version 2 had the same layout without the stamps: 42-byte header.)
inline constexpr std::uint8_t wire_version = 3;
inline constexpr std::size_t header_bytes = 66, update_bytes = 29;
inline constexpr std::size_t state_count_at = 34, gossip_count_at = 38; ///< offsets of #state and #gossip
inline constexpr std::size_t stamps_at = 42;                            ///< offset of t1 (t2, t3 follow)
std::size_t encoded_size(const message& m);
std::vector<std::uint8_t> encode(const message& m);
/// nullopt for anything but exactly one well-formed message of this wire version; `why` (may
/// be null) then names the first thing wrong, e.g. "wire version 2, expected 3".
std::optional<message> decode(std::span<const std::uint8_t> bytes, std::string* why = nullptr);

/// memberlist's scalings, exposed for tests and the simulator.
time_ms suspicion_timeout(int suspicion_mult, std::size_t n, time_ms probe_interval);
int retransmit_limit(int retransmit_mult, std::size_t n);
time_ms push_pull_scale(time_ms interval, std::size_t n);

class member_list {
public:
  /// `incarnation`: this member's first one. A process that restarts at the same address should
  /// start above its predecessor (udp_node uses its start time), so that reports about the old
  /// process never apply to the new one.
  member_list(node_id self, options opt, std::uint64_t seed, std::uint32_t incarnation = 0);

  /// Push-pull with `seed_node`, retried every probe_interval until it answers.
  void join(node_id seed_node, time_ms now);
  /// Timers: probes, ping-req, suspicion timeouts, nacks, gossip, push-pull, join retries.
  /// Call at or after next_deadline() (calling more often is harmless).
  std::vector<outgoing> tick(time_ms now);
  std::vector<outgoing> receive(const message& m, time_ms now);
  /// What changed about other members since the last call, oldest first.
  std::vector<event> take_events();

  /// Valid until the next non-const call. Self is a member too.
  const member_info* find(node_id id) const;
  std::vector<member_info> members() const;
  /// Alive or suspect members, self included (the N of every log10 N above).
  std::size_t live_members() const { return live_; }
  node_id self() const { return self_; }

  /// Bumps this member's incarnation and gossips the new version (nothing if it is unchanged).
  void set_metadata(std::uint64_t owner_set_version, time_ms now);
  /// Gossips "left"; probes stop, gossip goes on until the goodbye is sent out.
  void leave(time_ms now);

  /// The earliest time tick() has work; INT64_MIN before the first call with a time.
  time_ms next_deadline() const;
  /// 0 (healthy) .. awareness_max_multiplier - 1: the period is probe_interval * (score + 1).
  int health_score() const { return awareness_; }
  /// How far this member stretches the options' times for the round trips it measured: the
  /// median over live members of (srtt + 4 rttvar) / probe_timeout, in 1 .. awareness_max_multiplier,
  /// TCP's estimator (RFC 6298) on each direct ping -> ack, late acks included. Probe timeout, period, a relay's nack timer and
  /// the suspicion timeout are all this many times the options' (a LAN of 40 ms round trips under
  /// load is not probed on a loopback's 40 ms timeout; on loopback it stays 1).
  double rtt_scale() const { return rtt_scale_; }
  /// The smoothed round trip to `id` (ms), if one was measured.
  std::optional<double> rtt_ms(node_id id) const;
  /// Updates waiting to be (re)transmitted.
  std::size_t queued_updates() const { return queued_; }

  /// True from join() until the seed's join_reply came: until then this member may not yet know
  /// what the cluster holds about its own id (a former process's incarnation), see refute.
  bool joining() const { return join_seed_.has_value(); }
  /// True once leave() was called and its "left" update has gone out as many times as any
  /// update does (the retransmit limit), or when no other member is alive to hear it.
  bool leave_spread() const;

  /// Steady-state shortcut for simulators: `ids` become alive members (incarnation 0, version 0)
  /// with no events and no gossip, as if a join had converged long ago. Not part of the protocol.
  void assume_alive(std::span<const node_id> ids, time_ms now);

private:
  struct record {
    member_info info;
    node_id queued_from = 0;   ///< `from` of the queued update about this member
    std::uint32_t gen = 0;     ///< bumped when a new update about it is queued
    std::uint8_t transmits = 0;
    bool in_queue = false;     ///< an update about it still has transmissions left
  };
  struct probe_state {
    node_id target = 0;
    std::uint32_t seq = 0;
    std::uint32_t incarnation = 0; ///< the target's when the probe started (what a failure accuses)
    time_ms indirect_at = 0, deadline = 0;
    bool indirect_sent = false;
    int expected_nacks = 0, nacks = 0;
  };
  struct relay {                 ///< a ping made for someone's ping_req
    std::uint32_t seq;           ///< ours, to the target
    node_id requester, target;
    std::uint32_t requester_seq;
    time_ms nack_at;
  };
  struct suspicion {
    time_ms start, min, max, deadline;
    int k, n;                    ///< confirmations wanted to reach min, and heard
    std::vector<node_id> accusers;
  };
  struct queued_ref {
    node_id node;
    std::uint32_t gen;
    std::uint32_t pos; ///< where the member was when queued: checked, then looked up if moved
  };

  void start(time_ms now);
  std::uint64_t random();
  std::size_t random_below(std::size_t n);

  record* rec(node_id id);
  const record* rec(node_id id) const;
  record* rec(const queued_ref& q);
  record& add_member(const member_update& u, time_ms now);
  void index_put(std::uint32_t pos);
  std::uint32_t* slot_of(node_id id);
  void rebuild_index();
  void shuffle_members();
  void set_state(record& r, member_state s, time_ms now);

  void apply(const member_update& u, time_ms now);
  void apply_alive(const member_update& u, time_ms now, bool announce_new = true);
  void apply_suspect(const member_update& u, time_ms now);
  void apply_dead(const member_update& u, time_ms now);
  void refute(std::uint32_t accused_incarnation);
  void merge_state(const std::vector<member_update>& state, node_id peer, time_ms now);
  void emit(event::kind k, const record& r, time_ms now);

  void queue(record& r, node_id from);
  member_update update_of(const record& r) const;
  std::vector<member_update> take_broadcasts(std::size_t max_count);
  void send(std::vector<outgoing>& out, node_id to, message m);
  std::vector<member_update> full_state() const;
  enum class pick { alive, gossip_target, dead };
  std::vector<node_id> random_members(int k, node_id exclude, pick which, time_ms now);
  int awareness_multiplier() const { return awareness_ + 1; }
  void adjust_awareness(int delta);

  bool confirm(suspicion& s, node_id accused, node_id from);
  void drop_stale_deadlines();
  void drop_suspicion(node_id id);
  void start_probe(std::vector<outgoing>& out, time_ms now);
  void probe_failed(time_ms now);
  void probe_succeeded();
  void align_gossip(time_ms now);
  void compact_broadcasts();
  void sample_rtt(node_id id, time_ms rtt);
  time_ms scaled(time_ms t) const { return static_cast<time_ms>(std::ceil(double(t) * rtt_scale_)); }

  node_id self_;
  options opt_;
  std::uint64_t rng_;
  bool started_ = false, leaving_ = false;
  std::vector<record> members_;           ///< in probe order (shuffled at every wrap)
  std::vector<std::uint32_t> index_;      ///< open addressing, load <= 1/2: position + 1, 0 = empty
  std::size_t probe_index_ = 0, live_ = 0, queued_ = 0;
  std::uint32_t seq_ = 0;
  int awareness_ = 0;

  std::optional<probe_state> probe_;
  struct rtt_estimate {
    double srtt = 0, rttvar = 0; ///< ms
  };
  std::map<node_id, rtt_estimate> rtt_;
  double rtt_scale_ = 1.0;
  /// Recent direct pings (seq, target, sent): an ack, even one after its probe ended, gives a
  /// round trip. At most max_pings_kept.
  std::deque<std::tuple<std::uint32_t, node_id, time_ms>> pings_;
  static constexpr std::size_t max_pings_kept = 32;
  std::vector<relay> relays_;
  std::unordered_map<node_id, suspicion> suspicions_;
  /// (deadline, member), earliest first; lazy: an entry counts only while it matches suspicions_.
  std::priority_queue<std::pair<time_ms, node_id>, std::vector<std::pair<time_ms, node_id>>, std::greater<>> suspicion_deadlines_;
  std::vector<std::vector<queued_ref>> broadcasts_; ///< by transmissions so far; newest at the back
  std::size_t refs_ = 0;                  ///< entries in broadcasts_, stale ones included

  time_ms next_probe_ = 0, next_gossip_ = 0, next_push_pull_ = 0, next_reconnect_ = 0;
  std::optional<node_id> join_seed_;
  time_ms join_retry_at_ = 0;
  std::vector<event> events_;
};

} // namespace ecove::gossip
