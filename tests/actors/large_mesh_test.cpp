// A mesh four times the dragon (issue 26), end to end in CI: Loop-subdivided once by
// bench/large_mesh's maker, rendered by `ecove cluster` with complement masks from owner-set
// proxies, every frame checked against the single-node reference. x4 only: x16 and x64 are the
// bench's (bench/large_mesh/run.py), far beyond CI's time.

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include <nlohmann/json.hpp>

#include "run_ecove.hpp"
#include "test_meshes.hpp"

namespace fs = std::filesystem;

TEST_CASE("ecove cluster: dragon x4 (3.5 M faces), complement masks from proxies, every frame near the reference",
          "[slow][actors][large]") {
  const auto* dragon = ecove::testing::need_mesh("dragon.ply", "the large-mesh test subdivides the thesis's dragon");
  REQUIRE(dragon != nullptr);
  const auto source = ecove::geometry::find_mesh("dragon.ply");
  REQUIRE(source);
  const fs::path dir = ecove::testing::temp_dir();
  const fs::path mesh = dir / "dragon-x4.ply";
  const auto made = ecove::testing::run_shell("\"" ECOVE_MAKE_LARGE_MESH "\" \"" + source->string() + "\" \"" + mesh.string() +
                                              "\" --levels 1");
  INFO(made.output);
  REQUIRE(made.exit_code == 0);
  std::smatch m;
  REQUIRE(std::regex_search(made.output, m, std::regex("round 1 of 1: ([0-9]+) faces")));
  const std::size_t faces = std::stoul(m[1]);
  CHECK(faces >= 4 * dragon->faces.size() - 4000); // OpenMesh leaves out the few non-manifold faces
  CHECK(faces <= 4 * dragon->faces.size());

  const auto r = ecove::testing::run_ecove("cluster --mesh \"" + mesh.string() +
                                               "\" --agents 4 --frames 4 --masks complement --lod off --width 320 --height 240 "
                                               "--no-png --out \"" + (dir / "out").string() + "\"",
                                           "timeout 600 ");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  // Every set simplified into its proxy, each once (in two stages: 870 k faces a set).
  CHECK_THAT(r.output, Catch::Contains("masks: 4 owner-set proxies built"));
  std::ifstream in(dir / "out" / "stats.json");
  REQUIRE(in);
  const auto stats = nlohmann::json::parse(in);
  CHECK(stats["faces"] == faces);
  REQUIRE(stats["frames"].size() == 4);
  std::size_t own = 0;
  for (const auto& n : stats["nodes"]) {
    own += n["own_faces"].get<std::size_t>();
    CHECK(n["own_faces"].get<std::size_t>() > (std::size_t{1} << 18)); // clustered in pieces on the agent
    CHECK(n["mask_triangles"].get<std::size_t>() < faces / 4);        // a proxy's share, not the complement itself
  }
  CHECK(own == faces);
  // Complement masks are approximate. Measured here: 0, 3, 0 and 2 mismatched pixels of 76,800
  // (the same in every run); 30 leaves 10x for another machine's rasteriser. Masks kept from
  // before a change of owners cost hundreds (failover_test's complement case).
  for (const auto& f : stats["frames"]) CHECK(f["mismatched_pixels"].get<std::size_t>() <= 30);
  fs::remove_all(dir);
}
