#include "actors/gossip/udp_node.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <optional>
#include <random>
#include <stdexcept>

namespace ecove::gossip {
namespace {

/// Tenths of a second since 2026-01-01 at `start_ns` (wall clock): a head start, so that a
/// restarted process usually starts above its predecessor. Nothing depends on it: a clock set
/// back (or a predecessor that refuted more than 10 times a second) only means the restarted
/// member refutes its former self's incarnation when the seed's join_reply names it, and the
/// runtime waits for that (joined()) before it tells the data server its incarnation. Fits 32
/// bits until 2039.
std::uint32_t first_incarnation(std::uint64_t start_ns) {
  constexpr std::uint64_t epoch_2026_ns = 1767225600ull * 1000000000ull;
  return static_cast<std::uint32_t>(start_ns > epoch_2026_ns ? (start_ns - epoch_2026_ns) / 100000000ull : 0);
}

constexpr std::size_t max_datagram = 64 * 1024; // bytes: the largest UDP payload, and more
constexpr time_ms max_poll_ms = 50;             // the thread looks at stop_/paused_ at least this often
constexpr int max_reads_per_wake = 256;         // datagrams drained before ticking again

std::int64_t steady_now_ns() {
  using namespace std::chrono;
  return duration_cast<nanoseconds>(steady_clock::now().time_since_epoch()).count();
}

std::int64_t wall_now_ns() {
  using namespace std::chrono;
  return duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count();
}

/// 16 random bits, never 0 (0 is what a sealer made with the bare node id carries).
std::uint16_t random_boot_id() {
  std::random_device rd;
  std::uint16_t b = 0;
  while (b == 0) b = static_cast<std::uint16_t>(rd());
  return b;
}

constexpr std::uint64_t id_bits = (std::uint64_t{1} << 48) - 1; // a node id's bits in a sealer's sender id
constexpr std::size_t max_pings_out = 1024;                    // pings awaiting an ack, for their t1

sockaddr_in sockaddr_of(node_id id) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(static_cast<std::uint32_t>(id >> 16));
  a.sin_port = htons(static_cast<std::uint16_t>(id));
  return a;
}

void drain(int fd) {
  std::uint64_t n;
  while (::read(fd, &n, sizeof n) > 0) {}
}

} // namespace

node_id address_id(std::uint32_t ipv4_host_order, std::uint16_t port) {
  return node_id{ipv4_host_order} << 16 | port;
}

node_id address_id(const std::string& dotted_ipv4, std::uint16_t port) {
  in_addr a{};
  const std::string& text = dotted_ipv4 == "localhost" ? std::string("127.0.0.1") : dotted_ipv4;
  if (::inet_pton(AF_INET, text.c_str(), &a) != 1)
    throw std::invalid_argument("not a dotted IPv4 address: '" + dotted_ipv4 + "'");
  return address_id(ntohl(a.s_addr), port);
}

std::string address_text(node_id id) {
  const auto ip = static_cast<std::uint32_t>(id >> 16);
  return std::to_string(ip >> 24) + "." + std::to_string(ip >> 16 & 0xff) + "." + std::to_string(ip >> 8 & 0xff) +
         "." + std::to_string(ip & 0xff) + ":" + std::to_string(id & 0xffff);
}

udp_node::bound udp_node::bind_udp(const std::string& host, std::uint16_t port) {
  const std::string where = host + ":" + std::to_string(port);
  node_id wanted;
  try {
    wanted = address_id(host, port);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("cannot bind " + where + ": " + e.what());
  }
  if (wanted >> 16 == 0) throw std::runtime_error("cannot bind " + where + ": the host must be a reachable address (it is the node id)");
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) throw std::runtime_error("cannot bind " + where + ": socket: " + std::strerror(errno));
  // Probes and acks are network control (DSCP CS6) and leave this host ahead of bulk data
  // (priority 6: band 0 of pfifo_fast / prio): a link saturated by the scene's transfer delays
  // or drops them less, so SWIM does not take a busy member for a dead one. Best effort.
  const int tos = 0xc0, priority = 6;
  (void)::setsockopt(fd, IPPROTO_IP, IP_TOS, &tos, sizeof tos);
  (void)::setsockopt(fd, SOL_SOCKET, SO_PRIORITY, &priority, sizeof priority); // after IP_TOS, which resets it
  sockaddr_in a = sockaddr_of(wanted);
  socklen_t len = sizeof a;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    const int err = errno;
    ::close(fd);
    throw std::runtime_error("cannot bind " + where + ": " + std::strerror(err));
  }
  return {fd, address_id(ntohl(a.sin_addr.s_addr), ntohs(a.sin_port))};
}

