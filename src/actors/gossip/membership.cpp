// The member list's state: members, their index, events and the public operations (join,
// metadata, leave); memberlist's scalings. Gossip queue: broadcast_queue.cpp; applying updates
// and suspicion: suspicion.cpp; probing, ticks and receiving: probe.cpp; wire format: wire.cpp.
#include "actors/gossip/membership.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "actors/gossip/membership_detail.hpp"

namespace ecove::gossip {

using namespace detail;

// ------------------------------------------------------------------------------ scalings

time_ms suspicion_timeout(int suspicion_mult, std::size_t n, time_ms probe_interval) {
  // As memberlist: the node scale is kept to three decimals.
  const double scale = std::max(1.0, std::log10(std::max(1.0, static_cast<double>(n))));
  return suspicion_mult * static_cast<time_ms>(scale * 1000) * probe_interval / 1000;
}

int retransmit_limit(int retransmit_mult, std::size_t n) {
  return retransmit_mult * static_cast<int>(std::ceil(std::log10(static_cast<double>(n) + 1.0)));
}

time_ms push_pull_scale(time_ms interval, std::size_t n) {
  constexpr double threshold = 32; // memberlist's pushPullScaleThreshold
  if (static_cast<double>(n) <= threshold) return interval;
  const double mult = std::ceil(std::log2(static_cast<double>(n)) - std::log2(threshold)) + 1.0;
  return static_cast<time_ms>(mult) * interval;
}

// ------------------------------------------------------------------------- member list

member_list::member_list(node_id self, options opt, std::uint64_t seed, std::uint32_t incarnation)
    : self_(self), opt_(opt), rng_(mix(seed + mix(self))) {
  opt_.awareness_max_multiplier = std::max(1, opt_.awareness_max_multiplier);
  member_update me;
  me.node = me.from = self;
  me.incarnation = incarnation;
  queue(add_member(me, 0), self); // announce ourselves, as memberlist does on creation
}

std::uint64_t member_list::random() {
  rng_ += 0x9e3779b97f4a7c15ull;
  return mix(rng_);
}

std::size_t member_list::random_below(std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(random() % n); }

void member_list::start(time_ms now) {
  if (started_) return;
  started_ = true;
  rec(self_)->info.state_change = now;
  // Random phases, as memberlist staggers its tickers: members do not probe in lockstep.
  next_probe_ = now + static_cast<time_ms>(random_below(static_cast<std::size_t>(std::max<time_ms>(1, opt_.probe_interval))));
  next_gossip_ = now + static_cast<time_ms>(random_below(static_cast<std::size_t>(std::max<time_ms>(1, opt_.gossip_interval))));
  next_push_pull_ = opt_.push_pull_interval > 0
                        ? now + static_cast<time_ms>(random_below(static_cast<std::size_t>(opt_.push_pull_interval)))
                        : never;
  next_reconnect_ = opt_.reconnect_interval > 0 ? now + opt_.reconnect_interval : never;
}

// ---- the index: open addressing with linear probing, load <= 1/2, no deletions

member_list::record* member_list::rec(node_id id) {
  return const_cast<record*>(static_cast<const member_list*>(this)->rec(id));
}

const member_list::record* member_list::rec(node_id id) const {
  if (index_.empty()) return nullptr;
  const std::size_t mask = index_.size() - 1;
  for (std::size_t h = mix(id) & mask; index_[h] != 0; h = (h + 1) & mask)
    if (members_[index_[h] - 1].info.id == id) return &members_[index_[h] - 1];
  return nullptr;
}

member_list::record* member_list::rec(const queued_ref& q) {
  if (q.pos < members_.size() && members_[q.pos].info.id == q.node) return &members_[q.pos];
  return rec(q.node);
}

void member_list::index_put(std::uint32_t pos) {
  const std::size_t mask = index_.size() - 1;
  std::size_t h = mix(members_[pos].info.id) & mask;
  while (index_[h] != 0) h = (h + 1) & mask;
  index_[h] = pos + 1;
}

std::uint32_t* member_list::slot_of(node_id id) {
  const std::size_t mask = index_.size() - 1;
  for (std::size_t h = mix(id) & mask; index_[h] != 0; h = (h + 1) & mask)
    if (members_[index_[h] - 1].info.id == id) return &index_[h];
  return nullptr;
}

void member_list::rebuild_index() {
  std::size_t cap = 16;
  while (cap < members_.size() * 2) cap *= 2;
  index_.assign(cap, 0);
  for (std::uint32_t p = 0; p < members_.size(); ++p) index_put(p);
}

void member_list::shuffle_members() {
  for (std::size_t i = members_.size(); i > 1; --i) std::swap(members_[i - 1], members_[random_below(i)]);
  rebuild_index();
}

member_list::record& member_list::add_member(const member_update& u, time_ms now) {
  record r;
  r.info = {u.node, u.owner_set_version, now, u.incarnation, member_state::alive};
  members_.push_back(r);
  ++live_;
  const auto n = static_cast<std::uint32_t>(members_.size() - 1);
  if (members_.size() * 2 > index_.size()) rebuild_index();
  else index_put(n);
  // A random place in the probe order (memberlist: otherwise newcomers wait a whole round).
  const auto o = static_cast<std::uint32_t>(random_below(members_.size()));
  if (o != n) {
    std::uint32_t* so = slot_of(members_[o].info.id);
    std::uint32_t* sn = slot_of(members_[n].info.id);
    std::swap(members_[o], members_[n]);
    *so = n + 1;
    *sn = o + 1;
  }
  return members_[o];
}

void member_list::set_state(record& r, member_state s, time_ms now) {
  if (r.info.state == s) return;
  live_ = live_ - (is_live(r.info.state) ? 1 : 0) + (is_live(s) ? 1 : 0);
  r.info.state = s;
  r.info.state_change = now;
}

const member_info* member_list::find(node_id id) const {
  const record* r = rec(id);
  return r ? &r->info : nullptr;
}

std::vector<member_info> member_list::members() const {
  std::vector<member_info> out;
  out.reserve(members_.size());
  for (const auto& r : members_) out.push_back(r.info);
  return out;
}

void member_list::assume_alive(std::span<const node_id> ids, time_ms now) {
  start(now);
  members_.reserve(members_.size() + ids.size());
  for (node_id id : ids) {
    if (rec(id)) continue;
    record r;
    r.info = {id, 0, now, 0, member_state::alive};
    members_.push_back(r);
    ++live_;
    if (members_.size() * 2 > index_.size()) rebuild_index();
    else index_put(static_cast<std::uint32_t>(members_.size() - 1));
  }
  shuffle_members();
  // A converged cluster's push-pulls are spread over the interval scaled for its size.
  if (opt_.push_pull_interval > 0)
    next_push_pull_ = now + static_cast<time_ms>(random_below(static_cast<std::size_t>(push_pull_scale(opt_.push_pull_interval, live_))));
  for (auto& r : members_) r.in_queue = false;
  broadcasts_.clear();
  queued_ = refs_ = 0;
}

std::vector<event> member_list::take_events() { return std::exchange(events_, {}); }

void member_list::emit(event::kind k, const record& r, time_ms now) {
  events_.push_back({k, r.info.id, r.info.incarnation, r.info.owner_set_version, now});
}

void member_list::adjust_awareness(int delta) {
  awareness_ = std::clamp(awareness_ + delta, 0, opt_.awareness_max_multiplier - 1);
}

// ---- public operations

void member_list::join(node_id seed_node, time_ms now) {
  start(now);
  if (seed_node == self_) return;
  join_seed_ = seed_node;
  join_retry_at_ = now; // goes out with the next tick
}

void member_list::set_metadata(std::uint64_t owner_set_version, time_ms now) {
  start(now);
  record& me = *rec(self_);
  if (me.info.owner_set_version == owner_set_version) return;
  me.info.owner_set_version = owner_set_version;
  ++me.info.incarnation;
  queue(me, self_);
}

void member_list::leave(time_ms now) {
  start(now);
  if (leaving_) return;
  leaving_ = true;
  record& me = *rec(self_);
  set_state(me, member_state::left, now);
  queue(me, self_);
  probe_.reset();
  join_seed_.reset();
}

bool member_list::leave_spread() const {
  if (!leaving_) return false;
  const record* me = rec(self_);
  return !me->in_queue || live_ == 0; // live_ no longer counts self once it has left
}

} // namespace ecove::gossip
