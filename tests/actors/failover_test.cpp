// Failure injection on a loopback cluster (deploy/scenario.sh, built on deploy/cluster.sh and
// deploy/chaos.sh): whatever is killed or frozen, every frame is written, in order, none
// skipped, and with exact masks equal to the single-node reference.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "run_ecove.hpp"
#include "test_meshes.hpp"

namespace fs = std::filesystem;

namespace {

struct scenario_result {
  int exit_code = -1;
  nlohmann::json stats;
  std::vector<std::string> actions; // chaos.log lines: "action name pid wall_ns"
};

scenario_result run_scenario(const std::string& name, unsigned agents, unsigned frames) {
  const fs::path dir = ecove::testing::temp_dir();
  const auto r = ecove::testing::run_shell("ECOVE=\"" ECOVE_BINARY "\" timeout 300 \"" ECOVE_SOURCE_DIR "/deploy/scenario.sh\" " +
                                           name + " \"" + dir.string() + "\" " + std::to_string(agents) + " " +
                                           std::to_string(frames));
  UNSCOPED_INFO(name << ":\n" << r.output);
  scenario_result out;
  out.exit_code = r.exit_code;
  std::ifstream stats(dir / "out" / "stats.json");
  if (stats) out.stats = nlohmann::json::parse(stats);
  std::ifstream chaos(dir / "logs" / "chaos.log");
  for (std::string line; std::getline(chaos, line);) out.actions.push_back(line);
  fs::remove_all(dir);
  return out;
}

// The promise of every scenario: complete frames, in order, none skipped, pixel-exact.
void check_frames(const scenario_result& r, unsigned frames) {
  REQUIRE(r.exit_code == 0);
  REQUIRE(r.stats["frames"].size() == frames);
  for (unsigned f = 0; f < frames; ++f) {
    CHECK(r.stats["frames"][f]["frame"] == f);
    CHECK(r.stats["frames"][f]["mismatched_pixels"] == 0);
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

} // namespace

TEST_CASE("failover: kill -9 one agent mid-run, its buddy takes over, no frame lost", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-one", 4, 60);
  check_frames(r, 60);
  REQUIRE(r.actions.size() == 1);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(r.stats["agents"] == 3);
}

TEST_CASE("failover: kill two agents that are not neighbours", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-two-apart", 5, 60);
  check_frames(r, 60);
  REQUIRE(r.actions.size() == 2);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0]), target_of(r.actions[1])});
  CHECK(r.stats["agents"] == 3);
}

TEST_CASE("failover: kill two neighbours (a node and the buddy holding its set)", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-two-adjacent", 4, 60);
  check_frames(r, 60);
  REQUIRE(r.actions.size() == 2);
  CHECK(events_of(r, "lost").size() == 2);
  CHECK(r.stats["agents"] == 2);
}

TEST_CASE("failover: freeze an agent (SIGSTOP) and resume it, it rejoins", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("freeze-resume", 4, 80);
  check_frames(r, 80);
  REQUIRE(r.actions.size() == 2);
  const auto frozen = target_of(r.actions[0]);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{frozen});
  CHECK(events_of(r, "joined") == std::multiset<std::string>{frozen});
  CHECK(r.stats["agents"] == 4);
}

TEST_CASE("failover: kill one agent and start a new node in its place", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-and-replace", 4, 60);
  check_frames(r, 60);
  REQUIRE(r.actions.size() == 2);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(events_of(r, "joined") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(r.stats["agents"] == 4);
}

TEST_CASE("failover: kill the agent holding the frame token (chain mode), the token is regenerated", "[slow][failover]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the scenarios render the bunny")) return;
  const auto r = run_scenario("kill-token-holder", 4, 40);
  check_frames(r, 40);
  REQUIRE(r.actions.size() == 1);
  CHECK(events_of(r, "lost") == std::multiset<std::string>{target_of(r.actions[0])});
  CHECK(r.stats["token"] == "chain");
}
