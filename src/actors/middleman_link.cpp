#include "actors/middleman_link.hpp"

#include <caf/io/all.hpp>
#include <caf/io/basp_broker.hpp>
#include <caf/io/network/default_multiplexer.hpp>

namespace ecove::actors {

std::string interface_difference(const std::set<std::string>& ours, const std::set<std::string>& theirs) {
  std::string out;
  for (const auto& s : ours)
    if (!theirs.count(s)) out += (out.empty() ? "" : "; ") + ("not accepted there: " + s);
  for (const auto& s : theirs)
    if (!ours.count(s)) out += (out.empty() ? "" : "; ") + ("unknown here: " + s);
  return out;
}

void accept_connection(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port, caf::strong_actor_ptr published,
                       std::set<std::string> interface) {
  auto& mm = sys.middleman();
  auto basp = mm.named_broker<caf::io::basp_broker>(caf::atom("BASP"));
  auto scribe = mm.backend().new_scribe(fd.release());
  caf::anon_send(basp, caf::publish_atom_v, std::move(scribe), port, std::move(published), std::move(interface));
}

caf::expected<published_actor> connect_published(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port,
                                                 std::chrono::milliseconds timeout) {
  auto& mm = sys.middleman();
  auto basp = mm.named_broker<caf::io::basp_broker>(caf::atom("BASP"));
  auto scribe = mm.backend().new_scribe(fd.release());
  caf::scoped_actor self{sys};
  caf::expected<published_actor> out{caf::sec::cannot_connect_to_node};
  self->request(basp, timeout, caf::connect_atom_v, std::move(scribe), port)
      .receive(
          [&](caf::node_id&, caf::strong_actor_ptr& whom, std::set<std::string>& interface) {
            if (!whom) out = caf::make_error(caf::sec::no_actor_published_at_port);
            else out = published_actor{std::move(whom), std::move(interface)};
          },
          [&](caf::error& e) { out = std::move(e); });
  return out;
}

caf::expected<data_server_actor> connect_over(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port,
                                              std::chrono::milliseconds timeout) {
  auto p = connect_published(sys, std::move(fd), port, timeout);
  if (!p) return std::move(p.error());
  const auto ours = sys.message_types<data_server_actor>();
  if (p->interface != ours)
    return caf::make_error(caf::sec::unexpected_actor_messaging_interface, interface_difference(ours, p->interface));
  return caf::actor_cast<data_server_actor>(p->whom);
}

} // namespace ecove::actors
