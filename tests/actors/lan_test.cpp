// Remote launches (deploy/cluster.sh over ssh) and the test LAN (deploy/testlan.sh,
// deploy/lan-scenario.sh). The [slow] case needs root and `deploy/install-deps.sh --testlan`.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <iterator>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "geometry/mesh_dir.hpp"

#include "port_block.hpp"
#include "run_ecove.hpp"
#include "test_meshes.hpp"

namespace fs = std::filesystem;

namespace {

/// deploy/lan-scenario.sh DIR ARGS with this build's binary, killed after `timeout_s`.
ecove::testing::result run_lan_scenario(const fs::path& dir, const std::string& args, int timeout_s = 600) {
  return ecove::testing::run_shell("ECOVE=\"" ECOVE_BINARY "\" timeout " + std::to_string(timeout_s) +
                                   " \"" ECOVE_SOURCE_DIR "/deploy/lan-scenario.sh\" \"" + dir.string() + "\" " + args);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A free port below the ephemeral range (32768-60999): this process's block (tests/port_block.hpp).
int test_port() { return ecove::testing::port_block(); }

} // namespace

TEST_CASE("ecove node --list-nodes: one shell-quoted line per node, data server first, local or not, ssh settings",
          "[actors][config][lan]") {
  const fs::path dir = ecove::testing::temp_dir();
  std::ofstream(dir / "c.toml") << "[ssh]\nuser = \"render\"\noptions = [\"-o\", \"it's=x y\"]\necove = \"/opt/e/ecove\"\n"
                                   "[[node]]\nname = \"agent-1\"\nroles = [\"agent\"]\nhost = \"10.77.0.12\"\nport = 4700\n"
                                   "ssh_user = \"root\"\n"
                                   "[[node]]\nname = \"ds\"\nroles = [\"data-server\", \"compositor\"]\nhost = \"localhost\"\nport = 4700\n";
  const auto r = ecove::testing::run_ecove("node --config \"" + (dir / "c.toml").string() + "\" --list-nodes");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK(r.output == "'ds' '127.0.0.1' '4700' '1' 'localhost' 'render' '/opt/e/ecove' '-o' 'it'\\''s=x y'\n"
                    "'agent-1' '10.77.0.12' '4700' '0' '10.77.0.12' 'root' '/opt/e/ecove' '-o' 'it'\\''s=x y'\n");
  // A shell reads the fields back as they were.
  const auto s = ecove::testing::run_shell("\"" ECOVE_BINARY "\" node --config \"" + (dir / "c.toml").string() +
                                           "\" --list-nodes | head -n1 | { read -r l; eval \"set -- $l\"; printf '[%s]' \"$@\"; }");
  CHECK(s.output == "[ds][127.0.0.1][4700][1][localhost][render][/opt/e/ecove][-o][it's=x y]");
  fs::remove_all(dir);
}

TEST_CASE("deploy/cluster.sh: a node that cannot bind its port is named with its host and reason, nothing is left running",
          "[actors][runtime][lan]") {
  const fs::path dir = ecove::testing::temp_dir();
  const int port = test_port();
  // agent-2's UDP port is taken by this test: its node cannot bind and exits at once. Close on
  // exec: inherited by the nodes cluster.sh starts, the socket would count as agent-2's own
  // (cluster.sh looks for the port among the node's descriptors) while a slow start (ASan) is
  // still on its way to failing.
  const int taken = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port + 2));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::bind(taken, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  std::ofstream(dir / "c.toml") << "[scene]\nmesh = \"gaea-sphere:2\"\n[render]\nwidth = 32\nheight = 32\nframes = 2\n"
                                   "[output]\npng = false\n[runtime]\nstartup_timeout = 20\n"
                                   "[[node]]\nname = \"ds\"\nroles = [\"data-server\", \"compositor\"]\nport = "
                                << port << "\n[[node]]\nname = \"agent-1\"\nroles = [\"agent\"]\nport = " << port + 1
                                << "\n[[node]]\nname = \"agent-2\"\nroles = [\"agent\"]\nport = " << port + 2 << "\n";
  const auto r = ecove::testing::run_shell("ECOVE=\"" ECOVE_BINARY "\" ECOVE_LOG_DIR=\"" + (dir / "logs").string() +
                                           "\" timeout 120 \"" ECOVE_SOURCE_DIR "/deploy/cluster.sh\" \"" + (dir / "c.toml").string() +
                                           "\" --out \"" + (dir / "out").string() + "\"");
  ::close(taken);
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("node agent-2 on 127.0.0.1:" + std::to_string(port + 2) + " did not start") &&
                           Catch::Contains("cannot listen on 127.0.0.1:" + std::to_string(port + 2)));
  CHECK_THAT(r.output, !Catch::Contains("started 3 nodes"));
  // Every process it started is gone.
  std::ifstream pids(dir / "logs" / "pids");
  std::string name, host;
  int pid = 0, n = 0;
  while (pids >> name >> host >> pid) {
    ++n;
    CHECK(host == "127.0.0.1");
    CHECK(::kill(pid, 0) != 0);
  }
  CHECK(n == 3);
  fs::remove_all(dir);
}

