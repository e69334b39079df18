#include <catch2/catch.hpp>

#include <algorithm>
#include <set>

#include "actors/ring_change.hpp"
#include "actors/scene_slicer.hpp"
#include "geometry/choose_owner_sets.hpp"
#include "test_meshes.hpp"

using namespace ecove::actors;

namespace {

cluster_config config_for(const std::string& mode, const std::string& masks, const std::string& owners) {
  cluster_config c;
  c.mesh = "bunny.ply";
  c.mode = mode;
  c.masks = masks;
  c.owners = owners;
  c.split = owners == "slices" ? "slices" : "random";
  return c;
}

// Every face of the block, as the three corner positions, against the mesh's own.
void check_block_faces(const scene& s, const face_block& b) {
  REQUIRE(b.triangles.size() == 3 * b.face_ids.size());
  REQUIRE(std::is_sorted(b.face_ids.begin(), b.face_ids.end()));
  for (std::size_t f = 0; f < b.face_ids.size(); f += 97)
    for (int k = 0; k < 3; ++k) {
      const auto& v = s.mesh.vertices[s.mesh.faces[b.face_ids[f]][k]];
      const std::size_t l = b.triangles[3 * f + k];
      REQUIRE(b.positions[3 * l] == v.x);
      REQUIRE(b.positions[3 * l + 1] == v.y);
      REQUIRE(b.positions[3 * l + 2] == v.z);
      if (!b.normals.empty()) REQUIRE(b.normals[3 * l] == s.normals[s.mesh.faces[b.face_ids[f]][k]].x);
    }
}

} // namespace

TEST_CASE("scene slicer: owner sets split the faces, each peer gets its faces and everyone else's masks",
          "[actors]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the data server's slicing is checked on a real mesh")) return;
  const auto base = config_for("jigsaw", "flattened", "camp");
  const scene s = load_scene(base);
  for (const auto& [mode, masks, owners] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"jigsaw", "flattened", "camp"}, {"jigsaw", "exact", "slices"}, {"classic", "flattened", "random"}}) {
    const auto c = config_for(mode, masks, owners);
    for (std::uint32_t P : {1u, 3u, 4u}) {
      INFO(mode << " " << masks << " " << owners << " P = " << P);
      const auto plan = plan_owners(s, c, P);
      REQUIRE(plan.faces_of.size() == P);
      std::vector<int> seen(s.mesh.faces.size(), 0);
      for (const auto& faces : plan.faces_of)
        for (auto f : faces) ++seen[f];
      CHECK(std::all_of(seen.begin(), seen.end(), [](int n) { return n == 1; }));
      std::set<std::uint64_t> digests(plan.digests.begin(), plan.digests.end());
      CHECK(digests.size() == P);
      for (std::uint32_t p = 0; p < P; ++p) {
        const auto part = make_scene_part(s, c, plan, p);
        CHECK(part.own.face_ids == plan.faces_of[p]);
        check_block_faces(s, part.own);
        if (mode == "classic") {
          CHECK(part.masks.triangles.empty());
          CHECK(part.exact_masks.face_ids.empty());
        } else if (masks == "exact") {
          // The complement, exactly.
          CHECK(part.own.face_ids.size() + part.exact_masks.face_ids.size() == s.mesh.faces.size());
          check_block_faces(s, part.exact_masks);
          CHECK(part.exact_masks.normals.empty());
        } else {
          std::size_t expected = 0;
          for (std::uint32_t q = 0; q < P; ++q)
            if (q != p)
              for (auto k : plan.fragments_of[q]) expected += s.data.fragments[k].mask.size();
          CHECK(part.masks.triangles.size() == 3 * expected);
          // Each node holds less than the whole mesh once there are several.
          if (P >= 3) CHECK(block_bytes(part.own) + block_bytes(part.masks) < whole_mesh_bytes(s));
        }
      }
    }
  }
}

