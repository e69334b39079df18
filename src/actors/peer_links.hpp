#pragma once
/// Direct connections between nodes, opened on demand: an agent links to its next agent (the
/// token, send turns and buddy-set pulls go that way) and to the compositor (sub-images), so
/// nothing is relayed through the data server's process. Each link is a sealed tunnel handed
/// to CAF's middleman as a BASP connection; once its handshake is done, BASP routes every
/// message for that node over it instead of through the data server's node.
///
/// A link stays open while both nodes live: CAF 0.17 destroys a node's proxies when its last
/// direct connection closes (their monitors get remote_link_unreachable), so closing one would
/// look like a death. A link that falls silent past the tunnel's bound is closed like any other.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <caf/all.hpp>

#include "actors/security/sealed_tunnel.hpp"

namespace ecove::actors {

class peer_links {
public:
  /// `self_id`: this node's gossip member id. `known`: members this node is connected to
  /// already (the data server's node): never linked again. `keys` must outlive this.
  peer_links(caf::actor_system& sys, const security::keyring& keys, std::uint64_t self_id,
             security::tunnel_limits limits, std::set<std::uint64_t> known);
  ~peer_links(); ///< stops the opener thread (after the attempt in progress) and closes every link
  peer_links(const peer_links&) = delete;
  peer_links& operator=(const peer_links&) = delete;

  /// `id` is linked already (the data server's node, once the node reached it): never linked again.
  void add_known(std::uint64_t id);

  /// Opens a link to each member of `ids` (gossip ids: IPv4 address and port) that has none open,
  /// skipping 0, this node and the known ones, in order, on the opener thread; then calls
  /// `done` there with "" or one "; "-separated line per link that could not be opened (the
  /// messages then take the data server's route, as before). Thread-safe; requests are served in
  /// order. A peer is given `timeout` for its tunnel and BASP handshakes.
  void ensure(std::vector<std::uint64_t> ids, std::chrono::milliseconds timeout, std::function<void(std::string)> done);

  /// The links' tunnels together.
  security::tunnel_counters counters() const;
  /// Links opened and attempts that failed so far.
  std::size_t opened() const;
  std::size_t failed() const;

private:
  struct request {
    std::vector<std::uint64_t> ids;
    std::chrono::milliseconds timeout;
    std::function<void(std::string)> done;
  };
  void serve();
  std::string open_one(std::uint64_t id, std::chrono::milliseconds timeout); ///< "" or why not

  caf::actor_system& sys_;
  const security::keyring& keys_;
  std::uint64_t self_;
  security::tunnel_limits limits_;
  std::set<std::uint64_t> known_;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::deque<request> queue_;
  bool stop_ = false;
  std::map<std::uint64_t, std::unique_ptr<security::tunnel_client>> clients_; ///< by gossip id
  security::tunnel_counters retired_; ///< of clients replaced after their link closed
  std::size_t opened_ = 0, failed_ = 0;
  std::thread thread_; ///< last: started once the rest exists
};

} // namespace ecove::actors
