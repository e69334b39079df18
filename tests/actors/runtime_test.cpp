// The runtime end to end, through the built binary and deploy/cluster.sh: every test bounds its
// run with `timeout`, so a hang fails the test instead of the suite.
#include <catch2/catch.hpp>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "actors/actors.hpp"
#include "actors/cluster_config.hpp"
#include "actors/scene_slicer.hpp"
#include "actors/security/sealed_channel.hpp"
#include "actors/view_schedule.hpp"
#include "egl_test_context.hpp"
#include "render/camera.hpp"
#include "render/compare_images.hpp"
#include "render/gl_renderer.hpp"
#include "render/image.hpp"
#include "geometry/mesh_dir.hpp"
#include "port_block.hpp"
#include "run_ecove.hpp"
#include "test_meshes.hpp"

namespace fs = std::filesystem;
using namespace ecove::actors;
using ecove::testing::run_ecove;
using ecove::testing::run_shell;
using ecove::testing::temp_dir;

namespace {

nlohmann::json stats_of(const fs::path& dir) {
  std::ifstream in(dir / "stats.json");
  REQUIRE(in);
  return nlohmann::json::parse(in);
}

// The first port of this test process's loopback cluster (its block of 20, tests/port_block.hpp).
int base_port() { return ecove::testing::port_block(); }

// A loopback cluster config with `agents` agents on ports from base_port().
fs::path write_config(const fs::path& dir, unsigned agents, const std::string& extra) {
  const int base = base_port();
  std::ofstream out(dir / "cluster.toml");
  out << extra << "\n";
  // Sanitized builds run several times slower (deploy/sanitize.sh says why it sets this).
  if (const char* t = std::getenv("ECOVE_TEST_CONNECTION_TIMEOUT"); t && extra.find("[runtime]") == std::string::npos)
    out << "[runtime]\nconnection_timeout = " << std::atoi(t) << "\n";
  out << "[[node]]\nname = \"ds\"\nroles = [\"data-server\", \"compositor\"]\nport = " << base << "\n";
  for (unsigned a = 1; a <= agents; ++a)
    out << "[[node]]\nname = \"agent-" << a << "\"\nroles = [\"agent\"]\nport = " << base + int(a) << "\n";
  return dir / "cluster.toml";
}

// The IPv4 TCP ports process `pid` listens on (from /proc: its socket inodes, its namespace's
// table of sockets).
std::set<int> listening_ports(int pid) {
  const fs::path proc = "/proc/" + std::to_string(pid);
  std::set<std::string> inodes;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(proc / "fd", ec)) {
    const std::string target = fs::read_symlink(e.path(), ec).string();
    if (target.rfind("socket:[", 0) == 0) inodes.insert(target.substr(8, target.size() - 9));
  }
  std::set<int> ports;
  std::ifstream tcp(proc / "net" / "tcp");
  std::string line;
  std::getline(tcp, line); // header
  while (std::getline(tcp, line)) {
    std::istringstream in(line);
    std::string sl, local, remote, state, queues, timer, retransmits, uid, timeout, inode;
    in >> sl >> local >> remote >> state >> queues >> timer >> retransmits >> uid >> timeout >> inode;
    if (state == "0A" && inodes.count(inode)) ports.insert(std::stoi(local.substr(local.find(':') + 1), nullptr, 16));
  }
  return ports;
}

// The node processes deploy/cluster.sh started ("name host pid" lines in LOGS/pids), once there
// are `n` and `ready` holds for them (polled every 20 ms, at most 60 s; fewer when it never does).
template <class Ready> std::map<std::string, int> node_pids(const fs::path& logs, std::size_t n, Ready ready) {
  std::map<std::string, int> pids;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    std::ifstream in(logs / "pids");
    std::string name, host;
    int pid = 0;
    while (in >> name >> host >> pid) pids[name] = pid;
    if (pids.size() == n && ready(pids)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return pids;
}

// Peak resident memory of `pid` in MB (VmHWM), 0 when it is gone.
double peak_rss_mb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string key;
  while (in >> key) {
    if (key == "VmHWM:") {
      double kb = 0;
      in >> kb;
      return kb / 1024;
    }
    in.ignore(4096, '\n');
  }
  return 0;
}

} // namespace

