#include <catch2/catch.hpp>

#include <glm/geometric.hpp>

#include "geometry/face_normals.hpp"
#include "geometry/merge_fragments.hpp"
#include "geometry/partition_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

TEST_CASE("merge_fragments: the O(1) merge cost is the L2,1 error it adds", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "merging is measured on the thesis's bunny");
  if (!bunny) return;
  partition_options o;
  o.schema = gaea_schema::uniform(3);
  const auto p = partition_mesh(*bunny, o);
  std::vector<glm::dvec3> normals;
  std::vector<double> areas;
  double total = 0.0;
  for (const auto& t : bunny->faces) {
    normals.push_back(triangle_normal(bunny->vertices[t[0]], bunny->vertices[t[1]], bunny->vertices[t[2]]));
    areas.push_back(triangle_area(bunny->vertices[t[0]], bunny->vertices[t[1]], bunny->vertices[t[2]]));
    total += areas.back();
  }
  const vertex_faces inc(*bunny);
  double previous = l21_distortion(p.fragments, normals, areas);
  for (std::size_t k : {2000u, 1000u, 200u, 54u}) {
    INFO("K = " << k);
    const auto m = merge_fragments(*bunny, inc, p.fragments, normals, areas, k);
    CHECK(m.count() == k);
    // L2,1 of a region is 2 (A - |S|): the identity the merge cost rests on.
    std::vector<glm::dvec3> s(m.count(), glm::dvec3(0.0));
    std::vector<double> a(m.count(), 0.0);
    for (std::size_t f = 0; f < normals.size(); ++f) {
      s[m.fragment_of_face[f]] += areas[f] * normals[f];
      a[m.fragment_of_face[f]] += areas[f];
    }
    double identity = 0.0;
    for (std::size_t r = 0; r < s.size(); ++r) identity += 2.0 * (a[r] - glm::length(s[r]));
    const double d = l21_distortion(m, normals, areas);
    CHECK(identity / total == Approx(d).epsilon(1e-9));
    CHECK(d >= previous); // merging never lowers the error
    previous = d;
    // Every original fragment lies inside one merged fragment.
    std::vector<std::uint32_t> image(p.fragments.count(), ~0u);
    for (std::size_t f = 0; f < normals.size(); ++f) {
      auto& i = image[p.fragments.fragment_of_face[f]];
      if (i == ~0u) i = m.fragment_of_face[f];
      REQUIRE(i == m.fragment_of_face[f]);
    }
  }
}

TEST_CASE("merge_fragments: separate pieces never merge", "[geometry]") {
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 5, 5}, {6, 5, 5}, {5, 6, 5}};
  m.faces = {{0, 1, 2}, {3, 4, 5}};
  fragmentation f;
  f.fragment_of_face = {0, 1};
  f.fragment_size = {1, 1};
  const std::vector<glm::dvec3> normals{{0, 0, 1}, {0, 0, 1}};
  const std::vector<double> areas{0.5, 0.5};
  CHECK(merge_fragments(m, vertex_faces(m), f, normals, areas, 1).count() == 2);
}
