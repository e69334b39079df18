#pragma once
/// The four roles of Figure 3.2 as CAF 0.17 actors. Each handler receives, asks a CAF-free
/// function what to do (token_logic, frame_assembler, scene_slicer, static_membership), and sends.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <caf/all.hpp>

#include "actors/cluster_config.hpp"
#include "actors/scene_slicer.hpp"

namespace ecove::gossip {
class udp_node;
}
namespace ecove::web {
class web_view;
}

namespace ecove::actors {

class peer_links;

/// How a run ended, filled in by the data server (rc 0: every frame written).
struct run_outcome {
  std::mutex mutex;
  int rc = -1;
  std::string message;
  void set(int code, std::string text) {
    std::lock_guard lock(mutex);
    if (rc < 0) {
      rc = code;
      message = std::move(text);
    }
  }
};

/// What an exception says, for a log line or an exit reason ("an unknown exception" if it is
/// not a std::exception).
std::string describe(const std::exception_ptr& e);

/// Who may join and in which running order (thesis 3.4, step 1), CAF-free. Peer IDs are given
/// in order of joining; only the configured agent names, each once.
class static_membership {
public:
  explicit static_membership(std::vector<std::string> agent_names) : expected_(std::move(agent_names)) {}
  /// The peer ID given to `name`, or a reason it is refused.
  struct verdict {
    bool accepted = false;
    std::uint32_t peer = 0;
    std::string reason;
  };
  verdict admit(const std::string& name);
  bool complete() const { return joined_.size() == expected_.size(); }
  const std::vector<std::string>& running_order() const { return joined_; }
  std::vector<std::string> missing() const;

private:
  std::vector<std::string> expected_, joined_;
};

/// Data server: serves `s` (loaded here) to the agents named in `config`, dispatches each frame's
/// viewpoint and ends the run (outcome) when the last frame is written or anything fails.
/// `gossip_id`: this node's member on the overlay (0: none), named as the clock of dispatch times.
/// Standbys (issue 16): with `standby`, it loads nothing from the primary but its state
/// (ds_replica, after a standby_of names the primary), refuses joins, and takes over when the
/// primary goes (its connection, or `overlay` declaring it dead). A primary that sees a data
/// server of a higher term alive steps down: outcome stepped_down_rc, the message that one's
/// address. `overlay` (null: one process, no standbys) carries the term; `name`: this node's.
data_server_actor spawn_data_server(caf::actor_system& sys, std::shared_ptr<const scene> s, const cluster_config& config,
                             std::shared_ptr<run_outcome> outcome, std::uint64_t gossip_id = 0,
                             std::shared_ptr<gossip::udp_node> overlay = nullptr, const std::string& name = "ds",
                             bool standby = false);
/// A data server's outcome when it stepped down for one of a higher term (its node rejoins as a standby).
inline constexpr int stepped_down_rc = -2;

/// Agent (detached: it owns an EGL context on its own thread). It does nothing until it is sent
/// the data server's handle (a data_server_actor message): then it joins as `name`. `ended` (may be
/// null) is set when the run is over for this node: rc 0 when the data server ended it, 1 with
/// the reason when the data server refused it for good or the agent failed (an exception, named);
/// left unset when the agent lost the data server while the run goes on (frozen, evicted). A
/// refusal that may pass is retried, 0.5 s later and then twice as late each time, up to 8 s. `overlay`
/// (null in one process) is this node's gossip member: the agent announces its owner-set version
/// there and hears of its buddy's (gossip_event messages from the node's gossip thread). `links`
/// (null in one process) opens the direct links to the next agent and the compositor for each
/// ring it enters (peer_links.hpp). `reconnect` (empty: none) is called when the data server goes
/// down while the cluster has standbys: the agent keeps its sets and waits for the node to send
/// it the handle of the data server that took over, then rejoins it saying what it holds.
agent_actor spawn_agent(caf::actor_system& sys, const std::string& name,
                       std::shared_ptr<run_outcome> ended = nullptr,
                       std::shared_ptr<gossip::udp_node> overlay = nullptr,
                       std::shared_ptr<peer_links> links = nullptr,
                       std::function<void()> reconnect = {});

/// Compositor (detached: with config.reference it renders the single-node reference of
/// `reference_scene`, which may then not be null). Joins when sent the data server's handle;
/// `gossip_id` is its node's member on the overlay (0: none), so the data server can watch it.
/// `ended` (may be null): set to 1 with the reason when the data server refused it or it failed.
/// `overlay` (null in one process): this node's gossip member, whose clock offsets convert the
/// dispatch and send times of other processes to this one's clock (CLT, latency in stats.json).
/// `web` (may be null): the node's live view; every written frame goes to it, its viewers'
/// inputs go to the data server, and the ring and its membership events to its panel.
/// `reconnect`: as spawn_agent's; the compositor rejoins saying how many frames it has written.
/// `standby` (issue 16): it registers as a standby compositor, keeps every written frame's
/// stats entry (frame_done from the data server) and composites once a frame_plan comes.
compositor_actor spawn_compositor(caf::actor_system& sys, const std::string& name, const cluster_config& config,
                            std::shared_ptr<const scene> reference_scene, std::uint64_t gossip_id = 0,
                            std::shared_ptr<run_outcome> ended = nullptr,
                            std::shared_ptr<const gossip::udp_node> overlay = nullptr,
                            std::shared_ptr<web::web_view> web = nullptr, std::function<void()> reconnect = {},
                            bool standby = false);

/// Buddy monitor of peer `watcher`: watches `buddy` (peer `buddy_peer`, gossip member
/// `buddy_gossip`, 0: none) through the overlay (gossip_event failed/left, forwarded by the
/// agent) and CAF's down_msg, and tells `agent` and `data_server` (buddy_down) when it goes;
/// stops on stop_atom.
buddy_monitor_actor spawn_buddy_monitor(caf::actor_system& sys, agent_actor agent, data_server_actor data_server,
                                        std::uint32_t version, std::uint32_t watcher, std::uint32_t buddy_peer, agent_actor buddy,
                                        std::uint64_t buddy_gossip);

} // namespace ecove::actors
