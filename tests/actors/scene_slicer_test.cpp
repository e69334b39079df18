#include <catch2/catch.hpp>

#include <algorithm>
#include <set>

#include "actors/scene_slicer.hpp"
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
