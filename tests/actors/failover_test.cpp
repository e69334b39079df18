// Failure injection on a loopback cluster (deploy/scenario.sh, built on deploy/cluster.sh and
// deploy/chaos.sh): whatever is killed or frozen, every frame is written, in order, none
// skipped, and with exact masks equal to the single-node reference.
#include <algorithm>
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "geometry/mesh_dir.hpp"
#include "run_ecove.hpp"
#include "test_meshes.hpp"

namespace fs = std::filesystem;

namespace {

struct scenario_result {
  int exit_code = -1;
  nlohmann::json stats;
  std::vector<std::string> actions; // chaos.log lines: "action name pid wall_ns"
  std::map<std::string, std::string> logs; // node name -> its log
  std::string printed;                    // what the scenario's actions printed
};

std::string log_of(const scenario_result& r, const std::string& node) {
  auto it = r.logs.find(node);
  return it == r.logs.end() ? std::string() : it->second;
}

/// The number just before (or, with after = true, just after) `word` on the node's last
/// "sealed links:" line (runtime.cpp's report), or -1.
long long seal_counter(const std::string& log, const std::string& word, bool after = false) {
  const auto line_at = log.rfind("sealed links:");
  if (line_at == std::string::npos) return -1;
  const std::string line = log.substr(line_at, log.find('\n', line_at) - line_at);
  const auto w = line.find(word);
  if (w == std::string::npos) return -1;
  if (after) return std::stoll(line.substr(w + word.size()));
  auto b = line.rfind(' ', w - 2);
  return std::stoll(line.substr(b + 1, w - b - 1));
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

scenario_result run_scenario(const std::string& name, unsigned agents, unsigned frames, const std::string& masks = "exact") {
  const fs::path dir = ecove::testing::temp_dir();
  const auto r = ecove::testing::run_shell("ECOVE_SCENARIO_MASKS=" + masks + " ECOVE=\"" ECOVE_BINARY "\" timeout 300 \"" ECOVE_SOURCE_DIR "/deploy/scenario.sh\" " +
                                           name + " \"" + dir.string() + "\" " + std::to_string(agents) + " " +
                                           std::to_string(frames));
  UNSCOPED_INFO(name << ":\n" << r.output);
  scenario_result out;
  out.exit_code = r.exit_code;
  std::ifstream stats(dir / "out" / "stats.json");
  if (stats) out.stats = nlohmann::json::parse(stats);
  std::ifstream chaos(dir / "logs" / "chaos.log");
  for (std::string line; std::getline(chaos, line);) out.actions.push_back(line);
  for (const auto& e : fs::directory_iterator(dir / "logs"))
    if (e.path().extension() == ".log" && e.path().stem() != "chaos") out.logs[e.path().stem().string()] = slurp(e.path());
  out.printed = slurp(dir / "actions.txt");
  fs::remove_all(dir);
  return out;
}

// Runs long enough that every action lands mid-run and a rejoin or join completes before the
// end: at 160x120, 4 agents, exact masks a frame takes about 40 ms here (measured: 60 frames left
// a restarted node joining at frame 57, and failed 2 of 5 runs); the kill comes 1.5 s after the
// ring is ready, a restart 1 s after the kill, a resume 2 s after the freeze.
constexpr unsigned kill_frames = 150, rejoin_frames = 250;

// The promise of every scenario: complete frames, in order, none skipped, pixel-exact.
void check_frames(const scenario_result& r, unsigned frames) {
  REQUIRE(r.exit_code == 0);
  REQUIRE(r.stats["frames"].size() == frames);
  for (unsigned f = 0; f < frames; ++f) {
    CHECK(r.stats["frames"][f]["frame"] == f);
    CHECK(r.stats["frames"][f]["mismatched_pixels"] == 0);
    // Not a blank frame matching a blank reference: zoomed to fit, the bunny covers 3,067-4,424
    // of the 19,200 pixels at 160x120 (measured over 24 views).
    CHECK(r.stats["frames"][f]["covered_pixels"].get<std::size_t>() > 1500);
  }
  CHECK(r.stats["summary"]["holes"] == 0);
}

std::multiset<std::string> events_of(const scenario_result& r, const std::string& kind) {
  std::multiset<std::string> out;
  for (const auto& e : r.stats["membership_events"])
    if (e["event"] == kind && e.contains("agent")) out.insert(e["agent"].get<std::string>());
  return out;
}

std::string target_of(const std::string& action_line) { // "kill agent-3 1234 1797..." -> agent-3
  const auto a = action_line.find(' ');
  return action_line.substr(a + 1, action_line.find(' ', a + 1) - a - 1);
}

// Freeze-and-resume scenarios: the frozen agent is lost once, rejoins once, the ring is whole again.
void check_freeze_and_rejoin(const scenario_result& r, unsigned frames) {
  check_frames(r, frames);
  REQUIRE(r.actions.size() == 2);
  const auto frozen = target_of(r.actions[0]);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{frozen});
  CHECK(events_of(r, "joined") == std::multiset<std::string>{frozen});
  CHECK(r.stats["agents"] == 4);
}

} // namespace