TEST_CASE("test LAN: bunny on 4 hosts (3 agents started over ssh), 0.5 ms each way, kill -9 of one agent's node mid-run: "
          "every frame exact, nothing left after teardown",
          "[slow][lan]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the LAN scenario renders the bunny")) return;
  REQUIRE(::geteuid() == 0); // network namespaces
  const auto tools = ecove::testing::run_shell("command -v sshd iptables tc cc python3 || ls /usr/sbin/sshd");
  INFO("needs deploy/install-deps.sh --testlan: " << tools.output);
  REQUIRE(ecove::testing::run_shell("test -x /usr/sbin/sshd && command -v iptables && test -f /usr/include/libnetfilter_queue/libnetfilter_queue.h")
              .exit_code == 0);
  const fs::path dir = ecove::testing::temp_dir();
  const unsigned frames = 150;
  const auto r = run_lan_scenario(dir, "--hosts 4 --delay 0.5 --fault kill --frames " + std::to_string(frames));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("started 4 nodes, 3 of them over ssh"));
  CHECK_THAT(r.output, Catch::Contains(std::to_string(frames) + " frames exact"));
  CHECK_THAT(r.output, Catch::Contains("teardown clean"));
  const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
  REQUIRE(stats["frames"].size() == frames);
  for (unsigned f = 0; f < frames; ++f) {
    CHECK(stats["frames"][f]["frame"] == f);
    CHECK(stats["frames"][f]["mismatched_pixels"] == 0);
  }
  // The one kill, of an agent on another host, and the overlay saw exactly that agent go.
  const std::string chaos = slurp(dir / "logs" / "chaos.log");
  REQUIRE(chaos.rfind("kill agent-", 0) == 0);
  const std::string victim = chaos.substr(5, chaos.find(' ', 5) - 5);
  std::vector<std::string> lost;
  for (const auto& e : stats["membership_events"])
    if (e["event"] == "lost" && e.contains("agent")) lost.push_back(e["agent"]);
  CHECK(lost == std::vector<std::string>{victim});
  CHECK(stats["agents"] == 2);
  // The remote node's log came back from its host.
  CHECK_THAT(slurp(dir / "logs" / (victim + ".log")), Catch::Contains("joined the data server"));
  fs::remove_all(dir);
}

namespace {

bool lan_tools_present() {
  return ecove::testing::run_shell("test -x /usr/sbin/sshd && command -v iptables && test -f /usr/include/libnetfilter_queue/libnetfilter_queue.h")
             .exit_code == 0;
}

/// The fault's detection time (ms): from the signalled host's clock just before the signal
/// (chaos.log) to the data server's "lost" event (both wall clocks of this one machine).
double detection_ms(const fs::path& dir, const nlohmann::json& stats) {
  std::istringstream chaos(slurp(dir / "logs" / "chaos.log"));
  std::string action, name, pid;
  std::int64_t at = 0;
  chaos >> action >> name >> pid >> at;
  for (const auto& e : stats["membership_events"])
    if (e["event"] == "lost" && e.value("agent", "") == name) return double(e["wall_ns"].get<std::int64_t>() - at) * 1e-6;
  return -1.0;
}

} // namespace