TEST_CASE("ecove cluster: one frame end to end in one process, exact masks equal the single node", "[actors][runtime]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  const auto r = run_ecove("cluster --mesh bunny.ply --agents 3 --frames 1 --masks exact --width 160 --height 120 --out \"" +
                               dir.string() + "\"",
                           "timeout 120 ");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  // Found by name in the mesh folder: which file it took is said (issue 30).
  CHECK_THAT(r.output, Catch::Contains("ecove cluster: scene.mesh \"bunny.ply\" is " +
                                       fs::absolute(*ecove::geometry::find_mesh("bunny.ply")).lexically_normal().string() + "\n"));
  const auto s = stats_of(dir);
  CHECK(s["agents"] == 3);
  REQUIRE(s["frames"].size() == 1);
  CHECK(s["summary"]["mismatched_pixels"] == 0);
  CHECK(s["frames"][0]["mismatched_pixels"] == 0);
  CHECK(s["frames"][0]["holes"] == 0);
  CHECK(s["frames"][0]["arrival_order"].size() == 3);
  // Exact masks are every other face, in clusters culled like any others (draw counts, issue
  // 27): each agent draws part of the mesh, and the frame is still the reference (below).
  REQUIRE(s["frames"][0]["agents"].size() == 3);
  std::uint64_t own = 0;
  for (const auto& a : s["frames"][0]["agents"]) {
    const auto drawn = a["own_triangles"].get<std::uint64_t>() + a["mask_triangles"].get<std::uint64_t>();
    CHECK(drawn > 10000);
    CHECK(drawn < 69451);
    own += a["own_triangles"].get<std::uint64_t>();
  }
  CHECK(own <= 69451);
  CHECK(fs::exists(dir / "diff_0000.png"));
  CHECK_THAT(r.output, Catch::Contains("cluster ready: 3 agents"));
  // Checked here, not by the compositor's own count: this process renders the single-node
  // reference of frame 0 itself and compares it with the PNG the cluster wrote.
  cluster_config c;
  c.mesh = "bunny.ply";
  const scene sc = load_scene(c);
  auto& egl = ecove::testing::egl_test_context();
  (void)egl;
  ecove::render::gl_renderer gl(160, 120);
  gl.set_scene(sc.mesh, sc.normals, sc.bounds);
  const cull_choice cull = choose_cull(c.cull, sc.closure);
  gl.set_cull(cull.back, cull.front_ccw);
  c.width = 160;
  c.height = 120;
  const view_spec home = home_view(c); // zoomed to fit, as the run was
  const auto reference = gl.render_reference(ecove::render::orbit_camera(sc.bounds, home.yaw, home.pitch, 160.0 / 120.0, home.distance));
  const auto written = ecove::render::read_png(dir / "frame_0000.png");
  REQUIRE(written.width == 160);
  REQUIRE(written.height == 120);
  CHECK(ecove::render::compare_images(reference, written).mismatched == 0);
  CHECK(ecove::render::compare_images(reference, ecove::render::read_png(dir / "reference_0000.png")).mismatched == 0);
  // Zoomed to fit, the bunny covers 3,067-4,424 of the 19,200 pixels over 24 views (measured): a
  // blank or garbled frame fails here even if it matched a blank reference.
  CHECK(ecove::render::covered_pixels(written) > 1500);
  CHECK(s["frames"][0]["covered_pixels"] == ecove::render::covered_pixels(written));
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster: token order in both modes, overlap sends arrive in ring order", "[actors][runtime]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  for (const char* token : {"chain", "overlap"}) {
    const fs::path dir = temp_dir();
    const auto r = run_ecove(std::string("cluster --mesh bunny.ply --agents 4 --frames 6 --token ") + token +
                                 " --width 160 --height 120 --no-png --out \"" + dir.string() + "\"",
                             "timeout 120 ");
    INFO(token << "\n" << r.output);
    REQUIRE(r.exit_code == 0);
    const auto s = stats_of(dir);
    CHECK(s["token"] == token);
    REQUIRE(s["frames"].size() == 6);
    for (std::size_t f = 0; f < 6; ++f) {
      CHECK(s["frames"][f]["frame"] == f); // written in order, none skipped
      CHECK(s["frames"][f]["arrival_order"].size() == 4);
      // In one process a send turn is enqueued after the sub-image it follows, so the
      // compositor sees the ring's order (chain sends are ordered only by render time).
      if (std::string(token) == "overlap")
        CHECK(s["frames"][f]["arrival_order"] == nlohmann::json({0, 1, 2, 3}));
    }
    // What each agent drew (issue 27): its own clusters tested, those culled by each test, and
    // the own triangles drawn, which with occlusion culling on (the default) fall below the
    // owned ones after the first frame.
    std::uint64_t culled_by_occlusion = 0;
    for (const auto& fr : s["frames"]) {
      REQUIRE(fr["agents"].size() == 4);
      std::uint64_t own = 0;
      for (const auto& a : fr["agents"]) {
        const auto clusters = a["clusters"].get<std::uint64_t>();
        CHECK(clusters > 0);
        CHECK(a["culled_frustum"].get<std::uint64_t>() + a["culled_cone"].get<std::uint64_t>() +
                  a["culled_occlusion"].get<std::uint64_t>() <= clusters);
        CHECK(a["mask_triangles"].get<std::uint64_t>() > 0);
        culled_by_occlusion += a["culled_occlusion"].get<std::uint64_t>();
        own += a["own_triangles"].get<std::uint64_t>();
      }
      CHECK(own <= 69451);
      CHECK(own > 1000);
    }
    CHECK(culled_by_occlusion > 0);
    fs::remove_all(dir);
  }
}