TEST_CASE("failover: kill -9 one agent mid-run, its buddy takes over, no frame lost", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-one", 4, kill_frames);
  check_frames(r, kill_frames);
  REQUIRE(r.actions.size() == 1);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(r.stats["agents"] == 3);
}

TEST_CASE("failover: kill -9 one agent with complement masks, the taker's masks are rebuilt", "[slow][failover]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny");
  REQUIRE(bunny != nullptr);
  const unsigned frames = 300; // complement masks render fast: enough frames that the kill (1.5 s in) is mid-run
  const auto r = run_scenario("kill-one", 4, frames, "complement");
  REQUIRE(r.exit_code == 0);
  REQUIRE(r.stats["frames"].size() == frames);
  REQUIRE(r.actions.size() == 1);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  // Complement masks are approximate: a few pixels per frame differ. A taker that kept its old
  // complement (which covers the faces it took over) hides them behind its own mask. Measured:
  // at most 16 pixels of 19,200 in any frame with the rebuilt masks; with the old masks kept,
  // 382 and 394 in the frames between the takeover and the re-plan.
  std::size_t worst = 0;
  for (unsigned f = 0; f < frames; ++f) {
    CHECK(r.stats["frames"][f]["frame"] == f);
    worst = std::max<std::size_t>(worst, r.stats["frames"][f]["mismatched_pixels"].get<std::size_t>());
  }
  CHECK(worst <= 40); // margin 2.5x over the measured worst
  // The takers' complements are unions of the proxies built for the first ring (issue 26): the
  // takeover simplifies nothing. The data server logs each proxy it builds, before it says the loss.
  const std::string& ds = r.logs.at("ds");
  const auto first_ring = ds.find("data server: version 1: 4 owner sets planned");
  const auto lost = ds.find("agent " + target_of(r.actions[0]) + " lost");
  REQUIRE(first_ring != std::string::npos);
  REQUIRE(lost != std::string::npos);
  CHECK(ds.rfind("owner-set proxies built", first_ring) != std::string::npos); // the first ring's, logged
  CHECK(ds.substr(first_ring, lost - first_ring).find("owner-set proxies built") == std::string::npos);
}

TEST_CASE("failover: kill two agents that are not neighbours", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-two-apart", 5, kill_frames);
  check_frames(r, kill_frames);
  REQUIRE(r.actions.size() == 2);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0]), target_of(r.actions[1])});
  CHECK(r.stats["agents"] == 3);
}

TEST_CASE("failover: kill two neighbours (a node and the buddy holding its set)", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-two-adjacent", 4, kill_frames);
  check_frames(r, kill_frames);
  REQUIRE(r.actions.size() == 2);
  CHECK(events_of(r, "lost").size() == 2);
  CHECK(r.stats["agents"] == 2);
}

TEST_CASE("failover: freeze an agent (SIGSTOP) and resume it, it rejoins", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  check_freeze_and_rejoin(run_scenario("freeze-resume", 4, rejoin_frames), rejoin_frames);
}

