#include "actors/actors.hpp"
#include "actors/messages.hpp"

namespace ecove::actors {

caf::actor spawn_buddy_monitor(caf::actor_system& sys, caf::actor agent, caf::actor data_server, std::uint32_t version,
                               std::uint32_t watcher, std::uint32_t buddy_peer, caf::actor buddy) {
  return sys.spawn([=](caf::event_based_actor* self) -> caf::behavior {
    self->monitor(buddy);
    self->set_down_handler([=](caf::down_msg& msg) {
      if (msg.source != buddy.address()) return;
      // Promise: one buddy_down per lost buddy, to both the agent and the data server.
      buddy_down d{version, watcher, buddy_peer, caf::to_string(msg.reason)};
      self->send(agent, d);
      self->send(data_server, d);
      self->quit();
    });
    return {[=](stop_atom) { self->quit(); }};
  });
}

} // namespace ecove::actors