namespace {

std::vector<std::uint32_t> owner_of(const owner_plan& plan, std::size_t fragments) {
  std::vector<std::uint32_t> out(fragments, UINT32_MAX);
  for (std::uint32_t p = 0; p < plan.fragments_of.size(); ++p)
    for (auto k : plan.fragments_of[p]) {
      REQUIRE(out[k] == UINT32_MAX); // each fragment in one set
      out[k] = p;
    }
  for (auto o : out) REQUIRE(o != UINT32_MAX); // and every fragment in one
  return out;
}

std::size_t max_faces(const owner_plan& plan) {
  std::size_t m = 0;
  for (const auto& f : plan.faces_of) m = std::max(m, f.size());
  return m;
}

} // namespace

TEST_CASE("scene slicer: a join or a takeover re-plans incrementally, keeping peers' sets",
          "[actors][camp]") {
  if (!ecove::testing::need_mesh("bunny.ply", "CAMP's incremental re-plan is checked on a real mesh")) return;
  const auto c = config_for("jigsaw", "flattened", "camp");
  const scene s = load_scene(c);
  const std::size_t n = s.data.fragments.size();
  const owner_plan three = plan_owners(s, c, 3);
  const auto before = owner_of(three, n);

  // A node joins as the fourth peer.
  const owner_plan joined = replan_owners(s, c, three, 4);
  REQUIRE(joined.fragments_of.size() == 4);
  const auto after_join = owner_of(joined, n);
  for (const auto& f : joined.fragments_of) CHECK_FALSE(f.empty());
  const std::size_t moved_incremental = ecove::geometry::fragments_moved(before, after_join, 4);
  // Positions are kept (old peers keep their labels): what the data server moves is the
  // positional count, which for the fresh plan means its labels matched at best, done here.
  CHECK(fragments_moved(three, joined) == moved_incremental);
  CHECK(moved_incremental < n / 2);
  // Not every join moves fewer fragments than the best-matched fresh plan (on the bunny 3 of the
  // 5 joins 2->3 .. 6->7 do), but together they move fewer, at a comparable largest set.
  std::size_t total_incremental = 0, total_fresh = 0;
  for (std::uint32_t P = 2; P <= 6; ++P) {
    const owner_plan b = plan_owners(s, c, P);
    const auto inc = replan_owners(s, c, b, P + 1);
    const auto fr = plan_owners(s, c, P + 1);
    total_incremental += ecove::geometry::fragments_moved(owner_of(b, n), owner_of(inc, n), P + 1);
    total_fresh += ecove::geometry::fragments_moved(owner_of(b, n), owner_of(fr, n), P + 1);
    CHECK(max_faces(inc) <= max_faces(fr) * 5 / 4);
  }
  INFO("fragments moved by joins 2->3 .. 6->7: incremental " << total_incremental << ", fresh " << total_fresh);
  CHECK(total_incremental < total_fresh);
  CHECK(std::set<std::uint64_t>(joined.digests.begin(), joined.digests.end()).size() == 4);

  // Peer 1 died and peer 0 took its set over: the rebalance spreads the doubled load again.
  std::vector<std::uint8_t> alive{1, 0, 1};
  const owner_plan taken = plan_after_takeover(three, plan_takeover(alive, true));
  REQUIRE(taken.fragments_of.size() == 2);
  const owner_plan rebalanced = replan_owners(s, c, taken, 2);
  owner_of(rebalanced, n);
  CHECK(max_faces(rebalanced) < max_faces(taken));
  CHECK(fragments_moved(taken, rebalanced) > 0);
  CHECK(fragments_moved(taken, rebalanced) < n / 2);

  // Classic mode has nothing to keep: a fresh plan.
  const auto cl = config_for("classic", "flattened", "random");
  CHECK(replan_owners(s, cl, plan_owners(s, cl, 3), 4).faces_of == plan_owners(s, cl, 4).faces_of);
}