TEST_CASE("failover: kill one agent and start a new node in its place", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-and-replace", 4, rejoin_frames);
  check_frames(r, rejoin_frames);
  REQUIRE(r.actions.size() == 2);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(events_of(r, "joined") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(r.stats["agents"] == 4);
}

TEST_CASE("failover: kill the agent holding the frame token (chain mode), the token is regenerated", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-token-holder", 4, 80); // chain mode: renders one after another, slower frames
  check_frames(r, 80);
  REQUIRE(r.actions.size() == 1);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(r.stats["token"] == "chain");
}

TEST_CASE("failover: freeze an agent with CAF heartbeats off, the gossip overlay alone sees it", "[slow][failover][gossip]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("freeze-gossip-only", 4, rejoin_frames);
  check_freeze_and_rejoin(r, rejoin_frames);
  // Nothing but SWIM could have noticed: no connection dropped.
  for (const auto& e : r.stats["membership_events"])
    if (e["event"] == "lost") CHECK_THAT(e["how"].get<std::string>(), Catch::Contains("gossip"));
}

TEST_CASE("join: an agent not in the config joins through another agent's address, the load rebalances", "[slow][failover][gossip]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("join-new", 3, rejoin_frames);
  check_frames(r, rejoin_frames);
  CHECK(events_of(r, "joined") == std::multiset<std::string>{"agent-new"});
  CHECK(events_of(r, "lost").empty());
  REQUIRE(r.stats["agents"] == 4); // the last plan: CAMP over four owner sets
  bool planned = false;
  for (const auto& n : r.stats["nodes"])
    if (n["name"] == "agent-new") planned = n["fragments"].get<int>() > 0;
  CHECK(planned);
  CHECK_THAT(log_of(r, "agent-new"), Catch::Contains("joined the data server"));
}

TEST_CASE("security: nodes with another cluster key cannot join, and the run does not notice", "[slow][failover][security]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("intruders", 3, 150); // long enough to outlast both intruders
  check_frames(r, 150);
  CHECK(events_of(r, "joined").empty());
  CHECK(events_of(r, "lost").empty());
  CHECK(r.stats["agents"] == 3);
  CHECK_THAT(r.printed, Catch::Contains("intruder-1 exit 1") && Catch::Contains("intruder-2 exit 1"));
  CHECK_THAT(log_of(r, "intruder-1"), Catch::Contains("no data server found through the seed"));
  CHECK_THAT(log_of(r, "intruder-2"), Catch::Contains("refused the sealed handshake"));
  // The cluster dropped and counted what they sent: sealed TCP at the data server, gossip at
  // the agent the first one tried.
  INFO(log_of(r, "ds"));
  CHECK(seal_counter(log_of(r, "ds"), "refused") >= 1);
  CHECK(seal_counter(log_of(r, "agent-1"), "dropped ", true) >= 1);
  // No key material in any log.
  for (const auto& [name, log] : r.logs) CHECK(log.find("ecove-key-v1:") == std::string::npos);
}

// -- No single point of failure (issue 16): the config has a standby data server ds-2 and the
// compositor on its own node; the primary ds goes.
namespace {

/// The one data_server_lost event: ds lost, ds-2 took over as term 2. Its time from the action
/// (chaos.log, just before the signal) is how long the takeover took.
const nlohmann::json& takeover_event(const scenario_result& r) {
  static const nlohmann::json none;
  const nlohmann::json* found = &none;
  std::size_t n = 0;
  for (const auto& e : r.stats["membership_events"])
    if (e["event"] == "data_server_lost") found = &e, ++n;
  CHECK(n == 1);
  return *found;
}

// What a takeover promises: the standby acts within a bound of the action, the ring's nodes keep
// what they hold (no scene part or buddy set of the resumed version goes out), and every agent
// still alive came back.
void check_takeover(const scenario_result& r, std::size_t agents_back) {
  const auto& e = takeover_event(r);
  REQUIRE(e.is_object());
  CHECK(e["data_server"] == "ds");
  CHECK(e["by"] == "ds-2");
  CHECK(e["term"] == 2);
  CHECK(e["agents_back"] == agents_back);
  REQUIRE(!r.actions.empty());
  const auto action_ns = std::stoll(r.actions[0].substr(r.actions[0].rfind(' ') + 1));
  const double after_ms = double(e["wall_ns"].get<std::int64_t>() - action_ns) * 1e-6;
  INFO("takeover " << after_ms << " ms after the action; nodes back after " << e["nodes_back_ms"]);
  CHECK(after_ms >= 0);
  CHECK(after_ms < 2000); // the target is 1 s (bench/failover); this catches a fallback to the 3 s wait
  const auto resumed = "version " + std::to_string(e["version"].get<int>() + 1);
  for (const auto& [name, log] : r.logs)
    if (name.rfind("agent-", 0) == 0) {
      INFO(name);
      CHECK(log.find("scene part of " + resumed) == std::string::npos);
      CHECK(log.find("pulling the buddy set of " + resumed) == std::string::npos);
    }
  CHECK_THAT(log_of(r, "comp"), Catch::Contains("reconnected to the data server"));
}

} // namespace

TEST_CASE("standby: kill -9 of the primary data server, the standby takes over, no frame lost", "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-data-server", 4, kill_frames);
  check_frames(r, kill_frames);
  check_takeover(r, 4);
  CHECK(events_of(r, "lost").empty());
  CHECK(r.stats["agents"] == 4);
  CHECK_THAT(log_of(r, "ds-2"), Catch::Contains("every owner set where it was"));
}