TEST_CASE("ecove cluster: 3 tokens in flight, every frame exact and in order, each frame's sends in ring order",
          "[actors][runtime]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  {
    std::ofstream out(dir / "c.toml");
    out << "agents = 4\n[scene]\nmesh = \"bunny.ply\"\nmasks = \"exact\"\n[render]\nwidth = 160\nheight = 120\n"
           "frames = 12\n[output]\npng = false\n[runtime]\ntokens = 3\nwindow = 3\n";
  }
  const auto r = run_ecove("cluster --config \"" + (dir / "c.toml").string() + "\" --out \"" + dir.string() + "\"", "timeout 120 ");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto s = stats_of(dir);
  CHECK(s["tokens"] == 3);
  REQUIRE(s["frames"].size() == 12);
  for (std::size_t f = 0; f < 12; ++f) {
    CHECK(s["frames"][f]["frame"] == f);
    CHECK(s["frames"][f]["mismatched_pixels"] == 0);
    CHECK(s["frames"][f]["arrival_order"] == nlohmann::json({0, 1, 2, 3})); // one process: sends arrive as sent
  }
  CHECK(s["summary"]["holes"] == 0);
  fs::remove_all(dir);
}

TEST_CASE("deploy/cluster.sh --serve: only the compositor serves, and the terminal gets the live view's address and the summary",
          "[actors][runtime][multiprocess]") {
  const fs::path dir = temp_dir();
  const auto config = write_config(dir, 2, "[scene]\nmesh = \"gaea-sphere:5\"\n[render]\nwidth = 64\nheight = 48\nframes = 6\n"
                                           "[output]\npng = false\n");
  // Before issue 30 every node got --serve, and the agents refused it ("does not composite").
  const auto r = run_shell("ECOVE=\"" ECOVE_BINARY "\" ECOVE_LOG_DIR=\"" + (dir / "logs").string() + "\" timeout 120 \"" +
                           ECOVE_SOURCE_DIR "/deploy/cluster.sh\" \"" + config.string() + "\" --serve 127.0.0.1:0 --out \"" +
                           (dir / "out").string() + "\"");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK(std::regex_search(r.output, std::regex("deploy/cluster.sh: ds: live view at http://127\\.0\\.0\\.1:[0-9]+/")));
  CHECK_THAT(r.output, Catch::Contains("ds: 6 frames,") && Catch::Contains("every node's log is in"));
  CHECK_THAT(r.output, !Catch::Contains("does not composite"));
  fs::remove_all(dir);
}