udp_node::udp_node(const security::keyring& keys, std::string host, std::uint16_t port, options opt,
                   std::uint64_t metadata, node_clocks clocks)
    : opt_(opt), steady_(clocks.steady ? std::move(clocks.steady) : std::function<std::int64_t()>(steady_now_ns)),
      boot_id_(random_boot_id()),
      incarnation_(static_cast<std::uint64_t>(clocks.wall ? clocks.wall() : wall_now_ns())),
      sock_(bind_udp(host, port)), id_(sock_.id),
      list_(id_, opt, incarnation_ ^ id_ ^ (std::uint64_t{boot_id_} << 48), first_incarnation(incarnation_)),
      sealer_(keys, id_ | std::uint64_t{boot_id_} << 48, incarnation_), opener_(keys) {
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) {
    ::close(sock_.fd);
    throw std::runtime_error("udp_node " + host + ":" + std::to_string(port) + ": eventfd: " + std::strerror(errno));
  }
  list_.set_metadata(metadata, now_ms());
}

udp_node::~udp_node() {
  stop_ = true;
  wake();
  if (thread_.joinable()) thread_.join();
  ::close(sock_.fd);
  ::close(wake_fd_);
}

void udp_node::start(std::function<void(const event&)> on_event) {
  on_event_ = std::move(on_event);
  thread_ = std::thread([this] { run(); });
}

void udp_node::wake() {
  const std::uint64_t one = 1;
  [[maybe_unused]] auto r = ::write(wake_fd_, &one, sizeof one);
}

void udp_node::join(const std::string& seed_host, std::uint16_t seed_port) {
  // A host name is resolved (first IPv4 address): members are named by address.
  std::string dotted = seed_host;
  if (in_addr a{}; seed_host != "localhost" && ::inet_pton(AF_INET, seed_host.c_str(), &a) != 1) {
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    addrinfo* found = nullptr;
    if (const int rc = ::getaddrinfo(seed_host.c_str(), nullptr, &hints, &found); rc != 0)
      throw std::invalid_argument("cannot resolve '" + seed_host + "': " + ::gai_strerror(rc));
    char text[INET_ADDRSTRLEN] = "";
    ::inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(found->ai_addr)->sin_addr, text, sizeof text);
    ::freeaddrinfo(found);
    dotted = text;
  }
  const node_id seed = address_id(dotted, seed_port);
  {
    std::lock_guard lock(mu_);
    list_.join(seed, now_ms());
    join_started_ = true;
  }
  wake();
}

void udp_node::set_metadata(std::uint64_t metadata) {
  {
    std::lock_guard lock(mu_);
    list_.set_metadata(metadata, now_ms());
  }
  wake();
}

void udp_node::leave() {
  {
    std::lock_guard lock(mu_);
    list_.leave(now_ms());
  }
  wake();
  // memberlist's Leave waits for its broadcast the same way. The bound only matters on a starved
  // host: gossip goes to gossip_nodes members a tick, so the limit is reached in a few ticks.
  const auto step = std::chrono::milliseconds(std::max<time_ms>(1, opt_.gossip_interval / 4));
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(25 * opt_.gossip_interval);
  while (std::chrono::steady_clock::now() < end) {
    {
      std::lock_guard lock(mu_);
      if (list_.leave_spread()) return;
    }
    std::this_thread::sleep_for(step);
  }
}

std::vector<member_info> udp_node::members() const {
  std::lock_guard lock(mu_);
  return list_.members();
}

bool udp_node::joined() const {
  std::lock_guard lock(mu_);
  return join_started_ && !list_.joining();
}

std::uint32_t udp_node::incarnation() const {
  std::lock_guard lock(mu_);
  return list_.find(id_)->incarnation;
}

