// Frames per second and the per-stage times of thesis eq. 3.3 (RT, CLT, CMP) of the ecove cluster
// runtime, both ways it runs: in process (`ecove cluster`: data server, agents and compositor as
// CAF actors in one process) and multi-process (deploy/cluster.sh: one OS process per node, CAF
// middleman on loopback). Every run is a child process; the numbers come from the stats.json it
// writes. Medians skip the first 2 frames (warm-up) when at least 5 frames were rendered.
//
//   build/bench/cluster/ecove_bench_cluster [--meshes bunny.ply,dragon.ply] [--agents 1,2,4,8]
//       [--modes jigsaw,classic] [--tokens chain,overlap] [--runtimes in-process,multi-process]
//       [--frames 20] [--width 1024 --height 768] [--masks complement] [--json FILE] [--work-dir DIR]
//
// Each run's folder under the work dir keeps its stats.json, log.txt (the child's stdout and
// stderr) and, multi-process, cluster.toml and nodes/ (one log per node).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"

using nlohmann::json;
namespace fs = std::filesystem;
namespace bench = ecove::bench;
using clock_type = std::chrono::steady_clock;

namespace {

constexpr int warmup_frames = 2;     // skipped by the medians ...
constexpr int min_frames_to_skip = 5; // ... when at least this many frames were rendered

std::string sh_quote(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// Only [A-Za-z0-9._-], for folder names built from mesh names like gaea-sphere:3.
std::string safe_name(const std::string& s) {
  std::string out = s;
  for (char& c : out)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '_') c = '_';
  return out;
}

/// Exit status of a std::system() command: its code, 128 + signal when killed, -1 when it could not run.
int run_shell(const std::string& command) {
  const int st = std::system(command.c_str());
  if (st == -1) return -1;
  if (WIFEXITED(st)) return WEXITSTATUS(st);
  if (WIFSIGNALED(st)) return 128 + WTERMSIG(st);
  return -1;
}

/// True when every TCP port in [base, base + n) can be bound on 127.0.0.1 right now (no
/// SO_REUSEADDR, so ports still in TIME_WAIT count as busy).
bool ports_free(unsigned base, unsigned n) {
  for (unsigned port = base; port < base + n; ++port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return false;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const bool ok = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
    ::close(fd);
    if (!ok) return false;
  }
  return true;
}

/// Base port of a multi-process run: slots of 80 ports (room for 64 agents + the data server) in
/// [20000, 32000), below the ephemeral range (32768-60999 here), a different slot per run and per
/// bench process, skipping slots in use.
unsigned pick_base_port(unsigned run, unsigned ports) {
  constexpr unsigned first = 20000, width = 80, slots = 150; // last port <= 20000 + 149 * 80 + 64 = 31984
  const unsigned start = static_cast<unsigned>(::getpid()) % slots + run;
  for (unsigned k = 0; k < slots; ++k) {
    const unsigned base = first + ((start + k) % slots) * width;
    if (ports_free(base, ports)) return base;
  }
  return first + (start % slots) * width; // all busy: try anyway, the run will report the failure
}

/// The cluster config of a multi-process run: node "ds" (data server + compositor) on `base`,
/// agent-1..agent-P on the ports after it. Scene and render settings come as command-line overrides.
/// connection_timeout_ms: runtime.connection_timeout (the dragon's 20 MB scene parts keep a
/// 2-core machine's middleman busy past the 500 ms default while the ring forms).
void write_cluster_config(const fs::path& file, unsigned agents, unsigned base, unsigned connection_timeout_ms) {
  std::ofstream f(file);
  f << "# written by ecove_bench_cluster\n\n[runtime]\nconnection_timeout = " << connection_timeout_ms << "\n\n"
    << "[[node]]\nname = \"ds\"\nroles = [\"data-server\", \"compositor\"]\nhost = \"127.0.0.1\"\nport = " << base
    << "\n";
  for (unsigned a = 1; a <= agents; ++a)
    f << "\n[[node]]\nname = \"agent-" << a << "\"\nroles = [\"agent\"]\nhost = \"127.0.0.1\"\nport = " << base + a
      << "\n";
}

std::string last_line(const fs::path& file) {
  std::ifstream f(file);
  std::string line, last;
  while (std::getline(f, line))
    if (!line.empty()) last = line;
  return last;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  return ::gethostname(buf, sizeof buf - 1) == 0 ? buf : "";
}

/// Fills `row` from a stats.json; false (with row["status"] set) when it is missing or malformed.
bool read_stats(const fs::path& file, json& row) {
  std::ifstream in(file);
  if (!in) {
    row["status"] = "no stats.json";
    return false;
  }
  try {
    const json s = json::parse(in);
    const json& sum = s.at("summary");
    const json& frames = s.at("frames");
    const int n = static_cast<int>(frames.size());
    const int skip = n >= min_frames_to_skip ? warmup_frames : 0;
    std::vector<double> interval, rt, encode, clt, cmp, latency;
    for (int f = skip; f < n; ++f) {
      const json& fr = frames[f];
      if (fr.contains("interval_ms")) interval.push_back(fr["interval_ms"].get<double>()); // frame 0 has none
      const json& t = fr.at("timings_ms");
      rt.push_back(t.at("RT_max").get<double>());
      encode.push_back(t.at("encode_max").get<double>());
      // null: no clock offset to the sender's host yet (stats.json's summary.clocks says why)
      if (!t.at("CLT_max").is_null()) clt.push_back(t.at("CLT_max").get<double>());
      cmp.push_back(t.at("CMP").get<double>());
      if (!t.at("latency").is_null()) latency.push_back(t.at("latency").get<double>());
    }
    const double interval_ms = bench::median(interval);
    row["faces"] = s.value("faces", 0);
    row["fragments"] = s.value("fragments", 0);
    row["frames_rendered"] = n;
    row["warmup_frames_skipped"] = skip;
    row["fps"] = sum.at("fps").get<double>(); // ecove's: (frames - 1) / time from first to last frame
    row["fps_steady"] = interval_ms > 0 ? 1e3 / interval_ms : 0.0; // 1 / median frame interval
    row["interval_ms"] = interval_ms;
    row["RT_max_ms"] = bench::median(rt);
    row["encode_max_ms"] = bench::median(encode);
    row["CLT_max_ms"] = bench::median(clt);
    row["CMP_ms"] = bench::median(cmp);
    row["latency_ms"] = bench::median(latency);
    row["bytes_per_frame"] = sum.at("bytes_per_frame").get<double>();
    row["mismatched_pixels"] = sum.value("mismatched_pixels", 0);
    row["holes"] = sum.value("holes", 0);
    row["conflicts"] = sum.value("conflicts", 0);
    // Memory: the largest node, in bytes and as a share of the whole mesh (null when ecove
    // reported no whole-mesh size, so its share_of_whole_mesh is not a share).
    double max_bytes = 0, max_share = 0;
    bool share_known = !s.at("nodes").empty();
    for (const json& node : s.at("nodes")) {
      const json& b = node.at("bytes");
      max_bytes = std::max(max_bytes, b.at("total").get<double>());
      if (b.value("whole_mesh", 0.0) <= 0) share_known = false;
      max_share = std::max(max_share, node.at("share_of_whole_mesh").get<double>());
    }
    row["max_node_bytes"] = max_bytes;
    row["max_share_of_whole_mesh"] = share_known ? json(max_share) : json(nullptr);
    row["ecove_summary"] = sum;
    row["nodes"] = s.at("nodes");
  } catch (const std::exception& e) {
    row["status"] = std::string("bad stats.json: ") + e.what();
    return false;
  }
  return true;
}

std::string fmt(const json& row, const char* key, const char* format) {
  if (!row.contains(key) || !row[key].is_number()) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, format, row[key].get<double>());
  return buf;
}