TEST_CASE("deploy/cluster.sh: with runtime.direct_links = false agents listen nowhere and open no link, frames exact",
          "[actors][runtime][multiprocess]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  const auto config = write_config(dir, 2, "[scene]\nmesh = \"bunny.ply\"\nmasks = \"exact\"\n[render]\nwidth = 160\n"
                                           "height = 120\nframes = 40\n[output]\npng = false\n[runtime]\ndirect_links = false\n");
  ecove::testing::result r{-1, ""};
  std::thread run([&] {
    r = run_shell("ECOVE=\"" ECOVE_BINARY "\" ECOVE_LOG_DIR=\"" + (dir / "logs").string() + "\" timeout 120 \"" +
                  ECOVE_SOURCE_DIR "/deploy/cluster.sh\" \"" + config.string() + "\" --out \"" + (dir / "out").string() + "\"");
  });
  auto pids = node_pids(dir / "logs", 3, [](auto& p) { return listening_ports(p["ds"]).count(base_port()) > 0; });
  REQUIRE(pids.size() == 3);
  CHECK(listening_ports(pids["agent-1"]).empty());
  CHECK(listening_ports(pids["agent-2"]).empty());
  run.join();
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto s = stats_of(dir / "out");
  REQUIRE(s["frames"].size() == 40);
  for (std::size_t f = 0; f < 40; ++f) CHECK(s["frames"][f]["mismatched_pixels"] == 0);
  for (int a = 1; a <= 2; ++a) {
    std::ifstream in(dir / "logs" / ("agent-" + std::to_string(a) + ".log"));
    const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    INFO(log);
    CHECK_THAT(log, Catch::Contains("sealed links:"));
    CHECK_THAT(log, !Catch::Contains("direct links"));
  }
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster: an agent that never sends stops the run, named, within the frame timeout", "[actors][runtime]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  std::ofstream(dir / "silent.toml") << "agents = 3\n[faults]\nsilent_agents = [\"agent-2\"]\n[runtime]\nframe_timeout = 1.0\n"
                                     << "[render]\nwidth = 160\nheight = 120\nframes = 5\n";
  const auto r = run_ecove("cluster --config \"" + (dir / "silent.toml").string() + "\" --out \"" + dir.string() + "\"",
                           "timeout 60 ");
  INFO(r.output);
  CHECK(r.exit_code == 1); // not 124: it did not hang
  // The bound is the config's 1 s plus 5 us for each triangle of the busiest agent (the bunny's
  // 69,451 faces over 3 agents and their masks: about 0.1 s more).
  CHECK_THAT(r.output, Catch::Contains("frame 0 still incomplete after 1.") &&
                           Catch::Contains(" s (runtime.frame_timeout 1 s + 5 us a triangle, ") &&
                           Catch::Contains("no sub-image from agent-2"));
  CHECK_FALSE(fs::exists(dir / "stats.json"));
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster / node: bad configs and a port in use are clear errors", "[actors][runtime]") {
  const fs::path dir = temp_dir();
  std::ofstream(dir / "bad.toml") << "[render]\nframes = 3\ncolour = \"red\"\n";
  auto r = run_ecove("cluster --config \"" + (dir / "bad.toml").string() + "\"", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("bad.toml:3: render.colour: unknown key"));
  r = run_ecove("cluster --config \"" + (dir / "missing.toml").string() + "\"", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("missing.toml: cannot read the config file"));
  r = run_ecove("cluster --mesh nothing_here.ply", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("scene.mesh: no file \"nothing_here.ply\""));

  // Hold a port, then ask the data server to listen on it.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  REQUIRE(::listen(fd, 1) == 0);
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);
  std::ofstream(dir / "busy.toml") << "[scene]\nmesh = \"gaea-sphere:5\"\n[[node]]\nname = \"ds\"\nroles = [\"data-server\", \"compositor\"]\nport = "
                                   << port << "\n[[node]]\nname = \"a\"\nroles = [\"agent\"]\nport = " << port + 1 << "\n";
  // No cluster key yet: the error names the key file and how to make one.
  r = run_ecove("node --config \"" + (dir / "busy.toml").string() + "\" --id ds", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("busy.toml: runtime.key_file: no cluster key at " + (dir / "cluster.key").string()) &&
                           Catch::Contains("ecove keygen --out"));
  // A key file that is not a key: named, and its text not echoed.
  std::ofstream(dir / "cluster.key") << "ecove-key-v1:not-base64-at-all-but-secret\n";
  r = run_ecove("node --config \"" + (dir / "busy.toml").string() + "\" --id ds", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("cluster.key"));
  CHECK_THAT(r.output, !Catch::Contains("not-base64-at-all-but-secret"));
  fs::remove(dir / "cluster.key");
  REQUIRE(run_ecove("keygen --out \"" + (dir / "cluster.key").string() + "\"", "timeout 30 ").exit_code == 0);
  // The live view on a port in use, an address that is not one, --serve on a node that does not
  // composite: each named, exit 1, before anything starts.
  r = run_ecove("cluster --mesh gaea-sphere:5 -p 1 --serve " + std::to_string(port), "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("web view: cannot listen on 127.0.0.1:" + std::to_string(port) + " (web.serve)"));
  r = run_ecove("cluster --mesh gaea-sphere:5 -p 1 --serve example.org:80", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("web.serve") && Catch::Contains("dotted IPv4"));
  r = run_ecove("node --config \"" + (dir / "busy.toml").string() + "\" --id a --serve 0", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("--serve: node a does not composite (ds does"));
  r = run_ecove("node --config \"" + (dir / "busy.toml").string() + "\" --id ds", "timeout 30 ");
  ::close(fd);
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("node ds: cannot listen on 127.0.0.1:" + std::to_string(port)));
  // Only the nodes that read the scene need its file: the data server refuses a missing mesh at
  // once, an agent starts without it (and here finds no data server within the startup timeout).
  std::ofstream(dir / "nomesh.toml") << "[scene]\nmesh = \"not_here.ply\"\n[runtime]\nstartup_timeout = 1\n[[node]]\nname = \"ds\"\n"
                                     << "roles = [\"data-server\", \"compositor\"]\nport = " << port << "\n[[node]]\nname = \"a\"\n"
                                     << "roles = [\"agent\"]\nport = " << port + 1 << "\n";
  r = run_ecove("node --config \"" + (dir / "nomesh.toml").string() + "\" --id ds", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("scene.mesh: no file \"not_here.ply\""));
  r = run_ecove("node --config \"" + (dir / "nomesh.toml").string() + "\" --id a", "timeout 30 ");
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, !Catch::Contains("not_here.ply") &&
                           Catch::Contains("no data server at 127.0.0.1:" + std::to_string(port) + " after 1 s"));
  r = run_ecove("node --config \"" + (dir / "busy.toml").string() + "\" --id nobody", "timeout 30 ");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("no node named \"nobody\" (nodes: ds, a)"));
  // A seed that does not resolve, or has no port: said at once, exit 1 (this hung forever: the
  // error was thrown after the actor system existed).
  for (const auto& [seed, said] : {std::pair{"nosuchhost.invalid:4700", "cannot resolve 'nosuchhost.invalid'"},
                                   {"localhost:47x0", "is not HOST:PORT with a port from 1 to 65535"},
                                   {"localhost", "expected HOST:PORT"}}) {
    const auto t0 = std::chrono::steady_clock::now();
    r = run_ecove("node --config \"" + (dir / "busy.toml").string() + "\" --id a --join " + seed, "timeout 30 ");
    INFO(seed << ": " << r.output);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.output, Catch::Contains(said) && Catch::Contains(seed));
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10));
  }
  fs::remove_all(dir);
}

