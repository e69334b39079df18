#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

#include "actors/actors.hpp"
#include "actors/cluster_config.hpp"

using namespace ecove::actors;

namespace {

std::string error_of(const std::string& text) {
  try {
    parse_cluster_config(text, "t.toml");
  } catch (const config_error& e) {
    return e.what();
  }
  return "(no error)";
}

} // namespace

TEST_CASE("cluster config: the shipped files parse, and defaults.toml repeats the built-in defaults", "[actors][config]") {
  const auto d = read_cluster_config(ECOVE_SOURCE_DIR "/config/defaults.toml");
  const cluster_config built_in;
  CHECK(d.mesh == built_in.mesh);
  CHECK(d.schema == built_in.schema);
  CHECK(d.masks == built_in.masks);
  CHECK(d.mask_tolerance == built_in.mask_tolerance);
  CHECK(d.mode == built_in.mode);
  CHECK(d.token == built_in.token);
  CHECK(d.width == built_in.width);
  CHECK(d.height == built_in.height);
  CHECK(d.pitch == built_in.pitch);
  CHECK(d.frames == built_in.frames);
  CHECK(d.out_dir == built_in.out_dir);
  CHECK(d.threads == built_in.threads);
  CHECK(d.window == built_in.window);
  CHECK(d.frame_timeout == built_in.frame_timeout);
  CHECK(d.heartbeat_interval == built_in.heartbeat_interval);
  CHECK(d.connection_timeout == built_in.connection_timeout);
  CHECK(d.gossip == built_in.gossip);
  CHECK(d.key_file == built_in.key_file);
  CHECK(d.accept_key_files == built_in.accept_key_files);
  CHECK(d.agents().size() == 4);
  const auto l = read_cluster_config(ECOVE_SOURCE_DIR "/config/local-4.toml");
  CHECK(l.agents().size() == 4);
  CHECK(l.data_server().name == "ds");
  CHECK(l.data_server().port == 4700);
  CHECK(l.compositor() == nullptr); // the data server's node composites
  CHECK(l.masks == mask_mode::exact);
}

