#include "actors/exit_words.hpp"
#include "actors/actors.hpp"
#include "actors/messages.hpp"
#include "actors/gossip/membership.hpp"

namespace ecove::actors {

buddy_monitor_actor spawn_buddy_monitor(caf::actor_system& sys, agent_actor agent, data_server_actor data_server,
                                        std::uint32_t version, std::uint32_t watcher, std::uint32_t buddy_peer, agent_actor buddy,
                                        std::uint64_t buddy_gossip) {
  return sys.spawn([=](buddy_monitor_actor::pointer self) -> buddy_monitor_actor::behavior_type {
    // Promise: one buddy_down per lost buddy, to both the agent and the data server, from
    // whichever evidence comes first: the overlay stops hearing it (SWIM declares it dead), or
    // CAF loses its connection.
    auto report = [=](std::string reason, bool by_gossip = false, std::uint32_t incarnation = 0) {
      buddy_down d{version, watcher, buddy_peer, std::move(reason), by_gossip, incarnation};
      self->send(agent, d);
      self->send(data_server, d);
      self->quit();
    };
    self->monitor(buddy);
    self->set_down_handler([=](caf::down_msg& msg) {
      if (msg.source == buddy.address()) report("connection lost: " + exit_in_words(msg.reason));
    });
    return {
        [=](gossip_event& e) {
          if (buddy_gossip == 0 || e.node != buddy_gossip) return;
          if (e.what == gossip::event::failed) report("gossip: declared dead (SWIM)", true, e.incarnation);
          else if (e.what == gossip::event::left) report("gossip: left the cluster", true, e.incarnation);
        },
        [=](stop_atom) { self->quit(); },
    };
  });
}

} // namespace ecove::actors