TEST_CASE("deploy/cluster.sh: 4 agent processes on loopback, 200 frames equal to the single-node reference, "
          "every node listening at its port only, agents linked directly, the 32-byte BASP exploit harmless",
          "[actors][runtime][multiprocess]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  const auto config = write_config(dir, 4, "[scene]\nmesh = \"bunny.ply\"\nmasks = \"exact\"\n"
                                           "[render]\nwidth = 160\nheight = 120\nframes = 200\n[output]\npng = false\n");
  ecove::testing::result r{-1, ""};
  std::thread run([&] {
    r = run_shell("ECOVE=\"" ECOVE_BINARY "\" ECOVE_LOG_DIR=\"" + (dir / "logs").string() + "\" timeout 300 \"" +
                  ECOVE_SOURCE_DIR "/deploy/cluster.sh\" \"" + config.string() + "\" --out \"" + (dir / "out").string() + "\"");
  });
  // While it runs: each node process listens on TCP at its configured port only (the data
  // server for joins, an agent for its peers' direct links). CAF's middleman takes its
  // connections from the tunnels in-process, so there is no local port to send BASP to. The
  // issue's 32 bytes (a BASP header announcing 1 GiB) sent to a node's port meet the sealed
  // handshake.
  // Every node listening before any is looked at: the processes start in parallel, and under
  // ASan with other tests beside it agent-1 was once not listening yet when agent-4 was.
  auto pids = node_pids(dir / "logs", 5, [](auto& p) {
    if (!listening_ports(p["ds"]).count(base_port())) return false;
    for (int a = 1; a <= 4; ++a)
      if (!listening_ports(p["agent-" + std::to_string(a)]).count(base_port() + a)) return false;
    return true;
  });
  REQUIRE(pids.size() == 5);
  std::map<std::string, std::set<int>> listens;
  for (const auto& [name, pid] : pids) listens[name] = listening_ports(pid);
  CHECK(listens["ds"] == std::set<int>{base_port()});
  for (int a = 1; a <= 4; ++a) CHECK(listens["agent-" + std::to_string(a)] == std::set<int>{base_port() + a});
  const unsigned char exploit[32] = {1, 0, 0, 0, 0x40, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 3};
  std::vector<int> hostile;
  for (int i = 0; i < 4; ++i) { // 3 to the data server, 1 to agent-2
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(base_port() + (i == 3 ? 2 : 0)));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    CHECK(::send(fd, exploit, sizeof exploit, MSG_NOSIGNAL) == 32);
    hostile.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const double peak_mb = peak_rss_mb(pids["ds"]);
  for (int fd : hostile) ::close(fd);
  run.join();
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  // Measured: about 150 MB for the bunny; the exploit took it to 848 MB before.
  CHECK(peak_mb < 400);
  const auto s = stats_of(dir / "out");
  REQUIRE(s["frames"].size() == 200);
  for (std::size_t f = 0; f < 200; ++f) {
    CHECK(s["frames"][f]["frame"] == f);
    CHECK(s["frames"][f]["mismatched_pixels"] == 0);
    CHECK(s["frames"][f]["covered_pixels"].get<std::size_t>() > 1500); // zoomed to fit: 3,067-4,424 over 24 views
  }
  CHECK(s["summary"]["holes"] == 0);
  CHECK(s["summary"]["conflicts"] == 0);
  // Each agent linked to its next agent directly (the compositor shares the data server's
  // node, which it reached already), and nothing failed.
  for (int a = 1; a <= 4; ++a) {
    std::ifstream in(dir / "logs" / ("agent-" + std::to_string(a) + ".log"));
    const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    INFO("agent-" << a << ":\n" << log);
    CHECK_THAT(log, Catch::Contains("direct links: 1 opened, 0 failed"));
  }
  // Every node process was started by the script and is gone.
  for (const auto& [name, pid] : pids) CHECK(::kill(pid, 0) != 0);
  fs::remove_all(dir);
}

