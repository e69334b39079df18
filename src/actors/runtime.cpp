#include "actors/runtime.hpp"

#include "actors/progress_report.hpp"
#include "actors/view_schedule.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <atomic>
#include <filesystem>
#include <functional>
#include <fstream>
#include <mutex>
#include <optional>
#include <vector>
#include <thread>

#include <caf/io/all.hpp>
#include <caf/io/basp_broker.hpp>
#include <caf/io/network/default_multiplexer.hpp>
#include <netdb.h>
#include <arpa/inet.h>
#include <unistd.h>

#include <set>

#include "actors/actors.hpp"
#include "actors/messages.hpp"
#include "actors/mesh_fetch.hpp"
#include "actors/middleman_link.hpp"
#include "actors/peer_links.hpp"
#include "actors/stop_signal.hpp"
#include "actors/web/web_view.hpp"
#include "actors/gossip/udp_node.hpp"
#include "actors/security/sealed_tunnel.hpp"

namespace ecove::actors {
namespace {

void configure(caf::actor_system_config& cfg, const cluster_config& c, bool network) {
  register_messages(cfg);
  cfg.set("scheduler.max-threads", static_cast<std::size_t>(c.threads));
  cfg.set("logger.console", caf::atom("none"));
  if (!network) return;
  cfg.load<caf::io::middleman>();
  cfg.set("middleman.workers", std::size_t{0});
  // Off: with CAF 0.17's automatic (direct) connections and heartbeats both on, a healthy peer
  // is sometimes reported unreachable during ring setup (2 of 8 four-agent runs here; 0 of 24
  // without). Agents open their direct links themselves, through sealed tunnels (peer_links).
  cfg.set("middleman.enable-automatic-connections", false);
  // CAF's heartbeats stay off: its 0.17 connection-timeout check counts a connection it opened
  // as silent since the epoch until the peer's first BASP byte, so at 20 ms one way it closed
  // every connection still in its handshake (agents never joined). Liveness is the sealed
  // tunnel's instead (tunnel_limits_of), and any byte counts: a long transfer keeps it up.
  cfg.set("middleman.heartbeat-interval", caf::timespan{0});
}

/// The tunnel's keepalives and silence bound from runtime.heartbeat_interval and
/// runtime.connection_timeout (0 interval: neither), and the BASP payload bound.
security::tunnel_limits tunnel_limits_of(const cluster_config& c) {
  security::tunnel_limits l;
  l.max_basp_payload = max_message_bytes;
  l.keepalive_ms = c.heartbeat_interval;
  l.min_silence_ms = c.connection_timeout;
  return l;
}

/// `shown`: the scene's name when not c.mesh (a standby's fetched copy keeps the cluster's name).
/// `web`: this node's live view, if it has one: it shows the stages' progress too.
std::shared_ptr<const scene> load_with_progress(const cluster_config& c, const std::string& who, const std::string& shown = {},
                                                const std::shared_ptr<web::web_view>& web = nullptr) {
  std::shared_ptr<scene> s;
  {
    progress_report report(who, [web](std::string json) {
      if (web) web->progress(std::move(json));
    });
    report("load", 0.0);
    s = std::make_shared<scene>(load_scene(c, [&](std::string_view stage, double f) { report(stage, f); }));
  }
  if (!shown.empty()) s->name = shown;
  std::cerr << who << ": " << s->name << ": " << s->mesh.faces.size() << " faces in " << s->data.fragments.size()
            << " fragments (load " << int(s->load_ms) << " ms, partition " << int(s->partition_ms) << " ms, normals and closure " << int(s->normals_ms) << " ms)" << std::endl;
  for (const auto& w : s->load_warnings) std::cerr << who << ": " << w << std::endl;
  if (const auto cull = choose_cull(c.cull, s->closure); !cull.note.empty()) std::cerr << who << ": " << cull.note << std::endl;
  return s;
}

run_result outcome_of(const std::shared_ptr<run_outcome>& o) {
  std::lock_guard lock(o->mutex);
  if (o->rc < 0) return {1, "the data server ended without an outcome"};
  return {o->rc, o->message};
}

} // namespace

/// The live view when web.serve is set (else null), its URL printed; std::runtime_error naming
/// the address when it cannot listen.
static std::shared_ptr<web::web_view> start_web_view(const cluster_config& c, const std::string& node) {
  if (c.serve.empty()) return nullptr;
  web::options o;
  o.address = parse_serve_address(c.serve);
  o.token = c.view_token;
  o.camera = c.camera;
  o.image = c.image;
  o.jpeg_quality = c.jpeg_quality;
  o.max_viewers = c.max_viewers;
  o.home = home_view(c);
  // What the page's panel shows before the ring says more (its faces).
  o.scene = {{"mesh", std::filesystem::path(c.mesh).filename().string()}, {"width", c.width}, {"height", c.height},
             {"agents", c.agents().size()}, {"frames", c.frames}};
  auto w = std::make_shared<web::web_view>(o);
  std::cerr << "node " << node << ": live view at " << w->url() << " (" << name_of(c.camera) << " camera)" << std::endl;
  return w;
}

run_result run_in_process(const cluster_config& c) {
  caf::actor_system_config cfg;
  configure(cfg, c, false);
  const auto& dsn0 = c.data_server();
  std::shared_ptr<web::web_view> web;
  try {
    web = start_web_view(c, c.compositor() ? c.compositor()->name : dsn0.name);
  } catch (const std::exception& e) {
    return {1, e.what()};
  }
  auto s = load_with_progress(c, "data server", {}, web);
  auto outcome = std::make_shared<run_outcome>();
  {
    caf::actor_system sys{cfg};
    const auto& dsn = c.data_server();
    auto ds = spawn_data_server(sys, s, c, outcome);
    stop_signal::set_handler([ds](int sig) { caf::anon_send(ds, stop_request{sig}); });
    const auto* comp = c.compositor();
    auto compositor = spawn_compositor(sys, comp ? comp->name : dsn.name, c, c.reference ? s : nullptr, 0, nullptr, nullptr, web);
    caf::anon_send(compositor, ds);
    for (const auto* a : c.agents()) caf::anon_send(spawn_agent(sys, a->name), ds);
    sys.await_all_actors_done();
  }
  stop_signal::set_handler({});
  return outcome_of(outcome);
}

namespace {

/// Replaces this process with a fresh run of the same command line, ECOVE_INCARNATION set.
[[noreturn]] void rejoin_as_fresh_process(int incarnation) {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> args;
  std::string arg;
  while (std::getline(in, arg, '\0')) args.push_back(arg);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::setenv("ECOVE_INCARNATION", std::to_string(incarnation).c_str(), 1);
  std::fflush(stdout);
  std::cerr.flush();
  ::execv("/proc/self/exe", argv.data());
  std::cerr << "cannot restart this node: execv failed\n";
  std::_Exit(1);
}

[[noreturn]] void end_process(const run_result& r, const std::string& who) {
  if (r.rc != 0) std::cerr << who << ": error: " << r.message << "\n";
  std::fflush(stdout);
  std::cerr.flush();
  std::_Exit(r.rc);
}

/// Everything a node says to other nodes goes through here, sealed with the cluster key: its
/// gossip member (UDP, one sealed datagram per message) and its TCP links (CAF's middleman
/// neither listens nor connects: each of its connections is one end of a loopback pair whose
/// other end a sealed tunnel pipes to the other node).
struct node_links {
  security::keyring keys;
  std::shared_ptr<gossip::udp_node> overlay;
  std::unique_ptr<security::tunnel_server> server;
  std::unique_ptr<security::tunnel_client> to_data_server;
  std::shared_ptr<peer_links> peers; ///< an agent's direct links to its next agent and the compositor

