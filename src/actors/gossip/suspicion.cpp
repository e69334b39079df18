// Applying updates: alive, suspect (Lifeguard's confirmations), dead, refutation, merges.
#include "actors/gossip/membership.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "actors/gossip/membership_detail.hpp"

namespace ecove::gossip {

using namespace detail;

// ---- applying updates (the precedence rules are in the header)

void member_list::apply(const member_update& u, time_ms now) {
  switch (u.state) {
  case member_state::alive: apply_alive(u, now); break;
  case member_state::suspect: apply_suspect(u, now); break;
  case member_state::dead:
  case member_state::left: apply_dead(u, now); break;
  }
}

void member_list::refute(std::uint32_t accused_incarnation) {
  record& me = *rec(self_);
  std::uint32_t inc = me.info.incarnation + 1;
  if (accused_incarnation >= inc) inc = accused_incarnation + 1;
  me.info.incarnation = inc;
  adjust_awareness(1); // having to refute is a sign we are the slow one (Lifeguard)
  queue(me, self_);
}

void member_list::apply_alive(const member_update& u, time_ms now, bool announce_new) {
  if (u.node == self_) {
    // Someone speaks of a newer us (an earlier life, or a metadata clash): out-bid it.
    const record& me = *rec(self_);
    if (!leaving_ && (u.incarnation > me.info.incarnation ||
                      (u.incarnation == me.info.incarnation && u.owner_set_version != me.info.owner_set_version)))
      refute(u.incarnation);
    return;
  }
  record* r = rec(u.node);
  if (!r) {
    record& added = add_member(u, now);
    if (announce_new) queue(added, u.node);
    emit(event::joined, added, now);
    return;
  }
  if (u.incarnation <= r->info.incarnation) return;
  const member_state old = r->info.state;
  const std::uint64_t old_version = r->info.owner_set_version;
  r->info.incarnation = u.incarnation;
  r->info.owner_set_version = u.owner_set_version;
  if (old == member_state::suspect) drop_suspicion(u.node);
  set_state(*r, member_state::alive, now);
  queue(*r, u.node);
  if (old == member_state::suspect) emit(event::alive, *r, now);
  else if (!is_live(old)) emit(event::joined, *r, now);
  if (is_live(old) && old_version != u.owner_set_version) emit(event::metadata_changed, *r, now);
}

bool member_list::confirm(suspicion& s, node_id accused, node_id from) {
  if (s.n >= s.k || std::find(s.accusers.begin(), s.accusers.end(), from) != s.accusers.end()) return false;
  s.accusers.push_back(from);
  ++s.n;
  // Lifeguard: max - (max - min) * log(n + 1) / log(k + 1), never below min.
  const double frac = std::log(s.n + 1.0) / std::log(s.k + 1.0);
  const auto timeout = std::max(s.min, static_cast<time_ms>(std::floor(static_cast<double>(s.max) - frac * static_cast<double>(s.max - s.min))));
  s.deadline = s.start + timeout;
  suspicion_deadlines_.push({s.deadline, accused});
  return true;
}

void member_list::drop_suspicion(node_id id) { suspicions_.erase(id); }

void member_list::drop_stale_deadlines() {
  while (!suspicion_deadlines_.empty()) {
    const auto [t, id] = suspicion_deadlines_.top();
    const auto it = suspicions_.find(id);
    if (it != suspicions_.end() && it->second.deadline == t) return;
    suspicion_deadlines_.pop();
  }
}

void member_list::apply_suspect(const member_update& u, time_ms now) {
  record* r = rec(u.node);
  if (!r || u.incarnation < r->info.incarnation) return;
  if (r->info.state == member_state::suspect) { // a suspicion exists exactly while suspect
    if (const auto it = suspicions_.find(u.node); it != suspicions_.end() && confirm(it->second, u.node, u.from))
      queue(*r, u.from); // pass the new accuser on
    return;
  }
  if (r->info.state != member_state::alive) return;
  if (u.node == self_) {
    if (!leaving_) refute(u.incarnation);
    return;
  }
  r->info.incarnation = u.incarnation;
  set_state(*r, member_state::suspect, now);
  queue(*r, u.from);
  // k accusers besides the first bring the timeout to min; too few members to expect them: 0.
  int k = opt_.suspicion_confirmations >= 0 ? opt_.suspicion_confirmations : opt_.suspicion_mult - 2;
  if (static_cast<long long>(live_) - 2 < k) k = 0;
  const time_ms min = suspicion_timeout(opt_.suspicion_mult, live_, scaled(opt_.probe_interval));
  const time_ms max = std::max<time_ms>(1, opt_.suspicion_max_timeout_mult) * min;
  suspicion s{now, min, max, now + (k < 1 ? min : max), k, 0, {u.from}};
  suspicion_deadlines_.push({s.deadline, u.node});
  suspicions_.insert_or_assign(u.node, std::move(s));
  emit(event::suspected, *r, now);
}

void member_list::apply_dead(const member_update& u, time_ms now) {
  record* r = rec(u.node);
  if (!r || u.incarnation < r->info.incarnation) return;
  if (r->info.state == member_state::suspect) drop_suspicion(u.node);
  if (!is_live(r->info.state)) return;
  if (u.node == self_) {
    if (!leaving_) refute(u.incarnation);
    return;
  }
  const bool goodbye = u.state == member_state::left || u.from == u.node;
  r->info.incarnation = u.incarnation;
  set_state(*r, goodbye ? member_state::left : member_state::dead, now);
  queue(*r, u.from);
  emit(goodbye ? event::left : event::failed, *r, now);
}

void member_list::merge_state(const std::vector<member_update>& state, node_id peer, time_ms now) {
  for (const auto& e : state) {
    switch (e.state) {
    case member_state::alive: apply_alive(e, now, e.node == peer); break;
    case member_state::suspect:
    case member_state::dead: // someone else's verdict: we only suspect (memberlist's mergeState)
      apply_suspect({member_state::suspect, e.node, e.incarnation, e.owner_set_version, self_}, now);
      break;
    case member_state::left: apply_dead({member_state::left, e.node, e.incarnation, e.owner_set_version, e.node}, now); break;
    }
  }
}

} // namespace ecove::gossip