TEST_CASE("deploy/cluster.sh: a scene part larger than its agent can hold is refused before it is sent, agent and sizes "
          "named, and the run ends", "[actors][runtime][multiprocess]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  // Exact masks: each agent's part is the whole bunny (about 3 MB); its node says it holds 2 MB.
  const auto config = write_config(dir, 2, "[scene]\nmesh = \"bunny.ply\"\nmasks = \"exact\"\n"
                                           "[render]\nwidth = 160\nheight = 120\nframes = 5\n[output]\npng = false\n");
  const auto r = run_shell("ECOVE=\"" ECOVE_BINARY "\" ECOVE_MAX_TRANSFER_BYTES=2097152 ECOVE_LOG_DIR=\"" + (dir / "logs").string() +
                           "\" timeout 120 \"" ECOVE_SOURCE_DIR "/deploy/cluster.sh\" \"" + config.string() + "\" --out \"" +
                           (dir / "out").string() + "\"");
  std::ifstream in(dir / "logs" / "ds.log");
  const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  INFO(r.output << "\nds.log:\n" << log);
  CHECK(r.exit_code == 1);
  // The first ring is in join order, so the agent refused is whichever joined first.
  CHECK(std::regex_search(log, std::regex("agent agent-[12]'s scene part is [0-9]+ MiB .*more than the 2 MiB its node can hold")));
  CHECK_THAT(log, !Catch::Contains("bulk transfer")); // refused before a chunk went, not by the agent
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster: with a level of detail the agents draw full detail until their levels are in, then fewer triangles, "
          "every frame written and close to the reference",
          "[actors][runtime][lod]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  const fs::path dir = temp_dir();
  const auto r = run_ecove("cluster --mesh bunny.ply --agents 2 --frames 60 --lod on --lod-error 0.25 --width 320 --height 240 "
                           "--no-png --out \"" + dir.string() + "\"",
                           "timeout 120 ");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto s = stats_of(dir);
  REQUIRE(s["frames"].size() == 60);
  std::size_t coarse = 0, worst = 0;
  for (const auto& f : s["frames"]) {
    REQUIRE(f["agents"].size() == 2);
    bool levels = false;
    for (const auto& a : f["agents"]) {
      const auto cut = a["own_cut"].get<std::uint64_t>();
      CHECK(a["own_triangles"].get<std::uint64_t>() <= cut);
      levels |= a["lod_level"].get<double>() > 0.0;
      if (a["lod_level"].get<double>() > 0.0) CHECK(cut < 69451 / 2);
    }
    coarse += levels;
    worst = std::max<std::size_t>(worst, f["visibly_wrong_pixels"].get<std::size_t>());
  }
  CHECK(coarse > 30); // the bunny's levels take a fraction of a second to build (measured: in from frame 2)
  CHECK(s["frames"][59]["agents"][0]["lod_level"].get<double>() > 0.0);
  // At 0.25 px, measured: at most 92 of 76,800 pixels off by more than 16/255 in a frame (2,045
  // at 1 px); 400 leaves 4x.
  CHECK(worst <= 400);
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster: drawing only the masks that can cover an agent's pixels changes no pixel", "[actors][runtime]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  nlohmann::json runs[2];
  const char* flags[2] = {"", " --no-scissor"};
  for (int k = 0; k < 2; ++k) {
    const fs::path dir = temp_dir();
    const auto r = run_ecove(std::string("cluster --mesh bunny.ply --agents 4 --frames 4 --width 320 --height 240 --no-png") +
                                 flags[k] + " --out \"" + dir.string() + "\"",
                             "timeout 120 ");
    INFO(r.output);
    REQUIRE(r.exit_code == 0);
    runs[k] = stats_of(dir);
    fs::remove_all(dir);
  }
  // Flattened masks differ from the reference at a few pixels; culling must not change which.
  CHECK(runs[0]["summary"]["mismatched_pixels"] == runs[1]["summary"]["mismatched_pixels"]);
  CHECK(runs[0]["summary"]["conflicts"] == runs[1]["summary"]["conflicts"]);
  for (std::size_t f = 0; f < 4; ++f) {
    CHECK(runs[0]["frames"][f]["mismatched_pixels"] == runs[1]["frames"][f]["mismatched_pixels"]);
    CHECK(runs[0]["frames"][f]["psnr_db"] == runs[1]["frames"][f]["psnr_db"]);
  }
  CHECK(runs[1]["summary"]["mismatched_pixels"].get<int>() > 0); // the comparison has something to compare
}

