// A standby data server's copy of the mesh (issue 16, mesh_fetch.hpp): asked across a real node
// link (two actor systems, a middleman connection), the primary sends its file in chunks unless
// the standby holds it; what arrives is the primary's file byte for byte, kept in the cache, and
// a damaged cache is noticed.
#include <catch2/catch.hpp>

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include <caf/all.hpp>
#include <caf/io/middleman.hpp>

#include "actors/actors.hpp"
#include "actors/mesh_fetch.hpp"
#include "actors/middleman_link.hpp"
#include "actors/scene_slicer.hpp"
#include "actors/security/sealed_tunnel.hpp"
#include "geometry/mesh_dir.hpp"
#include "run_ecove.hpp"
#include "test_meshes.hpp"

using namespace ecove::actors;
namespace fs = std::filesystem;

namespace {

std::vector<std::uint8_t> bytes_of(const fs::path& p) { return read_whole_file(p); }

/// The primary on one actor system, reached from another across a middleman link.
struct linked_primary {
  caf::actor_system_config server_cfg, client_cfg;
  std::unique_ptr<caf::actor_system> server, client;
  data_server_actor ds;
  data_server_actor remote; ///< ds as the client's system reaches it

  explicit linked_primary(const cluster_config& cfg, std::shared_ptr<const scene> sc) {
    for (auto* c : {&server_cfg, &client_cfg}) {
      register_messages(*c);
      c->load<caf::io::middleman>();
    }
    server = std::make_unique<caf::actor_system>(server_cfg);
    client = std::make_unique<caf::actor_system>(client_cfg);
    ds = spawn_data_server(*server, std::move(sc), cfg, std::make_shared<run_outcome>());
    auto [served, joined] = ecove::security::loopback_pair();
    accept_connection(*server, std::move(served), 4700, ds);
    auto got = connect_over(*client, std::move(joined), 4700, std::chrono::seconds(5));
    REQUIRE(got);
    remote = *got;
  }
  ~linked_primary() {
    caf::anon_send_exit(ds, caf::exit_reason::user_shutdown);
    server->await_all_actors_done();
  }
};

ino_t inode_of(const fs::path& p) {
  struct stat st {};
  REQUIRE(::stat(p.c_str(), &st) == 0);
  return st.st_ino;
}

} // namespace

TEST_CASE("mesh fetch: digests are BLAKE2b-256, and a fetched file's name is checked before anything is written", "[actors][standby]") {
  // Reference: Python's hashlib.blake2b(b"abc", digest_size=32).hexdigest(), another implementation.
  CHECK(mesh_digest({'a', 'b', 'c'}) == "bddd813c634239723171ef3fee98579b94964e3bb1cb3e427262c8c068d52319");
  CHECK(mesh_digest({}).size() == 64);
  CHECK(mesh_name_error("dragon.ply").empty());
  CHECK(mesh_name_error("bunny_low-2.obj").empty());
  CHECK_FALSE(mesh_name_error("").empty());
  CHECK_FALSE(mesh_name_error("..").empty());
  CHECK_FALSE(mesh_name_error("../etc/passwd").empty());
  CHECK_FALSE(mesh_name_error("a b.ply").empty());
  CHECK_FALSE(mesh_name_error(std::string(256, 'a')).empty());
  cluster_config c;
  c.source = "/srv/ecove/cluster.toml";
  c.cache_dir = "cache";
  CHECK(mesh_cache_dir(c) == fs::path("/srv/ecove/cache"));
  CHECK(cached_mesh_path(c, "ab", "x.ply") == fs::path("/srv/ecove/cache/ab/x.ply"));
  c.cache_dir = "/var/cache/m";
  CHECK(mesh_cache_dir(c) == fs::path("/var/cache/m"));
}

TEST_CASE("mesh fetch: a standby with no copy gets the primary's file in chunks across a node link, the next start uses "
          "the cache, a damaged cache or another copy is replaced by the primary's",
          "[actors][standby]") {
  if (!ecove::testing::need_mesh("fandisk.obj", "the fetch sends a real mesh file")) return;
  const fs::path dir = ecove::testing::temp_dir();
  const fs::path original = dir / "primary" / "fandisk.obj";
  fs::create_directories(original.parent_path());
  fs::copy_file(*ecove::geometry::find_mesh("fandisk.obj"), original);
  const auto want = bytes_of(original);
  REQUIRE(want.size() > 4 * 64 * 1024); // several chunks

  cluster_config cfg;
  cfg.mesh = original.string();
  cfg.nodes = default_nodes(1, 4700);
  cfg.startup_timeout = 30;
  linked_primary p(cfg, std::make_shared<scene>(load_scene(cfg)));

  cluster_config mine = cfg;
  mine.mesh = (dir / "absent" / "fandisk.obj").string(); // this host has no copy
  mine.cache_dir = (dir / "cache").string();
  const fs::path cached = cached_mesh_path(mine, mesh_digest(want), "fandisk.obj");

  const std::string first = standby_mesh(*p.client, p.remote, mine, "test", 10);
  CHECK(first == cached.string());
  CHECK(bytes_of(first) == want);
  const ino_t inode = inode_of(first);

  // Restarted: the cache's copy is offered and kept (not written again).
  CHECK(standby_mesh(*p.client, p.remote, mine, "test", 10) == cached.string());
  CHECK(inode_of(cached) == inode);

  // One byte damaged in the cache: noticed, removed, fetched again.
  {
    std::fstream f(cached, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(1000);
    f.put(char(want[1000] ^ 0x5a));
  }
  CHECK(standby_mesh(*p.client, p.remote, mine, "test", 10) == cached.string());
  CHECK(bytes_of(cached) == want);

  // Its own copy is another file: the primary's is used, its own left as it was.
  const fs::path other = dir / "other" / "fandisk.obj";
  fs::create_directories(other.parent_path());
  { std::ofstream(other) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"; }
  mine.mesh = other.string();
  fs::remove_all(dir / "cache");
  CHECK(standby_mesh(*p.client, p.remote, mine, "test", 10) == cached.string());
  CHECK(bytes_of(cached) == want);
  CHECK(bytes_of(other).size() == 32);

  // Its own copy is the primary's: loaded from where it is, nothing fetched.
  mine.mesh = original.string();
  fs::remove_all(dir / "cache");
  CHECK(standby_mesh(*p.client, p.remote, mine, "test", 10) == original.string());
  CHECK_FALSE(fs::exists(dir / "cache"));

  // The primary's file is gone since it loaded it: the standby is told why.
  fs::remove(original);
  mine.mesh = (dir / "absent" / "fandisk.obj").string();
  CHECK_THROWS_WITH(standby_mesh(*p.client, p.remote, mine, "test", 10),
                    Catch::Contains("cannot give its mesh") && Catch::Contains(original.string()));
  fs::remove_all(dir);
}

TEST_CASE("mesh fetch: a built mesh (gaea-sphere:N) is named, not sent", "[actors][standby]") {
  cluster_config cfg;
  cfg.mesh = "gaea-sphere:3";
  cfg.nodes = default_nodes(1, 4700);
  cfg.startup_timeout = 30;
  linked_primary p(cfg, std::make_shared<scene>(load_scene(cfg)));
  cluster_config mine = cfg;
  mine.cache_dir = (ecove::testing::temp_dir() / "cache").string();
  CHECK(standby_mesh(*p.client, p.remote, mine, "test", 10) == "gaea-sphere:3");
  CHECK_FALSE(fs::exists(mine.cache_dir));
}