TEST_CASE("standby: a standby whose host has no copy of the mesh fetches the primary's in chunks, then takes over from "
          "the kill -9 of the primary, no frame lost",
          "[slow][failover][standby]") {
  const auto* mesh = ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny");
  if (!mesh) return;
  const auto r = run_scenario("kill-data-server-no-copy", 4, kill_frames);
  check_frames(r, kill_frames);
  check_takeover(r, 4);
  CHECK(events_of(r, "lost").empty());
  CHECK_THAT(log_of(r, "ds"), Catch::Contains("a standby's node asks for the mesh: sending bunny.ply (3033193 bytes)"));
  // What arrived is the primary's file: its BLAKE2b-256 as Python's hashlib computes it, and the
  // scene the standby built from it has the bunny's faces.
  const auto digest = ecove::testing::run_shell(
      "python3 -c 'import hashlib,sys; print(hashlib.blake2b(open(sys.argv[1],\"rb\").read(), digest_size=32).hexdigest())' \"" +
      ecove::geometry::find_mesh("bunny.ply")->string() + "\"");
  REQUIRE(digest.exit_code == 0);
  const std::string ds2 = log_of(r, "ds-2");
  CHECK_THAT(ds2, Catch::Contains("fetched bunny.ply from the primary data server"));
  CHECK_THAT(ds2, Catch::Contains("/cache/" + digest.output.substr(0, 64) + "/bunny.ply"));
  CHECK_THAT(ds2, Catch::Contains("bunny.ply: " + std::to_string(mesh->faces.size()) + " faces"));
  CHECK_THAT(ds2, Catch::Contains("every owner set where it was"));
}

TEST_CASE("standby: with two standbys, kill -9 of the primary and then of the standby that took over: the other standby, "
          "its standby by then, takes over as term 3, no frame lost",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-data-server-twice", 4, rejoin_frames);
  check_frames(r, rejoin_frames);
  std::vector<nlohmann::json> takeovers;
  for (const auto& e : r.stats["membership_events"])
    if (e["event"] == "data_server_lost") takeovers.push_back(e);
  REQUIRE(takeovers.size() == 2);
  REQUIRE(r.actions.size() == 2);
  const char* lost[] = {"ds", "ds-2"};
  const char* by[] = {"ds-2", "ds-3"};
  for (std::size_t i = 0; i < 2; ++i) {
    INFO("takeover " << i + 1);
    CHECK(takeovers[i]["data_server"] == lost[i]);
    CHECK(takeovers[i]["by"] == by[i]);
    CHECK(takeovers[i]["term"] == i + 2);
    CHECK(takeovers[i]["agents_back"] == 4);
    const auto action_ns = std::stoll(r.actions[i].substr(r.actions[i].rfind(' ') + 1));
    const double after_ms = double(takeovers[i]["wall_ns"].get<std::int64_t>() - action_ns) * 1e-6;
    INFO("after " << after_ms << " ms");
    CHECK(after_ms >= 0);
    CHECK(after_ms < 2000);
  }
  CHECK(events_of(r, "lost").empty());
  CHECK(r.stats["agents"] == 4);
  CHECK_THAT(log_of(r, "ds-3"), Catch::Contains("took over as term 2; rejoining as its standby"));
  CHECK_THAT(log_of(r, "ds-2"), Catch::Contains("standby ds-3 registered"));
}