TEST_CASE("cluster config: bad input names the file, the line and the key", "[actors][config]") {
  CHECK_THAT(error_of("[render]\nwidht = 3\n"), Catch::Contains("t.toml:2") && Catch::Contains("render.widht") &&
                                                     Catch::Contains("unknown key"));
  CHECK_THAT(error_of("[render]\nwidth = \"big\"\n"), Catch::Contains("t.toml:2") && Catch::Contains("render.width") &&
                                                           Catch::Contains("expected an integer"));
  CHECK_THAT(error_of("[render]\nwidth = 0\n"), Catch::Contains("render.width") && Catch::Contains("1 to 16384"));
  CHECK_THAT(error_of("[render]\nmode = \"sort-first\"\n"), Catch::Contains("render.mode") && Catch::Contains("expected jigsaw or classic, got \"sort-first\""));
  CHECK_THAT(error_of("[output]\npng = 1\n"), Catch::Contains("output.png") && Catch::Contains("true or false"));
  CHECK_THAT(error_of("[runtime]\nframe_timeout = -1\n"), Catch::Contains("runtime.frame_timeout"));
  // inf and 1e308 overflowed the cast to nanoseconds; a day is the bound.
  CHECK_THAT(error_of("[runtime]\nframe_timeout = inf\n"), Catch::Contains("runtime.frame_timeout") && Catch::Contains("86400"));
  CHECK_THAT(error_of("[runtime]\nstartup_timeout = 1e308\n"), Catch::Contains("runtime.startup_timeout"));
  CHECK(error_of("[runtime]\nframe_timeout = 86400\nstartup_timeout = 0.5\n") == "(no error)");
  CHECK_THAT(error_of("bogus = 1\n"), Catch::Contains("t.toml:1") && Catch::Contains("bogus"));
  CHECK_THAT(error_of("[render\n"), Catch::Contains("t.toml:1"));
  CHECK_THAT(error_of("render = 3\n"), Catch::Contains("expected a table [render]"));
  const std::string two = "[[node]]\nname='a'\nroles=['data-server','compositor']\nport=1\n"
                          "[[node]]\nname='b'\nroles=['agent']\nport=2\n";
  CHECK(error_of(two) == "(no error)");
  CHECK_THAT(error_of(two + "[[node]]\nname='b'\nroles=['agent']\nport=3\n"), Catch::Contains("\"b\" appears twice"));
  CHECK_THAT(error_of(two + "[[node]]\nname='c'\nroles=['agent']\nport=2\n"), Catch::Contains("given to two nodes"));
  CHECK_THAT(error_of(two + "[[node]]\nname='c'\nroles=['renderer']\nport=3\n"), Catch::Contains("renderer"));
  CHECK_THAT(error_of("[[node]]\nname='b'\nroles=['agent']\nport=2\n"), Catch::Contains("one \"data-server\"") && Catch::Contains("found none"));
  // A second data server is a standby, which serves nothing else.
  CHECK(error_of(two + "[[node]]\nname='ds2'\nroles=['data-server']\nport=4\n") == "(no error)");
  CHECK_THAT(error_of(two + "[[node]]\nname='ds2'\nroles=['data-server', 'compositor']\nport=4\n"),
             Catch::Contains("node \"ds2\".roles") && Catch::Contains("standby"));
  CHECK_THAT(error_of(two + "[[node]]\nname='c'\nroles=['agent']\nport=70000\n"), Catch::Contains("node.port") &&
                                                                                     Catch::Contains("70000"));
  CHECK_THAT(error_of("agents = 2\n" + two), Catch::Contains("not both"));
  CHECK_THAT(error_of("[faults]\nsilent_agents = ['nobody']\n"), Catch::Contains("faults.silent_agents"));
  CHECK_THAT(error_of(two + "[[node]]\nname='c'\nroles=['agent']\nhost='render-7.invalid'\nport=3\n"),
             Catch::Contains("node \"c\".host") && Catch::Contains("IPv4"));
  CHECK(error_of(two + "[[node]]\nname='c'\nroles=['agent']\nhost='localhost'\nport=3\n") == "(no error)");
  CHECK_THAT(error_of(two + "[[node]]\nname='c'\nroles=['agent']\nhost=\"1.2.3.4\\u0000x\"\nport=3\n"),
             Catch::Contains("node \"c\".host") && Catch::Contains("1.2.3.4\\x00x")); // found by the fuzzer
  CHECK_THAT(error_of("[runtime]\ngossip = \"wan\"\n"), Catch::Contains("runtime.gossip") && Catch::Contains("expected fast or lan"));
  CHECK_THAT(error_of("[runtime]\nkey_file = 7\n"), Catch::Contains("t.toml:2") && Catch::Contains("runtime.key_file"));
  // The live view's address: [HOST:]PORT, HOST a dotted IPv4 address or localhost.
  CHECK(error_of("[web]\nserve = \"8080\"\n") == "(no error)");
  CHECK(error_of("[web]\nserve = \"localhost:0\"\n") == "(no error)");
  CHECK_THAT(error_of("[web]\nserve = \"65536\"\n"), Catch::Contains("web.serve") && Catch::Contains("0 to 65535"));
  CHECK_THAT(error_of("[web]\nserve = \"view.example:80\"\n"), Catch::Contains("web.serve") && Catch::Contains("dotted IPv4"));
  CHECK_THAT(error_of("[web]\nserve = \":\"\n"), Catch::Contains("web.serve"));
  CHECK_THAT(error_of("[render]\npitch = 89.5\n"), Catch::Contains("render.pitch") && Catch::Contains("[-89, 89]"));
}