TEST_CASE("ecove keygen: a key the sealed channel reads back, a key file is new and private", "[actors][security]") {
  auto r = run_ecove("keygen", "timeout 30 ");
  REQUIRE(r.exit_code == 0);
  const auto line = r.output.substr(0, r.output.find('\n'));
  CHECK_NOTHROW(ecove::security::cluster_key::from_text(line));
  CHECK_THAT(r.output, Catch::Contains("key id " + ecove::security::cluster_key::from_text(line).id().hex()));
  const fs::path dir = temp_dir();
  const auto file = dir / "cluster.key";
  r = run_ecove("keygen --out \"" + file.string() + "\"", "timeout 30 ");
  REQUIRE(r.exit_code == 0);
  CHECK((fs::status(file).permissions() & (fs::perms::group_all | fs::perms::others_all)) == fs::perms::none);
  CHECK_NOTHROW(ecove::security::cluster_key::from_file(file));
  const auto before = fs::file_size(file);
  r = run_ecove("keygen --out \"" + file.string() + "\"", "timeout 30 "); // never overwrites a key
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("File exists"));
  CHECK(fs::file_size(file) == before);
  fs::remove_all(dir);
}

TEST_CASE("ecove render and ecove cluster: a stop signal leaves timings.json / stats.json of the frames done, exit 128 + N",
          "[actors][runtime]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runs render the bunny")) return;
  const fs::path dir = temp_dir();
  // Both would run for an hour; each gets its signal once a progress line says 100 frames are
  // written (the cluster's first line is frame 1's; however slow the build: a fixed wait was too
  // short under ASan).
  const std::string render = "\"" ECOVE_BINARY "\" render \"" + ecove::geometry::find_mesh("bunny.ply")->string() +
                             "\" --frames 100000 --width 160 --height 120 --no-png --out \"" + (dir / "render").string() + "\"";
  const std::string cluster = "\"" ECOVE_BINARY "\" cluster --mesh bunny.ply --agents 2 --frames 100000 --width 160 --height 120 "
                              "--no-png --out \"" + (dir / "cluster").string() + "\"";
  for (const auto& [command, sig, code, file] : {std::tuple{render, "TERM", 143, "render/timings.json"},
                                                 {cluster, "INT", 130, "cluster/stats.json"}}) {
    // (timeout passes the signal on to the command.)
    const std::string log = (dir / "log").string();
    const auto r = run_shell("{ timeout 300 " + command + " 2>\"" + log + "\" & pid=$!; for i in $(seq 2400); do grep -q '^frame [0-9][0-9][0-9]' \"" +
                             log + "\" && break; kill -0 $pid 2>/dev/null || break; sleep 0.1; done; kill -" + sig +
                             " $pid; wait $pid; echo \"rc=$?\"; cat \"" + log + "\"; }");
    INFO(r.output);
    CHECK_THAT(r.output, Catch::Contains("rc=" + std::to_string(code)));
    CHECK_THAT(r.output, Catch::Contains(std::string("stopped by SIG") + sig));
    std::ifstream in(dir / file);
    REQUIRE(in);
    const auto doc = nlohmann::json::parse(in);
    const auto done = doc["stopped_early"]["frames_done"].get<std::size_t>();
    CHECK(doc["stopped_early"]["signal"] == std::string("SIG") + sig);
    CHECK(done >= 100);
    CHECK(done < 100000);
    CHECK(doc["frames"].size() == done);
    for (const auto& f : doc["frames"]) CHECK(f["mismatched_pixels"].get<std::size_t>() < 50);
  }
  fs::remove_all(dir);
}

