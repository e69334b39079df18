// Failure detection and recovery on a loopback cluster: each scenario of deploy/scenario.sh
// (kill -9, two kills, SIGSTOP and resume, replace, the token holder) run R times, with
//   detection  = the data server's first membership event - the first chaos action (wall clock, ms)
//   pause      = the longest gap between two written frames after the action (ms)
//   delayed    = frames written after the action more than 2x the median interval before it
//   lost       = frames missing or out of order in stats.json (must be 0)
//   detector   = what saw the first loss: "gossip" (SWIM declared it dead) or "connection"
//                (CAF lost the connection: socket closed, or middleman heartbeats missed)
//
//   build/bench/failover/ecove_bench_failover [--scenarios LIST] [--repeats 3] [--agents 4]
//       [--frames 80] [--json FILE]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "bench_util.hpp"

using nlohmann::json;
namespace fs = std::filesystem;
namespace bench = ecove::bench;

namespace {

struct run_figures {
  bool ok = false;
  double detection_ms = -1, pause_ms = 0;
  int delayed = 0, lost = 0, frames = 0;
  std::string detector; ///< of the first "lost" event; empty when none
};

run_figures run_once(const std::string& scenario, unsigned agents, unsigned frames, const fs::path& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cmd = "ECOVE=\"" ECOVE_BINARY "\" timeout 600 \"" ECOVE_SOURCE_DIR "/deploy/scenario.sh\" " + scenario +
                          " \"" + dir.string() + "\" " + std::to_string(agents) + " " + std::to_string(frames) + " > \"" +
                          (dir / "scenario.txt").string() + "\" 2>&1";
  run_figures r;
  r.ok = std::system(cmd.c_str()) == 0;
  std::ifstream in(dir / "out" / "stats.json");
  if (!in) return r;
  const json s = json::parse(in);
  std::vector<std::int64_t> actions;
  std::ifstream chaos(dir / "logs" / "chaos.log");
  for (std::string line; std::getline(chaos, line);) {
    std::istringstream words(line);
    std::string action, name, pid;
    std::int64_t ns = 0;
    words >> action >> name >> pid >> ns;
    actions.push_back(ns);
  }
  const auto& fr = s["frames"];
  r.frames = static_cast<int>(fr.size());
  for (std::size_t f = 0; f < fr.size(); ++f) r.lost += fr[f]["frame"] != f;
  r.lost += static_cast<int>(frames) - r.frames;
  if (actions.empty()) return r;
  const std::int64_t t0 = actions.front();
  for (const auto& e : s["membership_events"])
    if (e.contains("wall_ns") && e["wall_ns"].get<std::int64_t>() >= t0 - 1'000'000'000) {
      r.detection_ms = double(e["wall_ns"].get<std::int64_t>() - t0) * 1e-6;
      if (e["event"] == "lost")
        r.detector = e["how"].get<std::string>().find("gossip") != std::string::npos ? "gossip" : "connection";
      break;
    }
  std::vector<double> before;
  for (std::size_t f = 1; f < fr.size(); ++f)
    if (fr[f]["written_wall_ns"].get<std::int64_t>() < t0 && fr[f].contains("interval_ms")) before.push_back(fr[f]["interval_ms"]);
  const double normal = bench::median(before);
  for (std::size_t f = 1; f < fr.size(); ++f) {
    if (fr[f]["written_wall_ns"].get<std::int64_t>() < t0) continue;
    const double gap = double(fr[f]["written_wall_ns"].get<std::int64_t>() - fr[f - 1]["written_wall_ns"].get<std::int64_t>()) * 1e-6;
    r.pause_ms = std::max(r.pause_ms, gap);
    r.delayed += gap > 2 * normal;
  }
  return r;
}

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"ecove failure-injection benchmark: detection time, pause, frames delayed and lost"};
  std::string scenarios = "none,kill-one,kill-two-apart,kill-two-adjacent,freeze-resume,kill-and-replace,kill-token-holder,"
                          "freeze-gossip-only,freeze-gossip-lan";
  unsigned repeats = 3, agents = 4, frames = 80;
  std::string json_file;
  app.add_option("--scenarios", scenarios, "Comma-separated deploy/scenario.sh scenarios")->capture_default_str();
  app.add_option("--repeats", repeats, "Runs per scenario")->capture_default_str();
  app.add_option("--agents", agents, "Agents (kill-two-apart uses one more)")->capture_default_str();
  app.add_option("--frames", frames, "Frames per run")->capture_default_str();
  app.add_option("--json", json_file, "Write every run and the medians here");
  CLI11_PARSE(app, argc, argv);

  const fs::path work = fs::temp_directory_path() / ("ecove-bench-failover-" + std::to_string(::getpid()));
  json rows = json::array();
  std::printf("%-18s %5s %14s %12s %9s %6s  %s\n", "scenario", "runs", "detection ms", "pause ms", "delayed", "lost", "detector");
  for (const auto& sc : bench::split_list(scenarios)) {
    std::vector<double> detection, pause, delayed;
    int lost = 0, failed = 0, by_gossip = 0, by_connection = 0;
    json runs = json::array();
    for (unsigned k = 0; k < repeats; ++k) {
      const unsigned p = sc == "kill-two-apart" ? agents + 1 : agents;
      std::fprintf(stderr, "%s run %u/%u ...\n", sc.c_str(), k + 1, repeats);
      const auto r = run_once(sc, p, frames, work / (sc + "-" + std::to_string(k)));
      failed += !r.ok;
      lost += r.lost;
      if (r.detection_ms >= 0) detection.push_back(r.detection_ms);
      pause.push_back(r.pause_ms);
      delayed.push_back(r.delayed);
      by_gossip += r.detector == "gossip";
      by_connection += r.detector == "connection";
      runs.push_back({{"ok", r.ok}, {"agents", p}, {"frames", r.frames}, {"lost", r.lost}, {"detection_ms", r.detection_ms},
                      {"pause_ms", r.pause_ms}, {"delayed", r.delayed}, {"detector", r.detector}});
    }
    const double det = detection.empty() ? -1 : bench::median(detection);
    std::string detector = by_gossip || by_connection ? "gossip " + std::to_string(by_gossip) + ", connection " +
                                                            std::to_string(by_connection)
                                                      : "-";
    std::printf("%-18s %5u %14s %12.0f %9.0f %6d  %s%s\n", sc.c_str(), repeats,
                det < 0 ? "-" : std::to_string(int(det + 0.5)).c_str(), bench::median(pause), bench::median(delayed), lost,
                detector.c_str(), failed ? ("  (" + std::to_string(failed) + " runs failed)").c_str() : "");
    rows.push_back({{"scenario", sc}, {"median_detection_ms", det}, {"median_pause_ms", bench::median(pause)},
                    {"median_delayed", bench::median(delayed)}, {"lost", lost}, {"failed_runs", failed},
                    {"detected_by_gossip", by_gossip}, {"detected_by_connection", by_connection}, {"runs", runs}});
  }
  fs::remove_all(work);
  if (!json_file.empty() &&
      !bench::write_json(json_file, {{"machine", {{"cores", std::thread::hardware_concurrency()}}}, {"frames", frames},
                                     {"agents", agents}, {"mesh", "bunny.ply, exact masks, 160x120"}, {"rows", rows}}))
    return 1;
  return 0;
}