void print_table(const json& rows) {
  std::printf("%-12s %-13s %-7s %-7s %2s %7s %9s %8s %7s %7s %11s %6s  %s\n", "mesh", "runtime", "mode", "token", "P",
              "fps", "frame ms", "RT_max", "CLT", "CMP", "bytes/frame", "share", "status");
  for (const json& r : rows)
    std::printf("%-12s %-13s %-7s %-7s %2u %7s %9s %8s %7s %7s %11s %6s  %s\n", r["mesh"].get<std::string>().c_str(),
                r["runtime"].get<std::string>().c_str(), r["mode"].get<std::string>().c_str(),
                r["token"].get<std::string>().c_str(), r["agents"].get<unsigned>(), fmt(r, "fps", "%.2f").c_str(),
                fmt(r, "interval_ms", "%.2f").c_str(), fmt(r, "RT_max_ms", "%.2f").c_str(),
                fmt(r, "CLT_max_ms", "%.2f").c_str(), fmt(r, "CMP_ms", "%.2f").c_str(),
                fmt(r, "bytes_per_frame", "%.0f").c_str(),
                r.contains("max_share_of_whole_mesh") && r["max_share_of_whole_mesh"].is_number()
                    ? fmt(r, "max_share_of_whole_mesh", "%.3f").c_str()
                    : (r["status"] == "ok" ? "n/a" : "-"),
                r["status"].get<std::string>().c_str());
}