TEST_CASE("standby: after the takeover an agent is killed and started again as the config says (no --join): it finds the "
          "acting data server on the overlay and rejoins, no frame lost",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-data-server-then-restart-agent", 4, rejoin_frames);
  check_frames(r, rejoin_frames);
  check_takeover(r, 4);
  REQUIRE(r.actions.size() == 3);
  const std::string agent = target_of(r.actions[1]);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{agent});
  CHECK(events_of(r, "joined") == std::multiset<std::string>{agent});
  CHECK(r.stats["agents"] == 4); // admitted by ds-2: ds was dead by then
}

TEST_CASE("standby: the primary frozen 3 s is declared dead, the standby takes over, the primary steps down and rejoins as its standby",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("freeze-data-server", 4, rejoin_frames);
  check_frames(r, rejoin_frames);
  check_takeover(r, 4);
  CHECK(events_of(r, "lost").empty());
  // Split-brain guard: back from the freeze it sees term 2 and stands by instead of acting.
  const std::string ds = log_of(r, "ds");
  CHECK_THAT(ds, Catch::Contains("took over as term 2 (this one: term 1); stepping down"));
  CHECK_THAT(ds, Catch::Contains("data server listening on") && Catch::Contains("as a standby"));
  CHECK_THAT(log_of(r, "ds-2"), Catch::Contains("standby ds registered"));
}

TEST_CASE("standby: kill -9 of the primary data server and an agent together, the standby takes over and the ring goes on without the agent",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-data-server-and-agent", 4, kill_frames);
  check_frames(r, kill_frames);
  REQUIRE(r.actions.size() == 2);
  std::multiset<std::string> killed_agents;
  for (const auto& a : r.actions)
    if (target_of(a) != "ds") killed_agents.insert(target_of(a));
  CHECK(events_of(r, "lost") == killed_agents);
  CHECK(r.stats["agents"] == 3);
  // Whether the agent died before or after reconnecting, the takeover happened once.
  const auto& e = takeover_event(r);
  CHECK(e["by"] == "ds-2");
}

TEST_CASE("standby: kill -9 of the compositor, the standby compositor takes over with every frame's entry, no frame lost or repeated",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-compositor", 4, kill_frames);
  check_frames(r, kill_frames); // the standby's stats.json: the frames written before it too, once each
  std::size_t lost = 0;
  for (const auto& e : r.stats["membership_events"])
    if (e["event"] == "compositor_lost") {
      ++lost;
      CHECK(e["compositor"] == "comp");
      CHECK(e["by"] == "comp-2");
    }
  CHECK(lost == 1);
  CHECK(events_of(r, "lost").empty());
  const auto here = r.stats["summary"]["frames_written_here"].get<unsigned>();
  CHECK(here > 0);
  CHECK(here < kill_frames); // the killed compositor wrote the first ones
  CHECK_THAT(log_of(r, "comp-2"), Catch::Contains("the compositor now, from frame " + std::to_string(kill_frames - here)));
}

TEST_CASE("standby: kill -9 of the primary data server while an agent not in the config joins, the standby admits it",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-data-server-during-join", 3, rejoin_frames);
  check_frames(r, rejoin_frames);
  const auto& e = takeover_event(r);
  CHECK(e["by"] == "ds-2");
  CHECK(events_of(r, "joined") == std::multiset<std::string>{"agent-new"});
  CHECK(events_of(r, "lost").empty());
  CHECK(r.stats["agents"] == 4); // the last plan: CAMP over four owner sets, made by ds-2
  CHECK_THAT(log_of(r, "agent-new"), Catch::Contains("reconnected to the data server"));
}

TEST_CASE("standby: an agent frozen 2 s in a cluster with standbys rejoins the primary (it was the one cut off, not the data server)",
          "[slow][failover][standby]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("freeze-resume-standby", 4, rejoin_frames);
  check_freeze_and_rejoin(r, rejoin_frames);
  for (const auto& e : r.stats["membership_events"]) CHECK(e["event"] != "data_server_lost");
}
