#include "actors/peer_links.hpp"

#include "actors/messages.hpp"
#include "actors/middleman_link.hpp"
#include "actors/gossip/udp_node.hpp"

namespace ecove::actors {

namespace {
/// A gossip id is ipv4 << 16 | port (gossip::address_id).
std::uint16_t port_of(std::uint64_t id) { return static_cast<std::uint16_t>(id & 0xffff); }
} // namespace

peer_links::peer_links(caf::actor_system& sys, const security::keyring& keys, std::uint64_t self_id,
                       security::tunnel_limits limits, std::set<std::uint64_t> known)
    : sys_(sys), keys_(keys), self_(self_id), limits_(std::move(limits)), known_(std::move(known)),
      thread_([this] { serve(); }) {}

peer_links::~peer_links() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void peer_links::add_known(std::uint64_t id) {
  std::lock_guard lock(mu_);
  known_.insert(id);
}

void peer_links::ensure(std::vector<std::uint64_t> ids, std::chrono::milliseconds timeout,
                        std::function<void(std::string)> done) {
  {
    std::lock_guard lock(mu_);
    queue_.push_back({std::move(ids), timeout, std::move(done)});
  }
  wake_.notify_all();
}

void peer_links::serve() {
  for (;;) {
    request r;
    {
      std::unique_lock lock(mu_);
      wake_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      r = std::move(queue_.front());
      queue_.pop_front();
    }
    std::string failures;
    for (std::uint64_t id : r.ids) {
      if (const std::string why = open_one(id, r.timeout); !why.empty()) failures += (failures.empty() ? "" : "; ") + why;
      std::lock_guard lock(mu_);
      if (stop_) return;
    }
    if (r.done) r.done(failures);
  }
}

std::string peer_links::open_one(std::uint64_t id, std::chrono::milliseconds timeout) {
  security::tunnel_client* client = nullptr;
  const std::string where = gossip::address_text(id);
  {
    std::lock_guard lock(mu_);
    if (id == 0 || id == self_ || known_.count(id)) return "";
    auto& c = clients_[id];
    if (c && c->open_connections() > 0) return ""; // linked, and the link lives
    if (c) retired_ += c->counters();              // its link closed: that peer may be a new process
    c = std::make_unique<security::tunnel_client>(keys_, self_, where.substr(0, where.rfind(':')), port_of(id), limits_);
    client = c.get(); // only this thread replaces clients_ entries
  }
  auto fail = [&](std::string why) {
    std::lock_guard lock(mu_);
    ++failed_;
    return "no direct link to " + where + ": " + why;
  };
  security::socket_fd fd = client->open();
  if (!fd.valid()) return fail(client->last_error());
  auto p = connect_published(sys_, std::move(fd), port_of(id), timeout);
  if (!p) return fail("the middleman's handshake failed: " + sys_.render(p.error()));
  if (p->interface != sys_.message_types<agent_actor>() && p->interface != sys_.message_types<compositor_actor>())
    return fail("it accepts other messages than this build's agents and compositors (another ecove version?): " +
                interface_difference(sys_.message_types<agent_actor>(), p->interface));
  std::lock_guard lock(mu_);
  ++opened_;
  return "";
}

security::tunnel_counters peer_links::counters() const {
  std::lock_guard lock(mu_);
  security::tunnel_counters out = retired_;
  for (const auto& [id, c] : clients_)
    if (c) out += c->counters();
  return out;
}

std::size_t peer_links::opened() const {
  std::lock_guard lock(mu_);
  return opened_;
}

std::size_t peer_links::failed() const {
  std::lock_guard lock(mu_);
  return failed_;
}

} // namespace ecove::actors
