#include <catch2/catch.hpp>

#include <deque>
#include <map>
#include <set>

#include "geometry/classify_faces.hpp"
#include "geometry/face_normals.hpp"
#include "geometry/group_polygons.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

// Algorithm 2.1 as the thesis writes it: seed a fragment at each unassigned face in order,
// flood through a queue of neighbours with the same code. Neighbours come from a map of
// edges (edge rule) or of vertices (vertex rule) built here, independently of vertex_faces.
std::vector<std::uint32_t> reference_fragments(const triangle_mesh& m, const std::vector<std::uint32_t>& codes,
                                               adjacency rule) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::uint32_t>> by_edge;
  std::vector<std::vector<std::uint32_t>> by_vertex(m.vertices.size());
  for (std::uint32_t f = 0; f < m.faces.size(); ++f)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = m.faces[f][e], b = m.faces[f][(e + 1) % 3];
      by_edge[{std::min(a, b), std::max(a, b)}].push_back(f);
      by_vertex[a].push_back(f);
    }
  constexpr std::uint32_t none = ~0u;
  std::vector<std::uint32_t> label(m.faces.size(), none);
  std::uint32_t next = 0;
  for (std::uint32_t seed = 0; seed < m.faces.size(); ++seed) {
    if (label[seed] != none) continue;
    std::deque<std::uint32_t> queue{seed};
    label[seed] = next;
    while (!queue.empty()) {
      const std::uint32_t f = queue.front();
      queue.pop_front();
      const auto visit = [&](std::uint32_t g) {
        if (label[g] == none && codes[g] == codes[seed]) {
          label[g] = next;
          queue.push_back(g);
        }
      };
      for (int e = 0; e < 3; ++e) {
        const std::uint32_t a = m.faces[f][e], b = m.faces[f][(e + 1) % 3];
        if (rule == adjacency::edge)
          for (std::uint32_t g : by_edge[{std::min(a, b), std::max(a, b)}]) visit(g);
        else
          for (std::uint32_t g : by_vertex[a]) visit(g);
      }
    }
    ++next;
  }
  return label;
}

std::vector<std::uint32_t> codes_for(const triangle_mesh& m, const gaea_schema& s) {
  const code_book book(s);
  const normal_classifier classify(book);
  return classify_faces(m, vertex_faces(m), classify).codes;
}

void check_partition_of_faces(const fragmentation& f, std::size_t faces) {
  REQUIRE(f.fragment_of_face.size() == faces);
  std::vector<std::uint32_t> size(f.count(), 0);
  for (std::uint32_t l : f.fragment_of_face) {
    REQUIRE(l < f.count());
    ++size[l];
  }
  REQUIRE(size == f.fragment_size);
  for (std::uint32_t s : size) REQUIRE(s > 0);
}

} // namespace

TEST_CASE("group_polygons: faces meeting at one vertex join only under the vertex rule", "[geometry]") {
  // Two triangles touching at vertex 0 (a bow tie), and a third sharing an edge with the first.
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}, {0, 3, 4}, {0, 2, 5}};
  const vertex_faces inc(m);
  const std::vector<std::uint32_t> same{7, 7, 7};
  CHECK(group_polygons(m, inc, same, adjacency::vertex).count() == 1);
  const auto by_edge = group_polygons(m, inc, same, adjacency::edge);
  CHECK(by_edge.count() == 2);
  CHECK(by_edge.fragment_of_face == std::vector<std::uint32_t>{0, 1, 0});
  const std::vector<std::uint32_t> differ{1, 1, 2};
  CHECK(group_polygons(m, inc, differ, adjacency::vertex).count() == 2);
  CHECK(group_polygons(m, inc, differ, adjacency::edge).count() == 3);
}

TEST_CASE("group_polygons: a non-manifold edge joins all of its faces", "[geometry]") {
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  m.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}}; // three faces on edge 0-1
  const std::vector<std::uint32_t> same{0, 0, 0};
  const auto f = group_polygons(m, vertex_faces(m), same, adjacency::edge);
  CHECK(f.count() == 1);
  CHECK(f.fragment_size == std::vector<std::uint32_t>{3});
}

TEST_CASE("group_polygons: matches Algorithm 2.1 on real meshes, both rules", "[geometry]") {
  for (const char* name : {"bunny.ply", "fandisk.obj", "blade.off", "torus.stl", "cube_shuffled.off"}) {
    const auto* m = ecove::testing::need_mesh(name, "the comparison with Algorithm 2.1 runs on real meshes");
    if (!m) continue;
    for (int n : {1, 3, 8}) {
      const auto codes = codes_for(*m, gaea_schema::uniform(n));
      for (auto rule : {adjacency::edge, adjacency::vertex}) {
        INFO(name << " gaea-" << n << " " << name_of(rule));
        const auto f = group_polygons(*m, vertex_faces(*m), codes, rule);
        check_partition_of_faces(f, m->faces.size());
        REQUIRE(f.fragment_of_face == reference_fragments(*m, codes, rule));
      }
    }
  }
}

TEST_CASE("group_polygons: the dragon's 151 pieces stay apart", "[geometry]") {
  const auto* m = ecove::testing::need_mesh("dragon.ply", "the dragon is the thesis's multi-component mesh");
  if (!m) return;
  // One code for every face: fragments are then the connected components.
  const std::vector<std::uint32_t> one(m->faces.size(), 0);
  const vertex_faces inc(*m);
  CHECK(group_polygons(*m, inc, one, adjacency::vertex).count() == 151);
  const auto codes = codes_for(*m, gaea_schema::uniform(8));
  const auto f = group_polygons(*m, inc, codes, adjacency::edge);
  check_partition_of_faces(f, m->faces.size());
  CHECK(f.fragment_of_face == reference_fragments(*m, codes, adjacency::edge));
}
