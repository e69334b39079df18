// The roles' actors in one process, spoken to as another node would: every refusal is answered
// (the node says why instead of waiting for the run's end), names and geometry from the network
// are checked, and a malformed part ends the agent with what was wrong.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include <caf/all.hpp>
#include <caf/io/middleman.hpp>

#include "actors/actors.hpp"
#include "actors/check_received.hpp"
#include "actors/messages.hpp"
#include "actors/middleman_link.hpp"
#include "actors/scene_slicer.hpp"

using namespace ecove::actors;

namespace {

struct fixture {
  cluster_config cfg;
  std::shared_ptr<const scene> sc;
  caf::actor_system_config sys_cfg;
  std::unique_ptr<caf::actor_system> sys;
  std::shared_ptr<run_outcome> outcome = std::make_shared<run_outcome>();
  data_server_actor ds;

  fixture() {
    cfg.mesh = "gaea-sphere:5";
    cfg.nodes = default_nodes(2, 4700);
    cfg.startup_timeout = 30;
    sc = std::make_shared<scene>(load_scene(cfg));
    register_messages(sys_cfg);
    sys = std::make_unique<caf::actor_system>(sys_cfg);
    ds = spawn_data_server(*sys, sc, cfg, outcome);
  }
  ~fixture() {
    caf::anon_send_exit(ds, caf::exit_reason::user_shutdown);
    sys->await_all_actors_done();
  }

  // Sends `j` as `self` and returns the refusal that comes back (nullopt: none within 0.7 s).
  std::optional<join_refused> join(caf::scoped_actor& self, join_request j) {
    j.handle = caf::actor_cast<caf::actor>(self);
    self->send(ds, j);
    std::optional<join_refused> got;
    self->receive([&](join_refused& r) { got = r; }, caf::after(std::chrono::milliseconds(700)) >> [] {});
    return got;
  }
};

} // namespace

TEST_CASE("data server: refused joins are answered, with the reason and whether to retry", "[actors]") {
  fixture f;
  caf::scoped_actor self{*f.sys};
  // A name from the network that is not one: refused for good, quoted printably.
  auto r = f.join(self, {"agent\xff-1", node_role::agent, {}});
  REQUIRE(r);
  CHECK_FALSE(r->retry);
  CHECK(r->reason.find("\"agent\\xff-1\"") != std::string::npos);
  // A role byte outside the table, and a role no node joins as.
  r = f.join(self, {"agent-1", static_cast<node_role>(7), {}});
  REQUIRE(r);
  CHECK(r->reason.find("it joins as role 7 (expected agent or compositor)") != std::string::npos);
  r = f.join(self, {"agent-1", node_role::data_server, {}});
  REQUIRE(r);
  // Only another data-server node of the config registers as a standby (issue 16).
  CHECK(r->reason.find("it joins as a data server but is no other data-server node of the config") != std::string::npos);
  // The compositor joins (no answer: it waits for the plan); a second one is refused.
  CHECK_FALSE(f.join(self, {"ds", node_role::compositor, {}}));
  r = f.join(self, {"c2", node_role::compositor, {}});
  REQUIRE(r);
  CHECK_FALSE(r->retry);
  CHECK(r->reason.find("a second compositor (ds is the run's)") != std::string::npos);
  // A configured agent joins once; a node of the same name again is refused for good before
  // the first ring.
  CHECK_FALSE(f.join(self, {"agent-1", node_role::agent, {}}));
  r = f.join(self, {"agent-1", node_role::agent, {}});
  REQUIRE(r);
  CHECK_FALSE(r->retry);
}

TEST_CASE("describe: what an exception says", "[actors]") {
  CHECK(describe(std::make_exception_ptr(std::runtime_error("bad part: index 99 of 12"))) == "bad part: index 99 of 12");
  CHECK(describe(std::make_exception_ptr(42)) == "an unknown exception");
  CHECK(describe(nullptr) == "an unknown exception");
}

TEST_CASE("check_scene_part: real parts pass, each kind of damage is named", "[actors]") {
  fixture f;
  for (const mask_mode masks : {mask_mode::complement, mask_mode::flattened, mask_mode::exact}) {
    cluster_config c = f.cfg;
    c.masks = masks;
    const scene sc = load_scene(c); // flattened masks are made as the scene loads
    const auto plan = plan_owners(sc, c, 2);
    const auto proxies = build_proxies(sc, c, plan);
    for (std::uint32_t p = 0; p < 2; ++p) {
      INFO(name_of(masks) << " peer " << p);
      const scene_part part = make_scene_part(sc, c, plan, p, refs_of(proxies));
      INFO(check_scene_part(part));
      REQUIRE(check_scene_part(part).empty());
      const auto damaged = [&](auto&& damage) {
        scene_part bad = part;
        damage(bad);
        return check_scene_part(bad);
      };
      CHECK_THAT(damaged([](scene_part& b) { b.own.triangles[4] = 1u << 30; }),
                 Catch::Contains("own faces: triangle 1 names vertex 1073741824 of"));
      CHECK_THAT(damaged([](scene_part& b) { b.own.triangles.pop_back(); }), Catch::Contains("vertex indices"));
      CHECK_THAT(damaged([](scene_part& b) { b.own.positions[2] = std::nan(""); }), Catch::Contains("vertex 0 is not finite"));
      CHECK_THAT(damaged([](scene_part& b) { b.own.normals.resize(3); }), Catch::Contains("1 normals for"));
      CHECK_THAT(damaged([](scene_part& b) { std::swap(b.own.face_ids[0], b.own.face_ids[1]); }),
                 Catch::Contains("face ids are not ascending at 1"));
      CHECK_THAT(damaged([](scene_part& b) { b.peer = 2; }), Catch::Contains("peer 2 of a ring of 2"));
      CHECK_THAT(damaged([](scene_part& b) { b.settings.width = 0; }), Catch::Contains("frame size 0x"));
      // Modes travel as one byte each; a byte outside the enum's table is named.
      CHECK_THAT(damaged([](scene_part& b) { b.settings.mode = static_cast<render_mode>(5); }),
                 Catch::Contains("render mode 5 is not jigsaw or classic"));
      CHECK_THAT(damaged([](scene_part& b) { b.settings.masks = static_cast<mask_mode>(3); }),
                 Catch::Contains("masks 3 is not complement, flattened or exact"));
      CHECK_THAT(damaged([](scene_part& b) { b.settings.token = static_cast<token_mode>(255); }),
                 Catch::Contains("token 255 is not chain or overlap"));
      CHECK_THAT(damaged([](scene_part& b) { b.settings.radius = -1; }), Catch::Contains("bounding sphere"));
      if (masks == mask_mode::exact) {
        CHECK_THAT(damaged([](scene_part& b) { b.exact_masks.triangles[0] = 99999; }), Catch::Contains("exact masks: triangle 0"));
      } else {
        REQUIRE(part.masks.triangles.size() >= 3);
        CHECK_THAT(damaged([](scene_part& b) { b.masks.triangles[0] = 99999; }), Catch::Contains("masks: triangle 0 names vertex 99999"));
        CHECK_THAT(damaged([](scene_part& b) { b.masks.offsets.back() += 1; }), Catch::Contains("masks: offsets run from 0 to"));
        CHECK_THAT(damaged([](scene_part& b) { b.masks.offsets.pop_back(); }), Catch::Contains("offsets"));
      }
    }
  }
}

