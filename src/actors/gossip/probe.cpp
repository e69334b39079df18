// Probing (ping, indirect ping-req, awareness), the tick and receiving messages.
#include "actors/gossip/membership.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "actors/gossip/membership_detail.hpp"

namespace ecove::gossip {

using namespace detail;

// ---- probing

void member_list::start_probe(std::vector<outgoing>& out, time_ms now) {
  // Lifeguard: a slow member probes less; a slow network stretches every probe (rtt_scale).
  const time_ms period = scaled(opt_.probe_interval) * awareness_multiplier();
  next_probe_ = now + period;
  const record* target = nullptr;
  for (std::size_t checked = 0; checked <= 2 * members_.size() && !target; ++checked) {
    if (probe_index_ >= members_.size()) {
      shuffle_members();
      probe_index_ = 0;
    }
    const record& r = members_[probe_index_++];
    if (r.info.id != self_ && is_live(r.info.state)) target = &r;
  }
  if (!target) return;
  probe_state p;
  p.target = target->info.id;
  p.seq = ++seq_;
  p.incarnation = target->info.incarnation;
  p.indirect_at = now + scaled(opt_.probe_timeout);
  p.deadline = now + period;
  probe_ = p;
  pings_.emplace_back(p.seq, p.target, now);
  if (pings_.size() > max_pings_kept) pings_.pop_front();
  message m;
  m.type = message_type::ping;
  m.target = p.target;
  m.seq = p.seq;
  // Lifeguard's buddy system: a suspect hears of it from whoever probes it, so it can refute.
  if (target->info.state == member_state::suspect)
    m.gossip.push_back({member_state::suspect, p.target, p.incarnation, target->info.owner_set_version, self_});
  send(out, p.target, std::move(m));
}

void member_list::sample_rtt(node_id id, time_ms rtt) {
  const double r = double(std::max<time_ms>(0, rtt));
  auto [it, fresh] = rtt_.try_emplace(id);
  rtt_estimate& e = it->second;
  if (fresh) e = {r, r / 2}; // RFC 6298, 2.2
  else {
    e.rttvar = 0.75 * e.rttvar + 0.25 * std::abs(e.srtt - r);
    e.srtt = 0.875 * e.srtt + 0.125 * r;
  }
  std::vector<double> bounds; // srtt + 4 rttvar per live member
  for (auto i = rtt_.begin(); i != rtt_.end();) {
    const record* m = rec(i->first);
    if (!m || !is_live(m->info.state)) {
      i = rtt_.erase(i); // a dead member's round trips stretch nobody's probes
      continue;
    }
    bounds.push_back(i->second.srtt + 4 * i->second.rttvar);
    ++i;
  }
  if (bounds.empty()) return;
  // The median member's: a slow network stretches the probes, one slow member does not (it is
  // what SWIM must suspect). At most awareness_max_multiplier.
  auto mid = bounds.begin() + static_cast<std::ptrdiff_t>(bounds.size() / 2);
  std::nth_element(bounds.begin(), mid, bounds.end());
  rtt_scale_ = std::clamp(*mid / double(std::max<time_ms>(1, opt_.probe_timeout)), 1.0,
                          double(std::max(1, opt_.awareness_max_multiplier)));
}

std::optional<double> member_list::rtt_ms(node_id id) const {
  const auto it = rtt_.find(id);
  if (it == rtt_.end()) return std::nullopt;
  return it->second.srtt;
}

void member_list::probe_succeeded() {
  probe_.reset();
  adjust_awareness(-1);
}

void member_list::probe_failed(time_ms now) {
  const probe_state p = *probe_;
  probe_.reset();
  // Lifeguard: nacks show the relays could work, so a missing ack is the target's fault; a
  // missing nack may be ours. With nobody to ask, every failed probe counts against us.
  adjust_awareness(p.expected_nacks > 0 ? std::max(0, p.expected_nacks - p.nacks) : 1);
  const record* r = rec(p.target);
  if (r) apply_suspect({member_state::suspect, p.target, p.incarnation, r->info.owner_set_version, self_}, now);
}

void member_list::align_gossip(time_ms now) {
  // Gossip rounds stay on their grid; with nothing queued, missed rounds are simply skipped.
  if (next_gossip_ <= now) {
    const time_ms g = std::max<time_ms>(1, opt_.gossip_interval);
    next_gossip_ += ((now - next_gossip_) / g + 1) * g;
  }
}

std::vector<outgoing> member_list::tick(time_ms now) {
  start(now);
  std::vector<outgoing> out;

  // Relays whose target stayed silent: nack to the requester (Lifeguard).
  for (auto it = relays_.begin(); it != relays_.end();) {
    if (it->nack_at > now) {
      ++it;
      continue;
    }
    message m;
    m.type = message_type::nack;
    m.target = it->target;
    m.seq = it->requester_seq;
    const node_id to = it->requester;
    it = relays_.erase(it);
    send(out, to, std::move(m));
  }

  // Suspicions that ran out: dead.
  for (drop_stale_deadlines(); !suspicion_deadlines_.empty() && suspicion_deadlines_.top().first <= now; drop_stale_deadlines()) {
    const node_id id = suspicion_deadlines_.top().second;
    suspicion_deadlines_.pop();
    const record* r = rec(id);
    if (r && r->info.state == member_state::suspect)
      apply_dead({member_state::dead, id, r->info.incarnation, r->info.owner_set_version, self_}, now);
    drop_suspicion(id);
  }

  // The probe under way: ping-req after probe_timeout, suspicion at the end of the period.
  if (probe_ && !probe_->indirect_sent && now >= probe_->indirect_at) {
    probe_->indirect_sent = true;
    const auto relays = random_members(opt_.indirect_checks, probe_->target, pick::alive, now);
    probe_->expected_nacks = static_cast<int>(relays.size());
    for (node_id via : relays) {
      message m;
      m.type = message_type::ping_req;
      m.target = probe_->target;
      m.seq = probe_->seq;
      send(out, via, std::move(m));
    }
  }
  if (probe_ && now >= probe_->deadline) probe_failed(now);
  if (!leaving_ && now >= next_probe_) start_probe(out, now);

  if (now >= next_gossip_) {
    if (queued_ > 0)
      for (node_id to : random_members(opt_.gossip_nodes, self_, pick::gossip_target, now)) {
        message m;
        m.type = message_type::gossip;
        send(out, to, std::move(m));
        if (queued_ == 0) break;
      }
    align_gossip(now);
  }

  if (!leaving_ && now >= next_push_pull_) {
    next_push_pull_ = now + push_pull_scale(opt_.push_pull_interval, live_);
    const auto peer = random_members(1, self_, pick::alive, now);
    if (!peer.empty()) {
      message m;
      m.type = message_type::join;
      m.state = full_state();
      send(out, peer.front(), std::move(m));
    }
  }

  if (!leaving_ && now >= next_reconnect_) {
    next_reconnect_ = now + opt_.reconnect_interval;
    const auto dead = random_members(1, self_, pick::dead, now);
    if (!dead.empty()) { // an ack from it starts a push-pull (receive)
      message m;
      m.type = message_type::ping;
      m.target = dead.front();
      m.seq = ++seq_;
      send(out, dead.front(), std::move(m));
    }
  }

  if (join_seed_ && now >= join_retry_at_) {
    join_retry_at_ = now + opt_.probe_interval;
    message m;
    m.type = message_type::join;
    m.state = full_state();
    send(out, *join_seed_, std::move(m));
  }
  return out;
}

time_ms member_list::next_deadline() const {
  if (!started_) return std::numeric_limits<time_ms>::min();
  time_ms t = never;
  if (!leaving_) t = std::min(t, next_probe_);
  if (probe_) t = std::min(t, probe_->indirect_sent ? probe_->deadline : probe_->indirect_at);
  if (queued_ > 0) t = std::min(t, next_gossip_);
  if (!leaving_) t = std::min({t, next_push_pull_, next_reconnect_});
  for (const auto& r : relays_) t = std::min(t, r.nack_at);
  if (!suspicion_deadlines_.empty()) t = std::min(t, suspicion_deadlines_.top().first); // may be stale: early
  if (join_seed_) t = std::min(t, join_retry_at_);
  return t;
}

std::vector<outgoing> member_list::receive(const message& m, time_ms now) {
  start(now);
  std::vector<outgoing> out;
  if (m.from == self_) return out;
  for (const auto& u : m.gossip) apply(u, now);
  const bool probe_answer = probe_ && m.seq == probe_->seq && m.target == probe_->target;
  switch (m.type) {
  case message_type::ping:
    if (m.target == self_) {
      message a;
      a.type = message_type::ack;
      a.target = self_;
      a.seq = m.seq;
      a.t1 = m.t1; // the round trip's stamps, for the prober's clock offset (the transport adds t3)
      a.t2 = m.t2;
      send(out, m.from, std::move(a));
    }
    break;
  case message_type::ack: {
    for (auto it = pings_.begin(); it != pings_.end(); ++it)
      if (std::get<0>(*it) == m.seq && std::get<1>(*it) == m.from) {
        sample_rtt(m.from, now - std::get<2>(*it));
        pings_.erase(it);
        break;
      }
    if (probe_answer && m.from == probe_->target) probe_succeeded();
    const auto it = std::find_if(relays_.begin(), relays_.end(), [&](const relay& r) { return r.seq == m.seq && r.target == m.from; });
    if (it != relays_.end()) {
      message a;
      a.type = message_type::indirect_ack;
      a.target = it->target;
      a.seq = it->requester_seq;
      const node_id to = it->requester;
      relays_.erase(it);
      send(out, to, std::move(a));
    }
    if (const record* r = rec(m.from); r && r->info.state == member_state::dead && !leaving_) {
      // A member we hold dead answers (a reconnect ping, or a late ack): push-pull with it.
      message j;
      j.type = message_type::join;
      j.state = full_state();
      send(out, m.from, std::move(j));
    }
    break;
  }
  case message_type::ping_req:
    if (m.target == self_) { // asked to ping ourselves: we are evidently here
      message a;
      a.type = message_type::indirect_ack;
      a.target = self_;
      a.seq = m.seq;
      send(out, m.from, std::move(a));
    } else {
      relay r{++seq_, m.from, m.target, m.seq, now + scaled(opt_.probe_timeout)};
      relays_.push_back(r);
      message p;
      p.type = message_type::ping;
      p.target = m.target;
      p.seq = r.seq;
      send(out, m.target, std::move(p));
    }
    break;
  case message_type::indirect_ack:
    if (probe_answer) probe_succeeded();
    break;
  case message_type::nack:
    if (probe_answer) ++probe_->nacks;
    break;
  case message_type::join: {
    merge_state(m.state, m.from, now);
    message r;
    r.type = message_type::join_reply;
    r.state = full_state();
    send(out, m.from, std::move(r));
    break;
  }
  case message_type::join_reply:
    merge_state(m.state, m.from, now);
    join_seed_.reset();
    break;
  case message_type::gossip: break;
  }
  align_gossip(now);
  return out;
}

} // namespace ecove::gossip