  explicit node_links(security::keyring k) : keys(std::move(k)) {}

  /// One line for the node's log: what its seals let in and kept out.
  std::string report() const {
    security::drop_counts d;
    std::uint64_t accepted = 0, refused = 0, broken = 0, turned_away = 0, oversized = 0, silenced = 0;
    std::uint64_t sealed_in = 0, sealed_out = 0;
    double rtt_max = 0.0;
    security::tunnel_counters t;
    if (server) t += server->counters();
    if (to_data_server) t += to_data_server->counters();
    if (peers) t += peers->counters();
    accepted = t.accepted, refused = t.refused, broken = t.broken, turned_away = t.turned_away;
    oversized = t.oversized, silenced = t.silenced, rtt_max = t.rtt_ms_max;
    sealed_in = t.bytes_sealed_in, sealed_out = t.bytes_sealed_out;
    d += t.drops;
    std::string out = "sealed links: " + std::to_string(accepted) + " accepted, " + std::to_string(refused) +
                      " refused, " + std::to_string(broken) + " broken, " + std::to_string(turned_away) +
                      " turned away, " + std::to_string(oversized) + " oversized, " + std::to_string(silenced) +
                      " silent (longest handshake round trip " + std::to_string(int(std::ceil(rtt_max))) + " ms; " +
                      std::to_string(sealed_in) + " bytes in, " + std::to_string(sealed_out) + " out)";
    if (peers)
      out += "; direct links: " + std::to_string(peers->opened()) + " opened, " + std::to_string(peers->failed()) + " failed";
    for (const std::string& e : {server ? server->last_error() : std::string(),
                                 to_data_server ? to_data_server->last_error() : std::string()})
      if (!e.empty()) out += " (latest: " + e + ")";
    if (overlay) {
      const auto g = overlay->stats();
      out += "; gossip: " + std::to_string(g.packets_in) + " packets in, " + std::to_string(g.packets_out) + " out, " +
             std::to_string(g.undecodable) + " undecodable, " + std::to_string(g.spoofed) + " spoofed, " +
             std::to_string(g.misdirected) + " misdirected";
      d += g.drops;
    }
    out += "; dropped " + std::to_string(d.total());
    for (auto r : security::all_drop_reasons)
      if (d.of(r)) out += std::string(" ") + security::to_string(r) + "=" + std::to_string(d.of(r));
    return out;
  }
};

security::keyring load_keys(const cluster_config& c) {
  const std::string file = c.resolved_key_file();
  std::error_code ec;
  if (!std::filesystem::exists(file, ec))
    throw security::key_error(c.source + ": runtime.key_file: no cluster key at " + file +
                              " (every node needs the same one: `ecove keygen --out " + file + "`, then copy it to each node)");
  security::keyring keys(security::cluster_key::from_file(file));
  for (const auto& f : c.accept_key_files) keys.accept(security::cluster_key::from_file(c.resolved_key_file(f)));
  return keys;
}

gossip::options gossip_options(const cluster_config& c) {
  return c.gossip == gossip_profile::lan ? gossip::options::lan() : gossip::options::fast();
}

/// "hh:mm:ss.mmm" (UTC) of a wall-clock time: log lines of several hosts line up.
std::string time_of_day(std::int64_t ns) {
  const std::int64_t ms = ns / 1'000'000 % (24 * 3600 * 1000);
  char out[48]; // 12 used; room for what the compiler cannot rule out (a negative ns)
  std::snprintf(out, sizeof out, "%02d:%02d:%02d.%03d", int(ms / 3'600'000), int(ms / 60'000 % 60), int(ms / 1000 % 60),
                int(ms % 1000));
  return out;
}

/// Starts the node's gossip thread; events go to `deliver` (may be empty) and failures to the log.
void start_gossip(gossip::udp_node& g, std::function<void(gossip_event)> deliver, const std::string& name) {
  g.start([deliver = std::move(deliver), name](const gossip::event& e) {
    const std::int64_t now = wall_ns();
    if (e.what != gossip::event::metadata_changed)
      std::cerr << "node " << name << ": gossip: " << gossip::address_text(e.node) << " " << gossip::to_string(e.what)
                << " (incarnation " << e.incarnation << ") at " << time_of_day(now) << std::endl;
    if (deliver) deliver(gossip_event{static_cast<std::uint8_t>(e.what), e.node, e.owner_set_version, e.incarnation, now});
  });
}

/// Gossip events for one actor.
template <class Handle> std::function<void(gossip_event)> to_actor(Handle h) {
  return [h](gossip_event e) { caf::anon_send(h, std::move(e)); };
}

struct address {
  std::string host;
  std::uint16_t port = 0;
};

/// The IPv4 addresses (dotted) of the config's hosts, resolved once.
std::set<std::string> configured_addresses(const cluster_config& c) {
  std::set<std::string> out;
  for (const auto& n : c.nodes) {
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    if (::getaddrinfo(n.host.c_str(), nullptr, &hints, &found) != 0) continue;
    for (addrinfo* a = found; a; a = a->ai_next) {
      char text[INET_ADDRSTRLEN] = "";
      ::inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(a->ai_addr)->sin_addr, text, sizeof text);
      out.insert(text);
    }
    ::freeaddrinfo(found);
  }
  return out;
}

/// The data server's tunnel admits connections only from the config's hosts and from the
/// overlay's members (whose gossip is sealed): a host that is neither gets no thread and no
/// byte, so keyless connections from elsewhere cannot crowd out the handshake budgets.
security::tunnel_limits server_limits(const cluster_config& c, std::shared_ptr<const gossip::udp_node> overlay) {
  security::tunnel_limits l = tunnel_limits_of(c);
  l.admit = [hosts = configured_addresses(c), overlay = std::move(overlay)](const std::string& ip) {
    if (hosts.count(ip)) return true;
    for (const auto& m : overlay->members()) {
      const std::string text = gossip::address_text(m.id);
      if (text.compare(0, text.rfind(':'), ip) == 0) return true;
    }
    return false;
  };
  return l;
}

/// The data server's address: from the config, or (a node started with only a seed) from the
/// overlay, where the data server's member carries the data-server role.
/// The data server to connect to: the config's primary, or (from_overlay) the alive data-server
/// member of the overlay with the highest term, waited for until `deadline`; `fallback`: the
/// config's primary once `deadline` passes with none in sight (nullopt: no fallback).
std::optional<address> find_data_server(const cluster_config& c, const gossip::udp_node& g, bool from_overlay,
                                        std::chrono::steady_clock::time_point deadline, bool fallback = false) {
  if (!from_overlay) return address{c.data_server().host, c.data_server().port};
  for (;;) {
    if (const auto ds = gossip::data_servers_by_term(g.members()); !ds.empty()) {
      const std::string text = gossip::address_text(ds.front().id);
      const auto colon = text.rfind(':');
      return address{text.substr(0, colon), static_cast<std::uint16_t>(std::stoi(text.substr(colon + 1)))};
    }
    if (std::chrono::steady_clock::now() > deadline)
      return fallback ? std::optional<address>(address{c.data_server().host, c.data_server().port}) : std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

/// "host:port" split; nullopt unless the port is 1..65535.
std::optional<address> parse_address(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return std::nullopt;
  char* end = nullptr;
  const unsigned long port = std::strtoul(text.c_str() + colon + 1, &end, 10);
  if (colon + 1 == text.size() || *end != '\0' || port == 0 || port > 65535) return std::nullopt;
  return address{text.substr(0, colon), static_cast<std::uint16_t>(port)};
}

/// After the data server's loss in a cluster with standbys (issue 16): finds the data server
/// that acts now and hands its handle to the node's agent or compositor, which rejoins it.
struct reconnector {
  caf::actor_system& sys;
  node_links& links;
  const cluster_config& c;
  std::string name, who;
  caf::actor target;  ///< the agent or compositor
  bool agent_node = false;
  std::mutex mutex;
  address current;    ///< the data server it is connected to
  std::vector<std::unique_ptr<security::tunnel_client>> clients; ///< kept: their connections are the links

  /// Where to look, best first: the overlay's data servers by term (highest first), then the
  /// config's standbys and primary; never the one just lost.
  std::vector<address> candidates(const address& lost) const {
    std::vector<address> out;
    const auto add = [&](address a) {
      if (a.host == "localhost") a.host = "127.0.0.1";
      if (a.host == lost.host && a.port == lost.port) return;
      for (const auto& o : out)
        if (o.host == a.host && o.port == a.port) return;
      out.push_back(a);
    };
    for (const auto& m : gossip::data_servers_by_term(links.overlay->members()))
      if (auto a = parse_address(gossip::address_text(m.id))) add(*a);
    for (const auto* n : c.standby_data_servers()) add({n->host, n->port});
    add({c.data_server().host, c.data_server().port});
    return out;
  }

  void start() {
    std::thread([this] {
      address lost;
      {
        std::lock_guard lock(mutex);
        lost = current;
      }
      const auto deadline = std::chrono::steady_clock::now() +
                            std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(c.startup_timeout));
      std::cerr << "node " << name << ": the data server at " << lost.host << ":" << lost.port
                << " is gone; looking for the one that takes over" << std::endl;
      const auto started = std::chrono::steady_clock::now();
      // While the lost one is alive on the overlay and no other data server acts, it may be this
      // node that was cut off (frozen, say), not the data server: after `grace`, rejoin it as a
      // fresh process, as without standbys.
      const auto grace = std::chrono::seconds(c.gossip == gossip_profile::lan ? 20 : 3);
      const std::uint64_t lost_id = gossip::address_id(lost.host, lost.port);
      for (;;) {
        bool lost_alive = false, other_acts = false;
        for (const auto& m : links.overlay->members()) {
          if (m.state != gossip::member_state::alive || gossip::role_of(m.owner_set_version) != gossip::role::data_server) continue;
          (m.id == lost_id ? lost_alive : other_acts) = true;
        }
        if (lost_alive && !other_acts) {
          if (std::chrono::steady_clock::now() - started > grace) {
            std::cerr << "node " << name << ": the data server at " << lost.host << ":" << lost.port
                      << " is still alive and no other took over: this node was cut off; rejoining" << std::endl;
            // An agent leaves the run unended (the node rejoins); a compositor ends.
            if (agent_node) caf::anon_send(target, evicted_atom::value);
            else caf::anon_send(target, stop_atom::value);
            return;
          }
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          continue;
        }
        for (const auto& a : candidates(lost)) {
          auto client = std::make_unique<security::tunnel_client>(links.keys, links.overlay->id(), a.host, a.port, tunnel_limits_of(c));
          auto fd = client->open();
          if (!fd.valid()) continue;
          auto ds = connect_over(sys, std::move(fd), a.port, std::chrono::seconds(5));
          if (!ds) continue;
          if (links.peers) links.peers->add_known(gossip::address_id(a.host, a.port));
          {
            std::lock_guard lock(mutex);
            current = a;
            clients.push_back(std::move(client));
          }
          std::cerr << "node " << name << ": reconnected to the data server at " << a.host << ":" << a.port << std::endl;
          caf::anon_send(target, *ds);
          return;
        }
        if (std::chrono::steady_clock::now() > deadline)
          end_process({1, "node " + name + ": no data server took over within " + std::to_string(int(c.startup_timeout)) +
                              " s (runtime.startup_timeout)"},
                      who);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    }).detach();
  }
};

/// Ends the process itself once its actor_system exists (see run_node_and_exit).
[[noreturn]] void run_node(const cluster_config& c, const std::string& name, const std::optional<std::string>& seed,
                           const std::string& who) {
  const node_config& me = c.node(name);
  caf::actor_system_config cfg;
  configure(cfg, c, true);
  auto outcome = std::make_shared<run_outcome>();
  const std::string where = me.host + ":" + std::to_string(me.port);
  node_links links(load_keys(c));
  auto fail = [&](std::string why) { end_process({1, "node " + name + ": " + std::move(why)}, who); };
  // A standby data server (issue 16): any data-server node after the first, or the first one
  // itself after it stepped down for a standby that took over (ECOVE_STANDBY_OF: that one).
  const char* standby_env = std::getenv("ECOVE_STANDBY_OF");
  const bool standby = me.has(node_role::data_server) && (&me != &c.data_server() || (standby_env && *standby_env));
  const std::uint8_t role = standby                         ? gossip::role::standby
                            : me.has(node_role::data_server) ? gossip::role::data_server
                            : me.has(node_role::agent)     ? gossip::role::agent
                                                  : gossip::role::compositor;
  try {
    links.overlay = std::make_shared<gossip::udp_node>(links.keys, me.host, me.port, gossip_options(c), gossip::pack_metadata(role, 0));
  } catch (const std::exception& e) {
    fail("cannot listen on " + where + " (UDP, gossip; port in use?): " + e.what());
  }
  // web.serve is for the compositor's node; the others ignore it (node_command refuses --serve there).
  bool standby_compositor = false; // a compositor node after the first (issue 16)
  for (const auto* n : c.standby_compositors()) standby_compositor |= n == &me;
  std::shared_ptr<web::web_view> web;
  if (me.has(node_role::compositor) && !standby_compositor) try {
    web = start_web_view(c, name);
  } catch (const std::exception& e) {
    fail(e.what());
  }
  // The scene as this node reads it: its own mesh path (node.mesh) in place of scene.mesh.
  cluster_config mine = c.as_seen_by(me);
  std::shared_ptr<const scene> s;
  if ((me.has(node_role::data_server) && !standby) || (me.has(node_role::compositor) && c.reference))
    s = load_with_progress(mine, name, c.mesh, web);
  caf::actor_system sys{cfg};
  if (me.has(node_role::data_server)) {
    // A standby first reaches the primary (retrying until runtime.startup_timeout), then loads
    // the primary's mesh: its own copy when the digests agree, else fetched (mesh_fetch.hpp).
    std::optional<data_server_actor> primary_handle;
    std::string primary_text;
    if (standby) {
      const auto& p = c.data_server();
      const auto primary = standby_env && *standby_env ? parse_address(standby_env) : std::optional<address>(address{p.host, p.port});
      if (!primary) fail(std::string("ECOVE_STANDBY_OF=") + standby_env + " is not HOST:PORT");
      primary_text = primary->host + ":" + std::to_string(primary->port);
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                                   std::chrono::duration<double>(c.startup_timeout));
      links.to_data_server = std::make_unique<security::tunnel_client>(links.keys, links.overlay->id(), primary->host,
                                                                       primary->port, tunnel_limits_of(c));
      while (!primary_handle) {
        if (auto fd = links.to_data_server->open(); fd.valid())
          if (auto h = connect_over(sys, std::move(fd), primary->port, std::chrono::seconds(10))) primary_handle = *h;
        if (primary_handle) break;
        if (std::chrono::steady_clock::now() > deadline)
          fail("no primary data server at " + primary_text + " after " + std::to_string(int(c.startup_timeout)) +
               " s (runtime.startup_timeout): " + links.to_data_server->last_error());
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      try {
        mine.mesh = standby_mesh(sys, *primary_handle, mine, "node " + name, c.startup_timeout);
        s = load_with_progress(mine, name, c.mesh);
      } catch (const std::exception& e) {
        fail(std::string("the primary's mesh: ") + e.what());
      }
    }
    auto ds = spawn_data_server(sys, s, mine, outcome, links.overlay->id(), links.overlay, name, standby);
    // A stop signal ends the run: the compositor writes the frames done, the agents are stopped.
    stop_signal::set_handler([ds](int sig) { caf::anon_send(ds, stop_request{sig}); });
    try {
      links.server = std::make_unique<security::tunnel_server>(
          links.keys, links.overlay->id(), me.host, me.port,
          [&sys, ds, port = me.port] {
            auto [ours, theirs] = security::loopback_pair();
            accept_connection(sys, std::move(theirs), port, ds);
            return std::move(ours);
          },
          server_limits(c, links.overlay));
    } catch (const std::exception& e) {
      fail("cannot listen on " + where + " (port in use?): " + e.what());
    }
    start_gossip(*links.overlay, to_actor(ds), name);
    if (me.has(node_role::compositor))
      caf::anon_send(spawn_compositor(sys, name, c, c.reference ? s : nullptr, links.overlay->id(), nullptr, links.overlay, web), ds);
    std::cerr << "node " << name << ": data server listening on " << where << " (sealed, key id "
              << links.keys.primary().id().hex() << ")" << (standby ? " as a standby" : "") << std::endl;
    if (standby) {
      // Registers with the primary (connected above), through whom it also joins the overlay.
      const auto at = parse_address(primary_text);
      try {
        links.overlay->join(at->host, at->port);
      } catch (const std::exception& e) {
        fail("cannot join the overlay through the primary data server " + primary_text + ": " + e.what());
      }
      standby_of b{caf::actor_cast<caf::actor>(*primary_handle)};
      if (standby_env && *standby_env) { // the one that took over: named as the config names it
        b.name = primary_text;
        for (const auto& n : c.nodes)
          if (n.has(node_role::data_server) && n.port == at->port && (n.host == at->host || (n.host == "localhost" && at->host == "127.0.0.1")))
            b.name = n.name;
        b.gossip = gossip::address_id(at->host, at->port);
      }
      caf::anon_send(ds, std::move(b));
      std::cerr << "node " << name << ": standby of the data server at " << primary_text << std::endl;
    }
    sys.await_all_actors_done();
    bool stepped_down = false;
    std::string successor;
    {
      std::lock_guard lock(outcome->mutex);
      stepped_down = outcome->rc == stepped_down_rc;
      successor = outcome->message;
    }
    // Say goodbye on the overlay (not when stepping down: the agents take a data server's
    // goodbye for the run's end), and let the last messages (the agents' stop) leave through
    // the tunnels: the agents close their connections when they end (at most 2 s).
    if (!stepped_down) links.overlay->leave();
    for (int i = 0; i < 100 && !stepped_down && links.server->open_connections() > 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::cerr << "node " << name << ": " << links.report() << std::endl;
    if (stepped_down) {
      // Superseded (frozen or cut off while a standby took over): rejoin as that one's standby.
      const char* inc = std::getenv("ECOVE_INCARNATION");
      ::setenv("ECOVE_STANDBY_OF", successor.c_str(), 1);
      std::cerr << "node " << name << ": rejoining as the standby of " << successor << std::endl;
      links.server.reset();
      links.to_data_server.reset();
      links.overlay.reset();
      rejoin_as_fresh_process((inc ? std::atoi(inc) : 1) + 1);
    }
    end_process(outcome_of(outcome), who);
  }
  // Agents and the compositor join the overlay through the data server (or the seed given) and
  // reach the data server through a sealed tunnel (retrying until runtime.startup_timeout).
  auto ended = std::make_shared<run_outcome>();
  agent_actor agent;
  compositor_actor compositor;
  // With standbys, losing the data server is not the end: the node finds the one that took over.
  std::unique_ptr<reconnector> finder;
  std::function<void()> reconnect;
  if (!c.standby_data_servers().empty() || standby_compositor) {
    finder.reset(new reconnector{sys, links, c, name, who, {}, {}, {}, {}});
    reconnect = [f = finder.get()] { f->start(); };
  }
  if (me.has(node_role::agent)) {
    if (c.direct_links)
      links.peers = std::make_shared<peer_links>(sys, links.keys, links.overlay->id(), tunnel_limits_of(c), std::set<std::uint64_t>{});
    agent = spawn_agent(sys, name, ended, links.overlay, links.peers, reconnect);
  } else {
    compositor = spawn_compositor(sys, name, c, s, links.overlay->id(), ended, links.overlay, web, reconnect, standby_compositor);
  }
  if (finder) {
    finder->target = agent ? caf::actor_cast<caf::actor>(agent) : caf::actor_cast<caf::actor>(compositor);
    finder->agent_node = static_cast<bool>(agent);
  }
  // Peers link to this node directly (peer_links.hpp): its tunnel publishes its own actor.
  if (c.direct_links) try {
    const auto published = agent ? caf::actor_cast<caf::strong_actor_ptr>(agent) : caf::actor_cast<caf::strong_actor_ptr>(compositor);
    auto interface = agent ? sys.message_types<agent_actor>() : sys.message_types<compositor_actor>();
    links.server = std::make_unique<security::tunnel_server>(
        links.keys, links.overlay->id(), me.host, me.port,
        [&sys, published, interface, port = me.port] {
          auto [ours, theirs] = security::loopback_pair();
          accept_connection(sys, std::move(theirs), port, published, interface);
          return std::move(ours);
        },
        server_limits(c, links.overlay));
  } catch (const std::exception& e) {
    fail("cannot listen on " + where + " (TCP, direct links from peers; port in use?): " + e.what());
  }
  // A stop signal: a compositor writes the frames done and ends; an agent says goodbye on the
  // overlay (its buddy takes over at once) and ends.
  if (me.has(node_role::agent)) {
    stop_signal::set_handler([&links, name, who](int sig) {
      links.overlay->leave();
      end_process({128 + sig, "node " + name + ": stopped by " + stop_signal::name(sig)}, who);
    });
  } else {
    stop_signal::set_handler([compositor](int sig) { caf::anon_send(compositor, stop_request{sig}); });
  }
  start_gossip(*links.overlay, agent ? to_actor(agent) : nullptr, name);
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(c.startup_timeout));
  // The overlay's seeds: the one given, else the config's data servers (the primary, then its
  // standbys: after a takeover the primary may be gone, and the acting one is found on the overlay).
  std::vector<std::string> seeds;
  if (seed) seeds.push_back(*seed);
  else
    for (const auto& n : c.nodes)
      if (n.has(node_role::data_server)) seeds.push_back(n.host + ":" + std::to_string(n.port));
  const std::string seed_text = seeds.front();
  // In the overlay before asking to join: once the seed's join_reply is in, our SWIM
  // incarnation is settled (a node restarted at an address the overlay still holds, alive,
  // suspect or dead, has refuted its former self's incarnation, however its wall clock started
  // it), and it goes with the join. A node that cannot join the overlay (another key) still tries
  // the data server's tunnel after 3 probe periods (the join's retries), so that the error names
  // the handshake. Every error from here on must end the process: the actor system exists, and
  // its destructor would wait for actors that never finish.
  for (const auto& s : seeds) {
    try {
      const auto at = parse_address(s);
      if (!at) fail("the seed " + s + " is not HOST:PORT with a port from 1 to 65535");
      links.overlay->join(at->host, at->port);
    } catch (const std::exception& e) {
      fail("cannot join the overlay through the seed " + s + ": " + e.what());
    }
    const auto joined_by = std::min(deadline, std::chrono::steady_clock::now() + 3 * std::chrono::milliseconds(gossip_options(c).probe_interval) +
                                                  std::chrono::milliseconds(seeds.size() > 1 ? 200 : 500));
    while (std::chrono::steady_clock::now() < joined_by && !links.overlay->joined())
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (links.overlay->joined()) break;
  }
  if (!links.overlay->joined()) {
    std::string tried;
    for (const auto& s : seeds) tried += (tried.empty() ? "" : ", ") + s;
    std::cerr << "node " << name << ": the seed" << (seeds.size() > 1 ? "s " : " ") << tried
              << (seeds.size() > 1 ? " have" : " has") << " not answered the gossip join; going on (incarnation "
              << links.overlay->incarnation() << ")" << std::endl;
  }
  // With standbys, the data server that acts is the overlay's data server of the highest term
  // (the config's primary when the overlay shows none within 2 s: the first ring's start).
  const bool standbys = seeds.size() > 1;
  const auto ds_at = standbys && links.overlay->joined()
                         ? find_data_server(c, *links.overlay, true, std::min(deadline, std::chrono::steady_clock::now() + std::chrono::seconds(2)), true)
                         : find_data_server(c, *links.overlay, seed.has_value(), deadline);
  if (!ds_at)
    fail("no data server found through the seed " + seed_text + " after " + std::to_string(int(c.startup_timeout)) +
                   " s (is the seed up, and does this node have the cluster's key? key id " + links.keys.primary().id().hex() + ")");
  const std::string ds_text = ds_at->host + ":" + std::to_string(ds_at->port);
  security::tunnel_limits client_limits = tunnel_limits_of(c);
  links.to_data_server = std::make_unique<security::tunnel_client>(links.keys, links.overlay->id(), ds_at->host,
                                                                   ds_at->port, std::move(client_limits));
  int refusals = 0;
  for (;;) {
    const auto refused_before = links.to_data_server->counters().refused;
    std::string why;
    if (auto fd = links.to_data_server->open(); fd.valid()) {
      auto ds = connect_over(sys, std::move(fd), ds_at->port, std::chrono::seconds(10));
      if (ds) {
        if (links.peers) links.peers->add_known(gossip::address_id(ds_at->host, ds_at->port));
        if (finder) {
          std::lock_guard lock(finder->mutex);
          finder->current = {ds_at->host == "localhost" ? "127.0.0.1" : ds_at->host, ds_at->port};
        }
        if (agent) caf::anon_send(agent, *ds);
        else caf::anon_send(compositor, *ds);
        break;
      }
      if (ds.error() == caf::sec::unexpected_actor_messaging_interface)
        fail("the data server at " + ds_text + " accepts other messages than this build's (another ecove version?): " +
             sys.render(ds.error()));
      why = "the sealed connection opened but the middleman's handshake failed: " + sys.render(ds.error());
    } else {
      why = links.to_data_server->last_error();
    }
    // A wrong key is not going to get better: give up after three handshakes the data server
    // refused (one that timed out on a slow network, or a server that is full, does not count).
    // (The tunnel says "wrong cluster key?" once its sealed frame was sent and the data server
    // closed or answered with a frame that does not open; a full server closes before its hello.)
    if (links.to_data_server->counters().refused > refused_before && why.find("wrong cluster key?") != std::string::npos &&
        why.find(" in time ") == std::string::npos && ++refusals >= 3)
      fail("the data server at " + ds_text + " refused the sealed handshake 3 times: " + why + " (this node's key id " +
           links.keys.primary().id().hex() + ")");
    if (std::chrono::steady_clock::now() > deadline)
      fail("no data server at " + ds_text + " after " + std::to_string(int(c.startup_timeout)) +
           " s (runtime.startup_timeout)" + (why.empty() ? "" : ": " + why));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const char* inc = std::getenv("ECOVE_INCARNATION");
  const int incarnation = inc ? std::atoi(inc) : 1;
  std::cerr << "node " << name << ": joined the data server at " << ds_text
            << (incarnation > 1 ? " again (incarnation " + std::to_string(incarnation) + ")" : "") << std::endl;
  sys.await_all_actors_done();
  std::cerr << "node " << name << ": " << links.report() << std::endl;
  const run_result result = [&] {
    std::lock_guard lock(ended->mutex);
    return run_result{ended->rc, ended->message};
  }();
  if (me.has(node_role::agent) && result.rc < 0) {
    // The data server is gone for this process but not stopped: the node was frozen (or cut
    // off) and the cluster moved on. Rejoin under a new incarnation as a fresh process image
    // (same PID): CAF 0.17's middleman keeps stale routes to the peers it lost.
    std::cerr << "node " << name << ": lost the data server while the run goes on; rejoining" << std::endl;
    links.overlay->leave();
    links.to_data_server.reset();
    links.overlay.reset();
    rejoin_as_fresh_process(incarnation + 1);
  }
  links.overlay->leave();
  if (result.rc > 0) end_process({result.rc, "node " + name + ": " + result.message}, who);
  end_process({0, "node " + name + " stopped"}, who);
}

} // namespace

void run_node_and_exit(const cluster_config& c, const std::string& name, const std::string& who,
                       const std::optional<std::string>& seed) {
  try {
    run_node(c, name, seed, who);
  } catch (const std::exception& e) { // key files, addresses: the message names the file or field
    end_process({1, e.what()}, who);
  }
}

} // namespace ecove::actors