TEST_CASE("test LAN: the dragon on 5 hosts at 20 ms each way, 0.5% loss, 100 Mbit/s, default config: every frame "
          "byte-identical to one process, no link silent",
          "[slow][lan]") {
  if (!ecove::testing::need_mesh("dragon.ply", "the LAN scenario renders the dragon")) return;
  REQUIRE(::geteuid() == 0);
  REQUIRE(lan_tools_present());
  const fs::path dir = ecove::testing::temp_dir();
  const auto r = run_lan_scenario(dir, "--hosts 5 --delay 20 --loss 0.5 --rate 100 --mesh dragon.ply --masks complement --frames 24", 900);
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("24 frames byte-identical to the one-process run"));
  CHECK_THAT(r.output, Catch::Contains("teardown clean"));
  const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
  CHECK(stats["frames"].size() == 24);
  CHECK(stats["agents"] == 4);
  for (const auto& e : stats["membership_events"]) CHECK(e["event"] != "lost");
  // Scene parts of the dragon crossed 100 Mbit/s links with no link declared silent.
  CHECK_THAT(slurp(dir / "logs" / "ds.log"), Catch::Contains("4 accepted, 0 refused, 0 broken, 0 turned away, 0 oversized, 0 silent"));
  fs::remove_all(dir);
}

TEST_CASE("test LAN: freeze and silent partition of a remote agent at 20 ms each way and 0.5% loss: seen in under "
          "1 s, every frame exact",
          "[slow][lan]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the LAN scenario renders the bunny")) return;
  REQUIRE(::geteuid() == 0);
  REQUIRE(lan_tools_present());
  for (const std::string fault : {"freeze", "partition"}) {
    SECTION(fault) {
      const fs::path dir = ecove::testing::temp_dir();
      const auto r = run_lan_scenario(dir, "--hosts 4 --delay 20 --loss 0.5 --fault " + fault + " --frames 100");
      INFO(r.output);
      REQUIRE(r.exit_code == 0);
      CHECK_THAT(r.output, Catch::Contains("100 frames exact"));
      CHECK_THAT(r.output, Catch::Contains("teardown clean"));
      const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
      const double ms = detection_ms(dir, stats);
      INFO(fault << " seen after " << ms << " ms");
      CHECK(ms > 0.0);
      CHECK(ms < 1000.0);
      fs::remove_all(dir);
    }
  }
}

TEST_CASE("test LAN: an agent not in the config joins from a seed on another host, started over ssh: it is admitted, "
          "the sets are planned again over 4 agents, every frame exact",
          "[slow][lan]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the LAN scenario renders the bunny")) return;
  REQUIRE(::geteuid() == 0);
  REQUIRE(lan_tools_present());
  const fs::path dir = ecove::testing::temp_dir();
  const unsigned frames = 300;
  const auto r = run_lan_scenario(dir, "--hosts 4 --delay 0.5 --fault join --frames " + std::to_string(frames));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains(std::to_string(frames) + " frames exact; agents at the end 4; lost: none; joined: agent-new"));
  CHECK_THAT(r.output, Catch::Contains("teardown clean"));
  const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
  REQUIRE(stats["frames"].size() == frames);
  for (unsigned f = 0; f < frames; ++f) CHECK(stats["frames"][f]["mismatched_pixels"] == 0);
  CHECK(stats["agents"] == 4);
  // It came in through the seed, on its own host (h5, not in the config), and rendered.
  const std::string log = slurp(dir / "logs" / "agent-new.log");
  CHECK_THAT(log, Catch::Contains("joined the data server at 10.77.0.11:4700"));
  CHECK_THAT(slurp(dir / "logs" / "ds.log"), Catch::Contains("agent agent-new (new) joins"));
  fs::remove_all(dir);
}