TEST_CASE("serve address: host and port, 127.0.0.1 by default, loopback told apart", "[actors][config][web]") {
  const auto a = parse_serve_address("8080");
  CHECK(a.host == "127.0.0.1");
  CHECK(a.port == 8080);
  CHECK(a.loopback());
  const auto b = parse_serve_address("0.0.0.0:0");
  CHECK(b.host == "0.0.0.0");
  CHECK(b.port == 0);
  CHECK_FALSE(b.loopback());
  CHECK(parse_serve_address("localhost:9").host == "127.0.0.1");
  CHECK(parse_serve_address("127.0.0.2:9").loopback());
  CHECK_FALSE(parse_serve_address("10.0.0.1:9").loopback());
  CHECK_THROWS_WITH(parse_serve_address("-1"), Catch::Contains("the port is not a number"));
  CHECK_THROWS_WITH(parse_serve_address("1.2.3:80"), Catch::Contains("dotted IPv4"));
  CHECK_THROWS_WITH(parse_serve_address("999999"), Catch::Contains("0 to 65535"));
}

TEST_CASE("cluster config: a node may keep the mesh at its own path, which replaces scene.mesh only as that node reads it",
          "[actors][config]") {
  const std::string ds = "[scene]\nmesh='bunny.ply'\n[[node]]\nname='ds'\nroles=['data-server','compositor']\nport=4700\n";
  const auto c = parse_cluster_config(ds + "[[node]]\nname='ds-2'\nroles=['data-server']\nport=4701\nmesh='/srv/m/bunny.ply'\n"
                                               "[[node]]\nname='a'\nroles=['agent']\nport=4702\n",
                                      "t.toml");
  CHECK(c.node("ds-2").mesh == std::optional<std::string>("/srv/m/bunny.ply"));
  CHECK_FALSE(c.node("ds").mesh);
  CHECK(c.as_seen_by(c.node("ds-2")).mesh == "/srv/m/bunny.ply");
  CHECK(c.as_seen_by(c.node("ds")).mesh == "bunny.ply");
  CHECK(c.mesh == "bunny.ply");
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nmesh=''\n"),
             Catch::Contains("t.toml:11") && Catch::Contains("node \"a\".mesh") && Catch::Contains("non-empty string"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nmesh=3\n"),
             Catch::Contains("t.toml:11") && Catch::Contains("node \"a\".mesh"));
}

