#include <catch2/catch.hpp>

#include <map>
#include <glm/geometric.hpp>

#include <deque>
#include <set>

#include "geometry/face_normals.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/weed_orphans.hpp"
#include "mesh_checks.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

using ecove::testing::fragments_connected;

mesh_partition run(const triangle_mesh& m, const char* schema, std::optional<weeding_options> w) {
  partition_options o;
  o.schema = gaea_schema::parse(schema);
  o.weeding = w;
  o.distortion = true;
  return partition_mesh(m, o);
}

} // namespace

TEST_CASE("fragment_popularity: weighted shares of faces and area", "[geometry]") {
  fragmentation f;
  f.fragment_of_face = {0, 0, 1, 2};
  f.fragment_size = {2, 1, 1};
  const std::vector<double> areas{1.0, 1.0, 6.0, 2.0};
  const auto p = fragment_popularity(f, areas, 0.5, 0.5);
  CHECK(p[0] == Approx(0.5 * 0.5 + 0.5 * 0.2));
  CHECK(p[1] == Approx(0.5 * 0.25 + 0.5 * 0.6));
  CHECK(p[2] == Approx(0.5 * 0.25 + 0.5 * 0.2));
  const auto strength = fragment_popularity(f, areas, 1.0, 0.0);
  CHECK(strength[1] == Approx(0.25));
}

TEST_CASE("weed_orphans: no orphan is left, none joins a non-neighbour, fragments stay connected", "[geometry]") {
  for (const char* name : {"bunny.ply", "fandisk.obj", "blade.off", "armadillo.off", "torus.stl"}) {
    const auto* m = ecove::testing::need_mesh(name, "weeding is checked on real meshes");
    if (!m) continue;
    for (const char* schema : {"gaea-1", "gaea-3", "gaea-3,2,4"}) {
      INFO(name << " " << schema);
      const auto before = run(*m, schema, std::nullopt);
      const auto after = run(*m, schema, weeding_options{});
      CHECK(after.before_weeding.fragments == before.summary.fragments);
      CHECK(after.summary.orphans == after.stranded); // only islands can stay orphans
      CHECK(after.summary.fragments == before.summary.fragments - after.weeded);
      CHECK(after.weeded == before.summary.orphans - after.stranded);
      REQUIRE(fragments_connected(*m, after.fragments));
      // Kept fragments keep every face they had: weeding only adds to them.
      std::vector<std::uint32_t> image(before.fragments.count(), ~0u);
      for (std::size_t f = 0; f < m->faces.size(); ++f) {
        const auto k = before.fragments.fragment_of_face[f];
        if (before.fragments.fragment_size[k] == 1) continue;
        if (image[k] == ~0u) image[k] = after.fragments.fragment_of_face[f];
        REQUIRE(image[k] == after.fragments.fragment_of_face[f]);
      }
      std::size_t sum = 0;
      for (auto s : after.fragments.fragment_size) sum += s;
      CHECK(sum == m->faces.size());
    }
  }
}

TEST_CASE("weed_orphans: the orphans' normals made on demand weed as the whole normal array does", "[geometry]") {
  for (const char* name : {"bunny.ply", "armadillo.off", "fandisk.obj"}) {
    const auto* m = ecove::testing::need_mesh(name, "weeding is checked on real meshes");
    REQUIRE(m != nullptr);
    INFO(name);
    const auto with_array = run(*m, "gaea-3", weeding_options{}); // distortion on: every face's normal made first
    partition_options o;
    o.schema = gaea_schema::parse("gaea-3");
    o.weeding = weeding_options{};
    const auto on_demand = partition_mesh(*m, o);
    CHECK(on_demand.weeded == with_array.weeded);
    CHECK(on_demand.weeded > 0);
    CHECK(on_demand.fragments.fragment_of_face == with_array.fragments.fragment_of_face);
    CHECK(on_demand.codes.codes == with_array.codes.codes);
  }
}

TEST_CASE("weed_orphans: weeding to K fragments leaves K", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the thesis's bunny");
  if (!bunny) return;
  // L2,1 per unit area (measured 0.455, 0.121 and 0.037 for K = 54, 200, 1000; at most 2 by
  // definition): held to 25% above what was measured.
  for (const auto [k, measured] : {std::pair{54u, 0.455}, {200u, 0.121}, {1000u, 0.037}}) {
    INFO("K = " << k);
    weeding_options w;
    w.target_fragments = k;
    const auto p = run(*bunny, "gaea-3", w);
    CHECK(p.summary.fragments == k);
    CHECK(fragments_connected(*bunny, p.fragments));
    CHECK(p.l21_distortion > 0.0);
    CHECK(p.l21_distortion < 1.25 * measured);
  }
  // Fewer fragments cannot describe the surface better.
  weeding_options few, many;
  few.target_fragments = 54;
  many.target_fragments = 1000;
  CHECK(run(*bunny, "gaea-3", few).l21_distortion > run(*bunny, "gaea-3", many).l21_distortion);
}

TEST_CASE("weed_orphans: an island orphan has nowhere to go and stays", "[geometry]") {
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 5, 5}, {6, 5, 5}, {5, 5, 6}};
  m.faces = {{0, 1, 2}, {3, 4, 5}}; // two separate triangles, each an orphan
  const auto p = run(m, "gaea-1", weeding_options{});
  CHECK(p.stranded == 2);
  CHECK(p.weeded == 0);
  CHECK(p.summary.fragments == 2);
}

TEST_CASE("l21_distortion: zero for planar fragments, positive for a bent one", "[geometry]") {
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 1}};
  m.faces = {{0, 1, 2}, {1, 3, 2}, {1, 4, 3}};
  std::vector<glm::dvec3> normals;
  std::vector<double> areas;
  for (const auto& t : m.faces) {
    normals.push_back(triangle_normal(m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]));
    areas.push_back(triangle_area(m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]));
  }
  fragmentation apart;
  apart.fragment_of_face = {0, 0, 1};
  apart.fragment_size = {2, 1};
  CHECK(l21_distortion(apart, normals, areas) == Approx(0.0).margin(1e-15));
  fragmentation together;
  together.fragment_of_face = {0, 0, 0};
  together.fragment_size = {3};
  // Two faces of area 1/2 along +Z and one along the X axis: region normal (+-1, 0, 2)/sqrt(5).
  const glm::dvec3 r = glm::normalize(normals[0] + 0.5 * normals[2]);
  CHECK(std::abs(r.x) == Approx(1.0 / std::sqrt(5.0)));
  const double expected =
      (0.5 * glm::dot(normals[0] - r, normals[0] - r) * 2 + 0.5 * glm::dot(normals[2] - r, normals[2] - r)) / 1.5;
  CHECK(l21_distortion(together, normals, areas) == Approx(expected));
}
