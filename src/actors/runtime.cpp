#include "actors/runtime.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <atomic>
#include <fstream>
#include <vector>
#include <thread>

#include <caf/io/all.hpp>
#include <unistd.h>

#include "actors/actors.hpp"
#include "actors/messages.hpp"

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
  // without). So agent-to-agent messages route through the data server's node.
  cfg.set("middleman.enable-automatic-connections", false);
  if (c.heartbeat_interval) {
    cfg.set("middleman.heartbeat-interval", caf::timespan{std::chrono::milliseconds(c.heartbeat_interval)});
    cfg.set("middleman.connection-timeout", caf::timespan{std::chrono::milliseconds(c.connection_timeout)});
  }
}

std::shared_ptr<const scene> load_with_progress(const cluster_config& c, const std::string& who) {
  const bool tty = ::isatty(STDERR_FILENO);
  auto s = std::make_shared<scene>(load_scene(c, [&](std::string_view stage, double f) {
    if (tty) std::cerr << "\r" << who << ": " << stage << " " << int(100 * f) << "%\033[K" << std::flush;
  }));
  if (tty) std::cerr << "\r\033[K";
  std::cerr << who << ": " << s->name << ": " << s->mesh.faces.size() << " faces in " << s->data.fragments.size()
            << " fragments (load " << int(s->load_ms) << " ms, partition " << int(s->partition_ms) << " ms)" << std::endl;
  return s;
}

run_result outcome_of(const std::shared_ptr<run_outcome>& o) {
  std::lock_guard lock(o->mutex);
  if (o->rc < 0) return {1, "the data server ended without an outcome"};
  return {o->rc, o->message};
}

} // namespace

run_result run_in_process(const cluster_config& c) {
  caf::actor_system_config cfg;
  configure(cfg, c, false);
  auto s = load_with_progress(c, "data server");
  auto outcome = std::make_shared<run_outcome>();
  {
    caf::actor_system sys{cfg};
    const auto& dsn = c.data_server();
    auto ds = spawn_data_server(sys, s, c, outcome);
    const auto* comp = c.compositor();
    auto compositor = spawn_compositor(sys, comp ? comp->name : dsn.name, c, c.reference ? s : nullptr);
    caf::anon_send(compositor, ds);
    for (const auto* a : c.agents()) caf::anon_send(spawn_agent(sys, a->name), ds);
    sys.await_all_actors_done();
  }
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

run_result run_node(const cluster_config& c, const std::string& name) {
  const node_config& me = c.node(name);
  caf::actor_system_config cfg;
  configure(cfg, c, true);
  auto outcome = std::make_shared<run_outcome>();
  std::shared_ptr<const scene> s;
  if (me.has("data-server") || (me.has("compositor") && c.reference)) s = load_with_progress(c, name);
  caf::actor_system sys{cfg};
  auto& mm = sys.middleman();
  const std::string where = me.host + ":" + std::to_string(me.port);
  if (me.has("data-server")) {
    auto ds = spawn_data_server(sys, s, c, outcome);
    if (auto port = mm.publish(ds, me.port, me.host.c_str(), true); !port) {
      caf::anon_send_exit(ds, caf::exit_reason::user_shutdown);
      return {1, "node " + name + ": cannot listen on " + where + " (port in use?): " + sys.render(port.error())};
    }
    if (me.has("compositor")) caf::anon_send(spawn_compositor(sys, name, c, c.reference ? s : nullptr), ds);
    std::cerr << "node " << name << ": data server listening on " << where << std::endl;
    sys.await_all_actors_done();
    end_process(outcome_of(outcome), "node " + name);
  }
  // Agents and the compositor reach the data server (retrying until runtime.startup_timeout).
  auto stopped = std::make_shared<std::atomic<bool>>(false);
  caf::actor self = me.has("agent") ? spawn_agent(sys, name, stopped) : spawn_compositor(sys, name, c, s);
  if (auto port = mm.publish(self, me.port, me.host.c_str(), true); !port) {
    caf::anon_send_exit(self, caf::exit_reason::user_shutdown);
    return {1, "node " + name + ": cannot listen on " + where + " (port in use?): " + sys.render(port.error())};
  }
  const auto& dsn = c.data_server();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(c.startup_timeout);
  for (;;) {
    auto ds = mm.remote_actor(dsn.host, dsn.port);
    if (ds) {
      caf::anon_send(self, *ds);
      break;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      caf::anon_send_exit(self, caf::exit_reason::user_shutdown);
      return {1, "node " + name + ": no data server at " + dsn.host + ":" + std::to_string(dsn.port) + " after " +
                     std::to_string(int(c.startup_timeout)) + " s (runtime.startup_timeout)"};
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const char* inc = std::getenv("ECOVE_INCARNATION");
  const int incarnation = inc ? std::atoi(inc) : 1;
  std::cerr << "node " << name << ": joined the data server at " << dsn.host << ":" << dsn.port
            << (incarnation > 1 ? " again (incarnation " + std::to_string(incarnation) + ")" : "") << std::endl;
  sys.await_all_actors_done();
  if (me.has("agent") && !stopped->load()) {
    // The data server is gone for this process but not stopped: the node was frozen (or cut
    // off) and the cluster moved on. Rejoin under a new incarnation as a fresh process image
    // (same PID): CAF 0.17's middleman keeps stale routes to the peers it lost.
    std::cerr << "node " << name << ": lost the data server while the run goes on; rejoining" << std::endl;
    rejoin_as_fresh_process(incarnation + 1);
  }
  end_process({0, "node " + name + " stopped"}, "node " + name);
}

} // namespace

void run_node_and_exit(const cluster_config& c, const std::string& name, const std::string& who) {
  end_process(run_node(c, name), who);
}

} // namespace ecove::actors