TEST_CASE("ecove node: a compositor and an agent in time namespaces (CLOCK_MONOTONIC 1000 s and 500 s ahead): stats.json's "
          "CLT and latency stay in ms, converted with the gossip's clock offsets",
          "[actors][runtime][multiprocess][clock][slow]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the runtime renders the bunny")) return;
  // Linux time namespaces need CAP_SYS_ADMIN (root) and kernel 5.6; without them this says so,
  // and fails where the suite must check everything (CI).
  if (run_shell("unshare --time --fork --monotonic 1000 --boottime 1000 true").exit_code != 0) {
    if (ecove::testing::meshes_required()) FAIL("unshare --time is not permitted here (needs root and Linux >= 5.6)");
    WARN("skipped: unshare --time is not permitted here (needs root and Linux >= 5.6)");
    SUCCEED();
    return;
  }
  const fs::path dir = temp_dir();
  const int base = base_port();
  {
    std::ofstream out(dir / "cluster.toml");
    out << "[scene]\nmesh = \"bunny.ply\"\nmasks = \"exact\"\n[render]\nwidth = 160\nheight = 120\nframes = 60\n"
           "[output]\npng = false\n";
    const char* names[] = {"ds", "comp", "agent-1", "agent-2"};
    const char* roles[] = {"\"data-server\"", "\"compositor\"", "\"agent\"", "\"agent\""};
    for (int i = 0; i < 4; ++i) out << "[[node]]\nname = \"" << names[i] << "\"\nroles = [" << roles[i] << "]\nport = " << base + i << "\n";
  }
  REQUIRE(run_ecove("keygen --out \"" + (dir / "cluster.key").string() + "\"").exit_code == 0);
  const std::string node = "timeout 120 \"" ECOVE_BINARY "\" node --config \"" + (dir / "cluster.toml").string() + "\" --out \"" +
                           (dir / "out").string() + "\" --id ";
  const std::string ns = "timeout 120 unshare --time --fork --boottime ";
  const auto log = [&](const char* name) { return " > \"" + (dir / name).string() + ".log\" 2>&1 & "; };
  const auto r = run_shell("cd \"" + dir.string() + "\" && " + node + "ds" + log("ds") + "ds=$!; sleep 0.3; " +
                           ns + "1000 --monotonic 1000 " + node.substr(12) + "comp" + log("comp") +
                           ns + "500 --monotonic 500 " + node.substr(12) + "agent-1" + log("agent-1") +
                           node + "agent-2" + log("agent-2") + "wait $ds; rc=$?; wait; exit $rc");
  std::string logs;
  for (const char* n : {"ds", "comp", "agent-1", "agent-2"}) {
    std::ifstream in(dir / (std::string(n) + ".log"));
    logs += std::string("--- ") + n + "\n" + std::string(std::istreambuf_iterator<char>(in), {});
  }
  INFO(logs);
  REQUIRE(r.exit_code == 0);
  const auto s = stats_of(dir / "out");
  REQUIRE(s["frames"].size() == 60);
  // Before issue 14 every frame read about 1,000,000 ms here (1,000,016 ms median, measured).
  std::size_t converted = 0;
  for (const auto& f : s["frames"]) {
    const auto& t = f["timings_ms"];
    if (t["CLT_max"].is_null() || t["latency"].is_null()) continue; // no offset yet: not guessed
    ++converted;
    CHECK(t["CLT_max"].get<double>() > -1.0); // an error bound below 1 ms, measured ~0.1 ms
    CHECK(t["CLT_max"].get<double>() < 5000.0);
    CHECK(t["latency"].get<double>() > 0.0);
    CHECK(t["latency"].get<double>() < 5000.0);
    CHECK(f["clock_error_ms"]["latency"].get<double>() < 50.0);
  }
  CHECK(converted >= 54); // measured: all 60
  // The compositor's view: the data server and agent-2 1000 s behind it, agent-1 500 s.
  std::map<std::string, double> expected = {{"127.0.0.1:" + std::to_string(base), -1e6},
                                            {"127.0.0.1:" + std::to_string(base + 2), -5e5},
                                            {"127.0.0.1:" + std::to_string(base + 3), -1e6}};
  const auto& members = s["summary"]["clocks"]["members"];
  REQUIRE(members.size() == 3);
  for (const auto& m : members) {
    const std::string who = m["member"];
    REQUIRE(expected.count(who));
    INFO(who << ": offset " << m["offset_ms"] << " ms, bound " << m["error_ms"] << " ms");
    CHECK(std::abs(m["offset_ms"].get<double>() - expected[who]) <= m["error_ms"].get<double>());
    CHECK(m["error_ms"].get<double>() < 50.0);
  }
  fs::remove_all(dir);
}