TEST_CASE("agent: a malformed scene part ends it, named, with what is wrong", "[actors]") {
  fixture f;
  caf::scoped_actor self{*f.sys};
  auto ended = std::make_shared<run_outcome>();
  const agent_actor agent = spawn_agent(*f.sys, "agent-1", ended);
  self->monitor(agent);
  self->send(agent, caf::actor_cast<data_server_actor>(self)); // we play the data server
  bool joined = false;
  self->receive([&](join_request& j) { joined = j.name == "agent-1"; }, caf::after(std::chrono::seconds(5)) >> [] {});
  REQUIRE(joined);
  const auto plan = plan_owners(*f.sc, f.cfg, 2);
  const auto proxies = build_proxies(*f.sc, f.cfg, plan);
  scene_part part = make_scene_part(*f.sc, f.cfg, plan, 0, refs_of(proxies));
  part.own.triangles[0] = 1u << 31;
  self->send(agent, part);
  std::string reason;
  self->receive([&](caf::down_msg& d) { reason = caf::to_string(d.reason); }, caf::after(std::chrono::seconds(10)) >> [] {});
  INFO(reason);
  CHECK_THAT(reason, Catch::Contains("agent-1: the scene part of version 1 is malformed: own faces: triangle 0 names vertex 2147483648"));
  std::lock_guard lock(ended->mutex);
  CHECK(ended->rc == 1);
  CHECK_THAT(ended->message, Catch::Contains("triangle 0 names vertex 2147483648"));
}

TEST_CASE("middleman link: the data server is reached with its typed interface, and one with another interface is refused, "
          "naming the difference",
          "[actors]") {
  caf::actor_system_config server_cfg, client_cfg;
  for (auto* c : {&server_cfg, &client_cfg}) {
    register_messages(*c);
    c->load<caf::io::middleman>();
  }
  caf::actor_system server{server_cfg}, client{client_cfg};
  cluster_config cfg;
  cfg.mesh = "gaea-sphere:3";
  cfg.nodes = default_nodes(1, 4700);
  const auto sc = std::make_shared<scene>(load_scene(cfg));
  const data_server_actor ds = spawn_data_server(server, sc, cfg, std::make_shared<run_outcome>());

  auto [served, joined] = ecove::security::loopback_pair();
  accept_connection(server, std::move(served), 4700, ds);
  auto got = connect_over(client, std::move(joined), 4700, std::chrono::seconds(5));
  REQUIRE(got);
  // The handle reaches the data server across the link: a join with a bad name is answered.
  {
    caf::scoped_actor self{client};
    self->send(*got, join_request{"no\xff", node_role::agent, caf::actor_cast<caf::actor>(self)});
    std::string reason;
    self->receive([&](join_refused& r) { reason = r.reason; }, caf::after(std::chrono::seconds(5)) >> [] {});
    CHECK_THAT(reason, Catch::Contains("\"no\\xff\""));
  }
  // A data server of another build: one signature less, one unknown here.
  auto other = server.message_types<data_server_actor>();
  REQUIRE(other.size() >= 2);
  const std::string dropped = *other.begin();
  other.erase(other.begin());
  other.insert("caf::replies_to<ecove::from_the_future>::with<>");
  auto [served2, joined2] = ecove::security::loopback_pair();
  accept_connection(server, std::move(served2), 4701, caf::actor_cast<caf::strong_actor_ptr>(ds), other);
  const auto refused = connect_over(client, std::move(joined2), 4701, std::chrono::seconds(5));
  REQUIRE_FALSE(refused);
  CHECK(refused.error() == caf::sec::unexpected_actor_messaging_interface);
  const std::string why = client.render(refused.error());
  INFO(why);
  CHECK_THAT(why, Catch::Contains("not accepted there: " + dropped) &&
                      Catch::Contains("unknown here: caf::replies_to<ecove::from_the_future>::with<>"));
  CHECK(interface_difference(other, other).empty());
  caf::anon_send_exit(ds, caf::exit_reason::user_shutdown);
}