/// Per (mesh, runtime, mode, token): median frame interval at P = 4 over that at P = 1, where both ran.
json scaling(const json& rows) {
  json out = json::array();
  auto same_group = [](const json& a, const json& b) {
    return a["mesh"] == b["mesh"] && a["runtime"] == b["runtime"] && a["mode"] == b["mode"] && a["token"] == b["token"];
  };
  for (const json& one : rows) {
    if (one["agents"] != 1 || one["status"] != "ok") continue;
    for (const json& four : rows)
      if (four["agents"] == 4 && four["status"] == "ok" && same_group(one, four) &&
          one["interval_ms"].get<double>() > 0)
        out.push_back({{"mesh", one["mesh"]}, {"runtime", one["runtime"]}, {"mode", one["mode"]}, {"token", one["token"]},
                       {"interval_ms_p1", one["interval_ms"]}, {"interval_ms_p4", four["interval_ms"]},
                       {"ratio_p4_over_p1", four["interval_ms"].get<double>() / one["interval_ms"].get<double>()}});
  }
  return out;
}

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"fps and per-stage times (RT, CLT, CMP) of the ecove cluster runtime, in process and one process per node"};
  unsigned connection_timeout_ms = 3000;
  std::string meshes = "bunny.ply,dragon.ply", agents_list = "1,2,4,8", modes = "jigsaw,classic",
              tokens = "chain,overlap", runtimes = "in-process,multi-process", masks = "complement", json_file, work_dir,
              ecove = ECOVE_BINARY, cluster_sh = std::string(ECOVE_SOURCE_DIR) + "/deploy/cluster.sh";
  int frames = 20, width = 1024, height = 768, timeout_s = 600;
  app.add_option("--meshes", meshes, "Meshes (names in the mesh folder, resolved by ecove)")->capture_default_str();
  app.add_option("--agents", agents_list, "Agent counts P")->capture_default_str();
  app.add_option("--modes", modes, "jigsaw | classic")->capture_default_str();
  app.add_option("--tokens", tokens, "chain | overlap")->capture_default_str();
  app.add_option("--runtimes", runtimes, "in-process | multi-process")->capture_default_str();
  app.add_option("--connection-timeout", connection_timeout_ms,
                 "multi-process: runtime.connection_timeout, ms (the dragon's scene parts need more than the 500 ms default)")
      ->capture_default_str();
  app.add_option("--frames", frames, "Frames per run")->capture_default_str()->check(CLI::Range(1, 1000000));
  app.add_option("--width", width, "Pixels")->capture_default_str()->check(CLI::Range(1, 16384));
  app.add_option("--height", height, "Pixels")->capture_default_str()->check(CLI::Range(1, 16384));
  app.add_option("--masks", masks, "complement | flattened | exact")->capture_default_str();
  app.add_option("--json", json_file, "Write every row and the machine info here");
  app.add_option("--work-dir", work_dir, "Run folders go here (default: a fresh folder under /tmp)");
  app.add_option("--timeout", timeout_s, "Seconds before a run is killed")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--ecove", ecove, "The ecove binary")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  for (const auto& rt : bench::split_list(runtimes))
    if (rt != "in-process" && rt != "multi-process") {
      std::fprintf(stderr, "--runtimes: unknown runtime '%s' (in-process | multi-process)\n", rt.c_str());
      return 2;
    }
  std::vector<unsigned> agent_counts;
  for (const auto& p : bench::split_list(agents_list)) {
    try {
      const unsigned long n = std::stoul(p);
      if (n < 1 || n > 64) throw std::out_of_range(p);
      agent_counts.push_back(static_cast<unsigned>(n));
    } catch (const std::exception&) {
      std::fprintf(stderr, "--agents: '%s' is not an agent count in 1..64\n", p.c_str());
      return 2;
    }
  }
  if (work_dir.empty()) {
    char tmpl[] = "/tmp/ecove-bench-cluster.XXXXXX";
    if (!::mkdtemp(tmpl)) {
      std::perror("mkdtemp");
      return 1;
    }
    work_dir = tmpl;
  }
  const fs::path work = fs::absolute(work_dir);
  fs::create_directories(work);

  const auto mesh_list = bench::split_list(meshes), runtime_list = bench::split_list(runtimes),
             mode_list = bench::split_list(modes), token_list = bench::split_list(tokens);
  const std::size_t total = mesh_list.size() * runtime_list.size() * mode_list.size() * token_list.size() * agent_counts.size();
  std::fprintf(stderr, "%zu runs of %d frames at %dx%d; run folders in %s\n", total, frames, width, height, work.c_str());

  json rows = json::array();
  unsigned index = 0, mp_index = 0;
  bool interrupted = false;
  for (const auto& mesh : mesh_list)
    for (const auto& runtime : runtime_list)
      for (const auto& mode : mode_list)
        for (const auto& token : token_list)
          for (const unsigned agents : agent_counts) {
            if (interrupted) continue;
            ++index;
            char name[32];
            std::snprintf(name, sizeof name, "%03u", index);
            const fs::path dir = work / (std::string(name) + "-" + safe_name(mesh) + "-" + runtime + "-" + safe_name(mode) +
                                         "-" + safe_name(token) + "-p" + std::to_string(agents));
            fs::remove_all(dir); // no stale stats.json from an earlier bench in the same work dir
            fs::create_directories(dir);
            const fs::path out = dir / "out", log = dir / "log.txt";

            // Scene and render settings, the same for both runtimes.
            std::string args = " --mesh " + sh_quote(mesh) + " --mode " + sh_quote(mode) + " --masks " + sh_quote(masks) +
                               " --token " + sh_quote(token) + " --frames " + std::to_string(frames) + " --width " +
                               std::to_string(width) + " --height " + std::to_string(height) + " --out " +
                               sh_quote(out.string()) + " --no-png --no-reference";
            // --foreground keeps the child in our process group, so Ctrl-C reaches it; cluster.sh
            // stops its nodes by PID on TERM (the timeout) and INT.
            const std::string timeout = "timeout --foreground --kill-after=10 " + std::to_string(timeout_s) + " ";
            std::string command;
            json row = {{"mesh", mesh}, {"runtime", runtime}, {"mode", mode}, {"token", token}, {"masks", masks},
                        {"agents", agents}, {"frames", frames}, {"width", width}, {"height", height},
                        {"dir", dir.string()}};
            if (runtime == "in-process") {
              command = timeout + sh_quote(ecove) + " cluster --agents " + std::to_string(agents) + args;
            } else {
              const unsigned base = pick_base_port(mp_index++, agents + 1);
              write_cluster_config(dir / "cluster.toml", agents, base, connection_timeout_ms);
              row["base_port"] = base;
              command = "ECOVE=" + sh_quote(ecove) + " ECOVE_LOG_DIR=" + sh_quote((dir / "nodes").string()) + " " +
                        timeout + sh_quote(cluster_sh) + " " + sh_quote((dir / "cluster.toml").string()) + args;
            }
            row["command"] = command;
            std::fprintf(stderr, "[%u/%zu] %s %s %s %s P=%u ... ", index, total, mesh.c_str(), runtime.c_str(),
                         mode.c_str(), token.c_str(), agents);
            std::fflush(stderr);

            const auto t0 = clock_type::now();
            const int rc = run_shell(command + " >" + sh_quote(log.string()) + " 2>&1 </dev/null");
            const double wall_s = std::chrono::duration<double>(clock_type::now() - t0).count();
            row["exit_code"] = rc;
            row["wall_s"] = wall_s;
            if (rc == 0) {
              row["status"] = "ok";
              read_stats(out / "stats.json", row);
            } else if (rc == 124 || rc == 137) {
              row["status"] = "timeout";
            } else if (rc == 130 || rc == 128 + SIGINT) {
              row["status"] = "interrupted";
              interrupted = true;
            } else {
              row["status"] = rc < 0 ? std::string("could not run") : "exit " + std::to_string(rc);
            }
            if (row["status"] != "ok") row["log_tail"] = last_line(log);
            std::fprintf(stderr, "%s, %.1f s", row["status"].get<std::string>().c_str(), wall_s);
            if (row["status"] != "ok") std::fprintf(stderr, " (%s; see %s)", row["log_tail"].get<std::string>().c_str(), log.c_str());
            std::fprintf(stderr, "\n");
            rows.push_back(std::move(row));
          }

  print_table(rows);
  const json ratios = scaling(rows);
  if (!ratios.empty()) {
    std::printf("\nmedian frame interval, P=4 over P=1:\n");
    for (const json& s : ratios)
      std::printf("%-12s %-13s %-7s %-7s %8.2f / %8.2f ms = %.3f\n", s["mesh"].get<std::string>().c_str(),
                  s["runtime"].get<std::string>().c_str(), s["mode"].get<std::string>().c_str(),
                  s["token"].get<std::string>().c_str(), s["interval_ms_p4"].get<double>(),
                  s["interval_ms_p1"].get<double>(), s["ratio_p4_over_p1"].get<double>());
  }
  bool share_missing = false;
  for (const json& r : rows) share_missing |= r["status"] == "ok" && r.contains("max_share_of_whole_mesh") && r["max_share_of_whole_mesh"].is_null();
  if (share_missing)
    std::printf("\nshare n/a: ecove's stats.json reported bytes.whole_mesh = 0, so share_of_whole_mesh is not a share\n");
  std::fflush(stdout);

  if (!json_file.empty()) {
    const json doc = {{"machine", {{"hardware_concurrency", std::thread::hardware_concurrency()}, {"date", utc_now()},
                                   {"hostname", host_name()}}},
                      {"options", {{"meshes", meshes}, {"agents", agents_list}, {"modes", modes}, {"tokens", tokens},
                                   {"runtimes", runtimes}, {"frames", frames}, {"width", width}, {"height", height},
                                   {"masks", masks}, {"timeout_s", timeout_s}, {"ecove", ecove}, {"work_dir", work.string()},
                                   {"warmup_frames_skipped_when_frames_at_least", {{"skipped", warmup_frames},
                                                                                   {"frames", min_frames_to_skip}}}}},
                      {"rows", rows},
                      {"scaling_p4_over_p1", ratios}};
    if (!bench::write_json(json_file, doc)) return 1;
  }
  return interrupted ? 130 : 0;
}