TEST_CASE("cluster config: host names resolve to IPv4 where the file is read, and ssh users and options come per cluster and per node",
          "[actors][config]") {
  const std::string ds = "[[node]]\nname='ds'\nroles=['data-server','compositor']\nhost='localhost'\nport=4700\n";
  const auto c = parse_cluster_config("[ssh]\nuser='render'\noptions=['-p', '2222']\n" + ds +
                                          "[[node]]\nname='a'\nroles=['agent']\nhost='10.77.0.12'\nport=4700\n"
                                          "ssh_user='root'\nssh_options=['-o', 'ConnectTimeout=5']\n"
                                          "[[node]]\nname='b'\nroles=['agent']\nhost='10.77.0.13'\nport=4700\nssh_options=[]\n",
                                      "t.toml");
  CHECK(c.data_server().host == "127.0.0.1"); // the address, for the overlay and the tunnels
  CHECK(c.data_server().ssh_host() == "localhost"); // the name, for ssh
  CHECK(c.ssh_user_of(c.data_server()) == "render");
  CHECK(c.ssh_options_of(c.data_server()) == std::vector<std::string>{"-p", "2222"});
  CHECK(c.ssh_user_of(c.node("a")) == "root");
  CHECK(c.ssh_options_of(c.node("a")) == std::vector<std::string>{"-o", "ConnectTimeout=5"});
  CHECK(c.ssh_user_of(c.node("b")) == "render");
  CHECK(c.ssh_options_of(c.node("b")).empty()); // an empty list overrides too
  CHECK(c.node("b").ssh_host() == "10.77.0.13");
  // "localhost" and 127.0.0.1 are the same place: one port for one node.
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nhost='127.0.0.1'\nport=4700\n"),
             Catch::Contains("127.0.0.1:4700 is given to two nodes"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nhost='no-such-host.invalid'\n"),
             Catch::Contains("t.toml:10") && Catch::Contains("node \"a\".host") &&
                 Catch::Contains("cannot resolve \"no-such-host.invalid\" to an IPv4 address"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nhost='a b'\n"),
             Catch::Contains("t.toml:10") && Catch::Contains("expected a dotted IPv4 address or a host name"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nssh_user='x y'\n"),
             Catch::Contains("t.toml:10") && Catch::Contains("node \"a\".ssh_user") && Catch::Contains("\"x y\""));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nssh_user=3\n"),
             Catch::Contains("t.toml:10") && Catch::Contains("node \"a\".ssh_user") && Catch::Contains("expected a string"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nssh_options=['-o', '']\n"),
             Catch::Contains("t.toml:10") && Catch::Contains("node \"a\".ssh_options") && Catch::Contains("non-empty"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nssh_options=[\"-o\\nX\"]\n"),
             Catch::Contains("node \"a\".ssh_options") && Catch::Contains("-o\\x0aX"));
  CHECK_THAT(error_of(ds + "[[node]]\nname='a'\nroles=['agent']\nport=1\nssh_port=22\n"),
             Catch::Contains("t.toml:10") && Catch::Contains("node.ssh_port") && Catch::Contains("unknown key"));
  CHECK_THAT(error_of("ssh = 1\n"), Catch::Contains("expected a table [ssh]"));
  CHECK_THAT(error_of("[ssh]\nuser = 'root'\nport = 22\n"), Catch::Contains("t.toml:3") && Catch::Contains("ssh.port"));
}

TEST_CASE("cluster config: key files resolve against the config file's folder", "[actors][config][security]") {
  auto c = parse_cluster_config("[runtime]\naccept_key_files = ['old.key', '/abs/older.key']\n", "/etc/ecove/c.toml");
  CHECK(c.resolved_key_file() == "/etc/ecove/cluster.key"); // the default: beside the config
  CHECK(c.resolved_key_file(c.accept_key_files[0]) == "/etc/ecove/old.key");
  CHECK(c.resolved_key_file(c.accept_key_files[1]) == "/abs/older.key");
  c.key_file = "keys/now.key";
  CHECK(c.resolved_key_file() == "/etc/ecove/keys/now.key");
  const cluster_config built_in; // no file: relative to the working folder
  CHECK(built_in.resolved_key_file() == "cluster.key");
}

TEST_CASE("cluster config: a mesh that is not there is named", "[actors][config]") {
  auto c = parse_cluster_config("[scene]\nmesh = \"no_such_mesh.ply\"\n", "t.toml");
  CHECK_THROWS_WITH(c.resolved_mesh(), Catch::Contains("scene.mesh") && Catch::Contains("no_such_mesh.ply"));
  c.mesh = "gaea-sphere:5";
  CHECK(c.resolved_mesh() == "gaea-sphere:5");
}

TEST_CASE("static membership: peer IDs in joining order, configured names once each", "[actors]") {
  static_membership m({"a", "b", "c"});
  CHECK(m.admit("b").peer == 0);
  CHECK(m.admit("c").peer == 1);
  CHECK_FALSE(m.admit("b").accepted);
  CHECK_THAT(m.admit("z").reason, Catch::Contains("no agent named \"z\""));
  CHECK(m.missing() == std::vector<std::string>{"a"});
  CHECK_FALSE(m.complete());
  CHECK(m.admit("a").peer == 2);
  CHECK(m.complete());
  CHECK(m.running_order() == std::vector<std::string>{"b", "c", "a"});
}

TEST_CASE("cluster config: complement masks and culling keys parse, with their defaults", "[actors][config]") {
  const cluster_config built_in;
  CHECK(built_in.masks == mask_mode::complement);
  CHECK(built_in.mask_budget == 0.15);
  CHECK(built_in.mask_error == 1.0);
  CHECK(built_in.mask_simplifier == ecove::geometry::mask_simplifier::meshopt);
  CHECK(built_in.cull == cull_mode::automatic);
  CHECK(built_in.depth_cull == false);
  CHECK(built_in.clusters == ecove::geometry::cluster_builder::grid);
  // An empty file gives the same defaults; defaults.toml repeats them.
  const auto empty = parse_cluster_config("", "t.toml");
  CHECK(empty.masks == mask_mode::complement);
  CHECK(empty.mask_budget == 0.15);
  CHECK(empty.mask_error == 1.0);
  CHECK(empty.mask_simplifier == ecove::geometry::mask_simplifier::meshopt);
  CHECK(empty.cull == cull_mode::automatic);
  CHECK_FALSE(empty.depth_cull);
  CHECK(empty.clusters == ecove::geometry::cluster_builder::grid);
  const auto d = read_cluster_config(ECOVE_SOURCE_DIR "/config/defaults.toml");
  CHECK(d.mask_budget == built_in.mask_budget);
  CHECK(d.mask_error == built_in.mask_error);
  CHECK(d.mask_simplifier == built_in.mask_simplifier);
  CHECK(d.cull == built_in.cull);
  CHECK(d.depth_cull == built_in.depth_cull);
  CHECK(d.clusters == built_in.clusters);
  // Each key read from TOML, away from its default.
  const auto c = parse_cluster_config("[scene]\nmasks = \"flattened\"\nmask_budget = 0.25\nmask_error = 2.5\n"
                                      "mask_simplifier = \"openmesh\"\n[render]\ncull = \"back\"\ndepth_cull = true\n",
                                      "t.toml");
  CHECK(c.masks == mask_mode::flattened);
  CHECK(c.mask_budget == 0.25);
  CHECK(c.mask_error == 2.5);
  CHECK(c.mask_simplifier == ecove::geometry::mask_simplifier::openmesh);
  CHECK(c.cull == cull_mode::back);
  CHECK(c.depth_cull);
  CHECK(parse_cluster_config("[render]\ncull = \"none\"\n", "t.toml").cull == cull_mode::none);
  CHECK(parse_cluster_config("[render]\nclusters = \"meshlets\"\n", "t.toml").clusters == ecove::geometry::cluster_builder::meshlets);
  CHECK_THAT(error_of("[render]\nclusters = \"kd\"\n"), Catch::Contains("render.clusters") && Catch::Contains("meshlets"));
  CHECK(parse_cluster_config("[scene]\nmasks = \"exact\"\n", "t.toml").masks == mask_mode::exact);
  // Integers are numbers too; the edges of the ranges are accepted.
  CHECK(parse_cluster_config("[scene]\nmask_budget = 2\n", "t.toml").mask_budget == 2.0);
  CHECK(parse_cluster_config("[scene]\nmask_error = 0\n", "t.toml").mask_error == 0.0);
  CHECK(parse_cluster_config("[scene]\nmask_error = 1000.0\n", "t.toml").mask_error == 1000.0);
  CHECK(parse_cluster_config("[scene]\nmask_budget = 1e-6\n", "t.toml").mask_budget == 1e-6);
}

TEST_CASE("cluster config: bad complement-mask and culling values name the key", "[actors][config]") {
  CHECK_THAT(error_of("[scene]\nmask_budget = 0\n"), Catch::Contains("scene.mask_budget"));
  CHECK_THAT(error_of("[scene]\nmask_budget = 0.0\n"), Catch::Contains("scene.mask_budget"));
  CHECK_THAT(error_of("[scene]\nmask_budget = -1\n"), Catch::Contains("scene.mask_budget"));
  CHECK_THAT(error_of("[scene]\nmask_budget = nan\n"), Catch::Contains("scene.mask_budget"));
  CHECK_THAT(error_of("[scene]\nmask_budget = inf\n"), Catch::Contains("scene.mask_budget"));
  CHECK_THAT(error_of("[scene]\nmask_budget = \"a tenth\"\n"),
             Catch::Contains("t.toml:2") && Catch::Contains("scene.mask_budget") && Catch::Contains("expected a number"));
  CHECK_THAT(error_of("[scene]\nmask_error = -0.1\n"), Catch::Contains("scene.mask_error"));
  CHECK_THAT(error_of("[scene]\nmask_error = 1000.5\n"), Catch::Contains("scene.mask_error") && Catch::Contains("pixels"));
  CHECK_THAT(error_of("[scene]\nmask_error = nan\n"), Catch::Contains("scene.mask_error"));
  CHECK_THAT(error_of("[scene]\nmask_simplifier = \"x\"\n"),
             Catch::Contains("scene.mask_simplifier") && Catch::Contains("meshopt or openmesh"));
  CHECK_THAT(error_of("[scene]\nmasks = \"approximate\"\n"),
             Catch::Contains("scene.masks") && Catch::Contains("complement, flattened or exact"));
  CHECK_THAT(error_of("[render]\ncull = \"front\"\n"), Catch::Contains("render.cull") && Catch::Contains("auto, back or none"));
  CHECK_THAT(error_of("[render]\ncull = true\n"), Catch::Contains("render.cull") && Catch::Contains("expected a string"));
  CHECK_THAT(error_of("[render]\ndepth_cull = \"yes\"\n"),
             Catch::Contains("t.toml:2") && Catch::Contains("render.depth_cull") && Catch::Contains("true or false"));
  CHECK_THAT(error_of("[render]\ndepth_culling = true\n"), Catch::Contains("render.depth_culling") && Catch::Contains("unknown key"));
  // validate() alone (as after command-line overrides) names the keys too.
  cluster_config c;
  c.mask_budget = 0.0;
  CHECK_THROWS_WITH(validate(c), Catch::Contains("scene.mask_budget"));
  c = cluster_config{};
  c.mask_error = -0.1;
  CHECK_THROWS_WITH(validate(c), Catch::Contains("scene.mask_error"));
}

TEST_CASE("cluster config: a folder, a FIFO or a huge file as --config is refused by name", "[actors][config]") {
  const auto dir = std::filesystem::temp_directory_path() / ("ecove-config-test-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "folder.toml");
  const auto fifo = dir / "pipe.toml";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto huge = dir / "huge.toml";
  std::ofstream(huge) << std::string((1u << 20) + 1, '#');
  const auto message = [](const std::filesystem::path& p) {
    try {
      read_cluster_config(p.string());
    } catch (const config_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  CHECK_THAT(message(dir / "folder.toml"), Catch::Contains("folder.toml: is a directory"));
  CHECK_THAT(message(fifo), Catch::Contains("pipe.toml: not a regular file")); // returns: never opened
  CHECK_THAT(message(huge), Catch::Contains("huge.toml: larger than 1 MiB"));
  CHECK_THAT(message(dir / "missing.toml"), Catch::Contains("missing.toml: cannot read"));
  std::filesystem::remove_all(dir);
}

namespace {

// One key of config/defaults.toml: where it is, a value other than its default (TOML text), the
// field read back as text, what that text must be, and a value it must refuse.
struct key_case {
  const char* table;
  const char* key;
  const char* value;
  std::function<std::string(const cluster_config&)> field;
  const char* expected;
  const char* bad;
};

template <class T> std::string text_of(const T& v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

std::string joined(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ",") + s;
  return out;
}

const std::vector<key_case>& every_key() {
  static const std::vector<key_case> cases = {
      {"scene", "mesh", "\"gaea-sphere:4\"", [](auto& c) { return c.mesh; }, "gaea-sphere:4", "3"},
      {"scene", "schema", "\"gaea-4,5,6\"", [](auto& c) { return c.schema; }, "gaea-4,5,6", "\"gaea-x\""},
      {"scene", "owners", "\"slices\"", [](auto& c) { return std::string(ecove::name_of(c.owners)); }, "slices", "\"kmeans\""},
      {"scene", "masks", "\"exact\"", [](auto& c) { return std::string(ecove::name_of(c.masks)); }, "exact", "\"none\""},
      {"scene", "mask_tolerance", "0.25", [](auto& c) { return text_of(c.mask_tolerance); }, "0.25", "1.5"},
      {"scene", "mask_budget", "0.5", [](auto& c) { return text_of(c.mask_budget); }, "0.5", "0"},
      {"scene", "mask_exact_faces", "0", [](auto& c) { return text_of(c.mask_exact_faces); }, "0", "-1"},
      {"scene", "mask_error", "0.125", [](auto& c) { return text_of(c.mask_error); }, "0.125", "-1"},
      {"scene", "mask_simplifier", "\"openmesh\"", [](auto& c) { return std::string(ecove::name_of(c.mask_simplifier)); }, "openmesh", "\"cgal\""},
      {"render", "mode", "\"classic\"", [](auto& c) { return std::string(ecove::name_of(c.mode)); }, "classic", "\"sort-first\""},
      {"render", "split", "\"slices\"", [](auto& c) { return std::string(ecove::name_of(c.split)); }, "slices", "\"halves\""},
      {"render", "width", "320", [](auto& c) { return text_of(c.width); }, "320", "16385"},
      {"render", "height", "200", [](auto& c) { return text_of(c.height); }, "200", "0"},
      {"render", "yaw", "-30", [](auto& c) { return text_of(c.yaw); }, "-30", "inf"},
      {"render", "pitch", "-45.5", [](auto& c) { return text_of(c.pitch); }, "-45.5", "90"},
      {"render", "distance", "4.5", [](auto& c) { return text_of(c.distance); }, "4.5", "0.2"},
      {"render", "fov", "60", [](auto& c) { return text_of(c.fov); }, "60", "150"},
      {"render", "up", "\"+z\"", [](auto& c) { return std::string(ecove::name_of(c.up)); }, "+z", "\"up\""},
      {"render", "frames", "7", [](auto& c) { return text_of(c.frames); }, "7", "-1"},
      {"render", "token", "\"chain\"", [](auto& c) { return std::string(ecove::name_of(c.token)); }, "chain", "\"ring\""},
      {"render", "scissor", "false", [](auto& c) { return text_of(c.scissor); }, "0", "\"no\""},
      {"render", "cull", "\"none\"", [](auto& c) { return std::string(ecove::name_of(c.cull)); }, "none", "\"front\""},
      {"render", "depth_cull", "true", [](auto& c) { return text_of(c.depth_cull); }, "1", "1"},
      {"render", "occlusion", "false", [](auto& c) { return text_of(c.occlusion); }, "0", "\"off\""},
      {"render", "lod", "\"on\"", [](auto& c) { return std::string(ecove::name_of(c.lod)); }, "on", "\"always\""},
      {"render", "lod_error", "0.5", [](auto& c) { return text_of(c.lod_error); }, "0.5", "-1"},
      {"render", "clusters", "\"meshlets\"", [](auto& c) { return std::string(ecove::name_of(c.clusters)); }, "meshlets", "\"kd\""},
      {"output", "dir", "\"elsewhere\"", [](auto& c) { return c.out_dir; }, "elsewhere", "5"},
      {"output", "png", "false", [](auto& c) { return text_of(c.png); }, "0", "0"},
      {"output", "reference", "false", [](auto& c) { return text_of(c.reference); }, "0", "\"yes\""},
      {"runtime", "threads", "3", [](auto& c) { return text_of(c.threads); }, "3", "0"},
      {"runtime", "window", "5", [](auto& c) { return text_of(c.window); }, "5", "65"},
      {"runtime", "tokens", "4", [](auto& c) { return text_of(c.tokens); }, "4", "0"},
      {"runtime", "rebalance", "false", [](auto& c) { return text_of(c.rebalance); }, "0", "2"},
      {"runtime", "frame_timeout", "2.5", [](auto& c) { return text_of(c.frame_timeout); }, "2.5", "0"},
      {"runtime", "startup_timeout", "30", [](auto& c) { return text_of(c.startup_timeout); }, "30", "-3"},
      {"runtime", "heartbeat_interval", "200", [](auto& c) { return text_of(c.heartbeat_interval); }, "200", "-1"},
      {"runtime", "connection_timeout", "900", [](auto& c) { return text_of(c.connection_timeout); }, "900", "50"},
      {"runtime", "gossip", "\"lan\"", [](auto& c) { return std::string(ecove::name_of(c.gossip)); }, "lan", "\"wan\""},
      {"runtime", "direct_links", "false", [](auto& c) { return text_of(c.direct_links); }, "0", "\"no\""},
      {"runtime", "key_file", "\"k.key\"", [](auto& c) { return c.key_file; }, "k.key", "7"},
      {"runtime", "accept_key_files", "[\"old.key\", \"older.key\"]", [](auto& c) { return joined(c.accept_key_files); },
       "old.key,older.key", "\"old.key\""},
      {"runtime", "cache_dir", "\"/var/cache/ecove\"", [](auto& c) { return c.cache_dir; }, "/var/cache/ecove", "[]"},
      {"web", "serve", "\"0.0.0.0:8080\"", [](auto& c) { return c.serve; }, "0.0.0.0:8080", "\"8080x\""},
      {"web", "camera", "\"own\"", [](auto& c) { return std::string(ecove::name_of(c.camera)); }, "own", "\"mine\""},
      {"web", "image", "\"png\"", [](auto& c) { return std::string(ecove::name_of(c.image)); }, "png", "\"gif\""},
      {"web", "jpeg_quality", "55", [](auto& c) { return text_of(c.jpeg_quality); }, "55", "0"},
      {"web", "token", "\"abc-123_X\"", [](auto& c) { return c.view_token; }, "abc-123_X", "\"a b\""},
      {"web", "max_viewers", "3", [](auto& c) { return text_of(c.max_viewers); }, "3", "0"},
      {"web", "window", "4", [](auto& c) { return text_of(c.live_window); }, "4", "0"},
      {"ssh", "user", "\"render\"", [](auto& c) { return c.ssh_user; }, "render", "\"-oProxyCommand=x\""},
      {"ssh", "options", "[\"-p\", \"2222\"]", [](auto& c) { return joined(c.ssh_options); }, "-p,2222", "\"-p 2222\""},
      {"ssh", "ecove", "\"/opt/ecove/bin/ecove\"", [](auto& c) { return c.ssh_ecove; }, "/opt/ecove/bin/ecove", "\"bin/ecove\""},
      {"faults", "silent_agents", "[\"agent-2\"]", [](auto& c) { return joined(c.silent_agents); }, "agent-2", "[\"nobody\"]"},
  };
  return cases;
}

} // namespace

TEST_CASE("cluster config: every key of defaults.toml is read into its field, and a bad value of each is refused by name",
          "[actors][config]") {
  // The table covers exactly the keys defaults.toml documents (so a key added there and not
  // here fails this test).
  std::ifstream in(ECOVE_SOURCE_DIR "/config/defaults.toml");
  std::string line, table;
  std::set<std::string> documented, covered;
  while (std::getline(in, line)) {
    if (line.rfind("[[", 0) == 0) table = "";
    else if (line.rfind("[", 0) == 0) table = line.substr(1, line.find(']') - 1);
    else if (!table.empty() && !line.empty() && line[0] != '#' && line[0] != ' ' && line.find('=') != std::string::npos)
      documented.insert(table + "." + line.substr(0, line.find_first_of(" =")));
  }
  for (const auto& k : every_key()) covered.insert(std::string(k.table) + "." + k.key);
  CHECK(documented == covered);
  CHECK(covered.size() == 54);

  const cluster_config built_in;
  const auto d = read_cluster_config(ECOVE_SOURCE_DIR "/config/defaults.toml");
  const std::string nodes = "[[node]]\nname='ds'\nroles=['data-server','compositor']\nport=1\n"
                            "[[node]]\nname='agent-1'\nroles=['agent']\nport=2\n[[node]]\nname='agent-2'\nroles=['agent']\nport=3\n";
  for (const auto& k : every_key()) {
    const std::string where = std::string(k.table) + "." + k.key;
    INFO(where);
    CHECK(k.field(d) == k.field(built_in)); // defaults.toml repeats the built-in default
    CHECK(k.field(built_in) != k.expected); // the test value is not the default
    const std::string text = "[" + std::string(k.table) + "]\n" + k.key + " = " + k.value + "\n" + nodes;
    cluster_config c;
    REQUIRE_NOTHROW(c = parse_cluster_config(text, "t.toml"));
    CHECK(k.field(c) == k.expected);
    CHECK_THAT(error_of("[" + std::string(k.table) + "]\n" + k.key + " = " + k.bad + "\n" + nodes),
               Catch::Contains("t.toml:2") && Catch::Contains(where));
  }
}