TEST_CASE("test LAN: at 2 Mbit/s the scene takes longer to arrive than runtime.startup_timeout (5 s): the deadline runs "
          "from the distribution's last progress, and every frame is byte-identical to one process",
          "[slow][lan]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the LAN scenario renders the bunny")) return;
  REQUIRE(::geteuid() == 0);
  REQUIRE(lan_tools_present());
  const fs::path dir = ecove::testing::temp_dir();
  // 2 Mbit/s behind a 50 ms FIFO (about 19 packets) while the scene pours through it: a lone
  // keepalive can lose its retransmissions too (200 + 400 ms of TCP backoff), so 500 ms of
  // silence is no sign of a dead peer on such a link; its config raises connection_timeout
  // (docs/lan.md). Gossip needs no such help: its packets go ahead of the bulk (SO_PRIORITY).
  const auto r = run_lan_scenario(dir, "--hosts 3 --rate 2 --startup-timeout 5 --masks complement --frames 10 "
                                           "--connection-timeout 1500");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("10 frames byte-identical to the one-process run"));
  const std::string ds = slurp(dir / "logs" / "ds.log");
  CHECK_THAT(ds, Catch::Contains("the scene is still being distributed"));
  // Longer than the timeout: launch to first frame (the deadline was extended, not just met).
  const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
  const auto started = std::stoll(slurp(dir / "started_ns"));
  const double first_s = double(stats["frames"][0]["written_wall_ns"].get<std::int64_t>() - started) * 1e-9;
  INFO("first frame after " << first_s << " s");
  CHECK(first_s > 5.0);
  fs::remove_all(dir);
}

TEST_CASE("test LAN: launched from a host that runs no node, the data server and compositor start over ssh too, kill -9 "
          "of a remote agent: every frame exact, every log back, nothing left",
          "[slow][lan]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the LAN scenario renders the bunny")) return;
  REQUIRE(::geteuid() == 0);
  REQUIRE(lan_tools_present());
  const fs::path dir = ecove::testing::temp_dir();
  const unsigned frames = 150;
  const auto r = run_lan_scenario(dir, "--hosts 4 --delay 0.5 --fault kill --launcher own --frames " +
                                           std::to_string(frames));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("started 4 nodes, 4 of them over ssh"));
  CHECK_THAT(r.output, Catch::Contains(std::to_string(frames) + " frames exact; agents at the end 2"));
  CHECK_THAT(r.output, Catch::Contains("teardown clean"));
  const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
  REQUIRE(stats["frames"].size() == frames);
  for (unsigned f = 0; f < frames; ++f) CHECK(stats["frames"][f]["mismatched_pixels"] == 0);
  // The data server's log came back from h1, with its summary.
  CHECK_THAT(slurp(dir / "logs" / "ds.log"), Catch::Contains("data server listening on 10.77.0.11:4700"));
  fs::remove_all(dir);
}

TEST_CASE("test LAN: kill -9 of the primary data server at 5 ms each way, its standby on another host (started over ssh, "
          "no copy of the mesh there: fetched from the primary) takes over: every frame exact, the run's status is the "
          "standby's, nothing left after teardown",
          "[slow][lan][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the LAN scenario renders the bunny")) return;
  REQUIRE(::geteuid() == 0);
  REQUIRE(lan_tools_present());
  const fs::path dir = ecove::testing::temp_dir();
  const unsigned frames = 150;
  const auto r = run_lan_scenario(dir, "--hosts 6 --delay 5 --standby no-copy --fault kill-ds --frames " +
                                           std::to_string(frames));
  INFO(r.output);
  REQUIRE(r.exit_code == 0); // cluster.sh returned the standby's status, not the killed primary's
  CHECK_THAT(r.output, Catch::Contains(std::to_string(frames) + " frames exact"));
  CHECK_THAT(r.output, Catch::Contains("teardown clean"));
  const auto stats = nlohmann::json::parse(slurp(dir / "out" / "stats.json"));
  std::size_t takeovers = 0;
  for (const auto& e : stats["membership_events"])
    if (e["event"] == "data_server_lost") {
      ++takeovers;
      CHECK(e["by"] == "ds-2");
      CHECK(e["agents_back"] == 3);
    }
  CHECK(takeovers == 1);
  const std::string ds2 = slurp(dir / "logs" / "ds-2.log");
  CHECK_THAT(ds2, Catch::Contains("every owner set where it was"));
  CHECK_THAT(ds2, Catch::Contains("fetched bunny.ply from the primary data server"));
  // The copy it loaded, kept in the cache folder, is the primary's file byte for byte.
  std::size_t copies = 0;
  for (const auto& d : fs::directory_iterator(dir / "cache")) {
    ++copies;
    CHECK(slurp(d.path() / "bunny.ply") == slurp(*ecove::geometry::find_mesh("bunny.ply")));
  }
  CHECK(copies == 1);
  fs::remove_all(dir);
}
