// The member list's wire format (encode, decode; layout in membership.hpp) and its names.
#include "actors/gossip/membership.hpp"

#include <string>

#include "geometry/byte_io.hpp"

namespace ecove::gossip {
namespace {

void put_update(ecove::bytes::writer& w, const member_update& u) {
  w.put(static_cast<std::uint8_t>(u.state));
  w.put(u.node);
  w.put(u.incarnation);
  w.put(u.owner_set_version);
  w.put(u.from);
}
} // namespace

const char* to_string(member_state s) {
  switch (s) {
  case member_state::alive: return "alive";
  case member_state::suspect: return "suspect";
  case member_state::dead: return "dead";
  case member_state::left: return "left";
  }
  return "?";
}

const char* to_string(message_type t) {
  switch (t) {
  case message_type::ping: return "ping";
  case message_type::ack: return "ack";
  case message_type::ping_req: return "ping_req";
  case message_type::indirect_ack: return "indirect_ack";
  case message_type::nack: return "nack";
  case message_type::join: return "join";
  case message_type::join_reply: return "join_reply";
  case message_type::gossip: return "gossip";
  }
  return "?";
}

const char* to_string(event::kind k) {
  switch (k) {
  case event::joined: return "joined";
  case event::suspected: return "suspected";
  case event::alive: return "alive";
  case event::failed: return "failed";
  case event::left: return "left";
  case event::metadata_changed: return "metadata_changed";
  }
  return "?";
}

options options::lan() { return options{}; }

options options::fast() {
  options o;
  o.probe_interval = 100;
  o.probe_timeout = 40;
  o.suspicion_mult = 2;
  o.suspicion_max_timeout_mult = 4;
  // One accuser alone waits max: on a LAN at 20 ms, 0.5% loss, a data server whose link was full
  // of scene parts suspected an agent and, with min from the start (0.23 s), declared it dead
  // before its refutation came back (1 run in 6). A second accuser brings it to min.
  o.suspicion_confirmations = 1;
  o.gossip_interval = 20;
  o.gossip_to_the_dead = 3000;
  o.push_pull_interval = 2000;
  o.reconnect_interval = 1000;
  return o;
}
// ------------------------------------------------------------------------------------ wire

std::size_t encoded_size(const message& m) { return header_bytes + update_bytes * (m.state.size() + m.gossip.size()); }

std::vector<std::uint8_t> encode(const message& m) {
  std::vector<std::uint8_t> b;
  b.reserve(encoded_size(m));
  ecove::bytes::writer w(b);
  w.put(wire_version);
  w.put(static_cast<std::uint8_t>(m.type));
  w.put(m.from);
  w.put(m.to);
  w.put(m.target);
  w.put(m.seq);
  w.put(m.part);
  w.put(m.parts);
  w.put(static_cast<std::uint32_t>(m.state.size()));
  w.put(static_cast<std::uint32_t>(m.gossip.size()));
  w.put(m.t1);
  w.put(m.t2);
  w.put(m.t3);
  for (const auto& u : m.state) put_update(w, u);
  for (const auto& u : m.gossip) put_update(w, u);
  return b;
}

std::optional<message> decode(std::span<const std::uint8_t> bytes, std::string* why) {
  const auto refuse = [&](std::string reason) -> std::optional<message> {
    if (why) *why = std::move(reason);
    return std::nullopt;
  };
  if (bytes.size() < header_bytes)
    return refuse(std::to_string(bytes.size()) + " bytes, shorter than the " + std::to_string(header_bytes) + "-byte header");
  ecove::bytes::reader r{bytes};
  if (const auto v = r.get<std::uint8_t>(); v != wire_version)
    return refuse("wire version " + std::to_string(v) + ", expected " + std::to_string(wire_version));
  const auto type = r.get<std::uint8_t>();
  if (type < static_cast<std::uint8_t>(message_type::ping) || type > static_cast<std::uint8_t>(message_type::gossip))
    return refuse("unknown message type " + std::to_string(type));
  message m;
  m.type = static_cast<message_type>(type);
  m.from = r.get<std::uint64_t>();
  m.to = r.get<std::uint64_t>();
  m.target = r.get<std::uint64_t>();
  m.seq = r.get<std::uint32_t>();
  m.part = r.get<std::uint16_t>();
  m.parts = r.get<std::uint16_t>();
  const bool push_pull = m.type == message_type::join || m.type == message_type::join_reply;
  if (m.parts == 0 || m.part >= m.parts) return refuse("part " + std::to_string(m.part) + " of " + std::to_string(m.parts));
  if (!push_pull && m.parts != 1) return refuse(std::string("a ") + to_string(m.type) + " in " + std::to_string(m.parts) + " parts");
  const std::uint64_t ns = r.get<std::uint32_t>(), ng = r.get<std::uint32_t>();
  m.t1 = r.get<std::int64_t>();
  m.t2 = r.get<std::int64_t>();
  m.t3 = r.get<std::int64_t>();
  if ((m.type != message_type::ack && (m.t2 != 0 || m.t3 != 0)) ||
      (m.type != message_type::ack && m.type != message_type::ping && m.t1 != 0))
    return refuse(std::string("clock stamps on a ") + to_string(m.type));
  // Exactly the announced updates, nothing after them: checked before anything is allocated.
  if (!r.ok() || (ns + ng) * update_bytes != r.remaining())
    return refuse(std::to_string(ns) + " + " + std::to_string(ng) + " updates announced, " + std::to_string(r.remaining()) +
                  " bytes follow the header (" + std::to_string(update_bytes) + " each)");
  auto read_updates = [&](std::uint64_t n, std::vector<member_update>& out) {
    out.reserve(n);
    for (std::uint64_t i = 0; i < n; ++i) {
      member_update u;
      const auto s = r.get<std::uint8_t>();
      if (s > static_cast<std::uint8_t>(member_state::left)) return false;
      u.state = static_cast<member_state>(s);
      u.node = r.get<std::uint64_t>();
      u.incarnation = r.get<std::uint32_t>();
      u.owner_set_version = r.get<std::uint64_t>();
      u.from = r.get<std::uint64_t>();
      out.push_back(u);
    }
    return r.ok();
  };
  if (!read_updates(ns, m.state) || !read_updates(ng, m.gossip)) return refuse("an update with an unknown member state");
  return m;
}

} // namespace ecove::gossip