std::optional<clock_estimate> udp_node::clock_offset(node_id member) const {
  if (member == id_) return clock_estimate{0, 0, 0, 0, 0};
  const std::int64_t now = steady_();
  std::lock_guard lock(mu_);
  return offsets_.estimate(member, now);
}

udp_node::counters udp_node::stats() const {
  std::lock_guard lock(mu_);
  counters c = counters_;
  c.drops = opener_.drops();
  return c;
}

void udp_node::pause(bool paused) {
  paused_ = paused;
  wake();
}

void udp_node::send_all(const std::vector<outgoing>& out) {
  const auto send_one = [&](message& m, node_id to_id) {
    // Stamped as late as can be: a round trip's delays then hold everything in between.
    if (m.type == message_type::ping) {
      m.t1 = steady_();
      if (pings_out_.size() >= max_pings_out) { // unanswered for 10 s: forgotten (all of them, if need be)
        std::erase_if(pings_out_, [&](const auto& kv) { return m.t1 - kv.second > 10'000'000'000; });
        if (pings_out_.size() >= max_pings_out) pings_out_.clear();
      }
      pings_out_[{to_id, m.seq}] = m.t1;
    } else if (m.type == message_type::ack) {
      m.t3 = steady_();
    }
    const std::vector<std::uint8_t> sealed = sealer_.seal(encode(m));
    const sockaddr_in to = sockaddr_of(to_id);
    // Best effort, like any UDP: a full buffer or an unreachable peer loses the datagram.
    if (::sendto(sock_.fd, sealed.data(), sealed.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) >= 0) {
      ++counters_.packets_out;
      counters_.bytes_out += sealed.size();
      counters_.largest_out = std::max<std::uint64_t>(counters_.largest_out, sealed.size());
    }
  };
  // Members' state per datagram of a split push-pull.
  const std::size_t per_part =
      std::max<std::size_t>(1, (opt_.max_packet_bytes - std::min(opt_.max_packet_bytes, header_bytes)) / update_bytes);
  for (const outgoing& o : out) {
    message m = o.msg;
    m.to = o.to;
    if (m.state.size() <= per_part) {
      send_one(m, o.to);
      continue;
    }
    // A push-pull too big for one datagram: parts of at most per_part members each.
    const std::size_t parts = (m.state.size() + per_part - 1) / per_part;
    if (parts > 0xffff) continue; // 3 million members: not a cluster
    m.seq = ++exchange_;
    m.parts = static_cast<std::uint16_t>(parts);
    const std::vector<member_update> state = std::move(m.state);
    for (std::size_t p = 0; p < parts; ++p) {
      m.part = static_cast<std::uint16_t>(p);
      m.state.assign(state.begin() + static_cast<std::ptrdiff_t>(p * per_part),
                     state.begin() + static_cast<std::ptrdiff_t>(std::min(state.size(), (p + 1) * per_part)));
      send_one(m, o.to);
    }
  }
}

std::optional<message> udp_node::reassemble(message m, time_ms now) {
  if (m.parts == 1) return m;
  std::erase_if(partials_, [&](const auto& kv) { return now - kv.second.first > 10'000; });
  const auto key = std::pair{m.from, m.seq};
  auto it = partials_.find(key);
  if (it == partials_.end()) {
    if (partials_.size() >= 16) // the oldest gives way
      partials_.erase(std::min_element(partials_.begin(), partials_.end(),
                                       [](const auto& a, const auto& b) { return a.second.first < b.second.first; }));
    it = partials_.emplace(key, partial{now, m, std::vector<std::vector<member_update>>(m.parts), 0}).first;
    it->second.whole.state.clear();
  }
  partial& p = it->second;
  if (p.parts.size() != m.parts || p.whole.type != m.type) { // not the same exchange: start over next time
    partials_.erase(it);
    return std::nullopt;
  }
  if (p.parts[m.part].empty() && !m.state.empty()) {
    p.parts[m.part] = std::move(m.state);
    ++p.have;
  }
  if (p.have < p.parts.size()) return std::nullopt;
  message whole = std::move(p.whole);
  for (auto& part : p.parts) whole.state.insert(whole.state.end(), part.begin(), part.end());
  whole.part = 0;
  whole.parts = 1;
  partials_.erase(it);
  return whole;
}

void udp_node::handle_datagram(std::span<const std::uint8_t> bytes, std::uint32_t src_ip, std::uint16_t src_port,
                               std::int64_t arrived_ns, std::vector<outgoing>& out) {
  const time_ms now = arrived_ns / 1'000'000;
  ++counters_.packets_in;
  counters_.bytes_in += bytes.size();
  const std::optional<security::opened> o = opener_.open(bytes); // counts its own drops
  if (!o) return;
  std::string why;
  std::optional<message> m = decode(o->plaintext, &why);
  if (!m) {
    ++counters_.undecodable;
    counters_.last_undecodable = std::move(why);
    return;
  }
  // The sealer must be the member the message speaks for (its sender id is the member's id
  // with the boot id above), and it must send from that member's address (the address replies
  // go to). A key holder could still lie; an outsider cannot.
  if ((o->sender & id_bits) != m->from || address_id(src_ip, src_port) != m->from) {
    ++counters_.spoofed;
    return;
  }
  if (m->to != id_) {
    ++counters_.misdirected;
    return;
  }
  if (m->type == message_type::ping) {
    m->t2 = arrived_ns; // echoed in the ack (member_list copies t1, t2)
  } else if (m->type == message_type::ack) {
    // Only an ack to a ping of ours, echoing the t1 we sent, is a round trip.
    if (const auto p = pings_out_.find({m->from, m->seq}); p != pings_out_.end() && p->second == m->t1) {
      pings_out_.erase(p);
      if (offsets_.add(m->from, {m->t1, m->t2, m->t3, arrived_ns})) ++counters_.round_trips;
      else ++counters_.bad_stamps;
    }
  }
  const std::optional<message> whole = reassemble(std::move(*m), now);
  if (!whole) return;
  std::vector<outgoing> replies = list_.receive(*whole, now);
  out.insert(out.end(), std::make_move_iterator(replies.begin()), std::make_move_iterator(replies.end()));
}

std::vector<event> udp_node::step(bool readable, std::vector<std::uint8_t>& buf) {
  std::lock_guard lock(mu_);
  std::vector<outgoing> out;
  for (int i = 0; readable && i < max_reads_per_wake; ++i) {
    sockaddr_in src{};
    socklen_t len = sizeof src;
    const ssize_t n = ::recvfrom(sock_.fd, buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(&src), &len);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      continue; // e.g. ECONNREFUSED left by an earlier send: nothing to read in it
    }
    handle_datagram({buf.data(), static_cast<std::size_t>(n)}, ntohl(src.sin_addr.s_addr), ntohs(src.sin_port),
                    steady_(), out);
  }
  const time_ms now = now_ms();
  if (now >= list_.next_deadline()) {
    std::vector<outgoing> timed = list_.tick(now);
    out.insert(out.end(), std::make_move_iterator(timed.begin()), std::make_move_iterator(timed.end()));
  }
  send_all(out);
  std::vector<event> events = list_.take_events();
  std::erase_if(events, [this](const event& e) { return e.node == id_; });
  return events;
}

void udp_node::run() {
  std::vector<std::uint8_t> buf(max_datagram);
  while (!stop_) {
    if (paused_) { // frozen: only the wake fd is watched, datagrams pile up in the socket buffer
      pollfd p{wake_fd_, POLLIN, 0};
      ::poll(&p, 1, static_cast<int>(max_poll_ms));
      drain(wake_fd_);
      continue;
    }
    time_ms deadline;
    {
      std::lock_guard lock(mu_);
      deadline = list_.next_deadline(); // INT64_MIN before the first tick: poll returns at once
    }
    const time_ms now = now_ms();
    const time_ms timeout = deadline <= now ? 0 : std::min(deadline - now, max_poll_ms);
    pollfd fds[2] = {{sock_.fd, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
    ::poll(fds, 2, static_cast<int>(timeout));
    if (fds[1].revents & POLLIN) drain(wake_fd_);
    if (stop_ || paused_) continue;
    // on_event runs without the lock (step() has released it), so it may call members() etc.
    for (const event& e : step(fds[0].revents & POLLIN, buf))
      if (on_event_) on_event_(e);
  }
}

} // namespace ecove::gossip
