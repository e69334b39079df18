#pragma once
/// Connections between nodes as CAF's middleman sees them: each is one end of an in-process
/// loopback pair whose other end a sealed tunnel serves (security/sealed_tunnel.hpp), handed to
/// the BASP broker as if it had accepted or opened it itself.

#include <chrono>
#include <cstdint>
#include <set>
#include <string>

#include <caf/all.hpp>

#include "actors/messages.hpp"
#include "actors/security/sealed_tunnel.hpp"

namespace ecove::actors {

/// In the role of server: the BASP broker greets the node behind `fd` with `published` and
/// `interface` (the message signatures it accepts, by their registered names).
void accept_connection(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port, caf::strong_actor_ptr published,
                       std::set<std::string> interface);

/// The data server, with its own interface.
inline void accept_connection(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port,
                              const data_server_actor& published) {
  accept_connection(sys, std::move(fd), port, caf::actor_cast<caf::strong_actor_ptr>(published),
                    sys.message_types<data_server_actor>());
}

/// What a node published, as the BASP handshake over one connection gave it.
struct published_actor {
  caf::strong_actor_ptr whom;
  std::set<std::string> interface;
};

/// In the role of client: the actor the node behind `fd` published with its interface, or an
/// error saying why not (within `timeout`). If this node has a direct connection to that node
/// already, CAF keeps the first one and closes this one, after the handshake: still a success.
caf::expected<published_actor> connect_published(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port,
                                                 std::chrono::milliseconds timeout);

/// In the role of client: the data server the node behind `fd` published, or an error saying
/// why not (within `timeout`). One whose interface differs from this build's (another ecove
/// version) is refused with sec::unexpected_actor_messaging_interface, its context naming the
/// signatures that differ.
caf::expected<data_server_actor> connect_over(caf::actor_system& sys, security::socket_fd fd, std::uint16_t port,
                                              std::chrono::milliseconds timeout);

/// What two interfaces do not share, one "; "-separated item per signature ("not accepted
/// there: X", "unknown here: Y"); empty when they are equal.
std::string interface_difference(const std::set<std::string>& ours, const std::set<std::string>& theirs);

} // namespace ecove::actors
