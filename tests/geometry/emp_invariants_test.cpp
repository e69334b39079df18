// EMP's invariants over every mesh in the mesh folder (../shared/meshes/MANIFEST.md): each
// face in exactly one fragment, fragments connected, weeding leaves no orphan that had a
// neighbour, every mask has its fragment's boundary, the schema search's largest share falls.
#include <catch2/catch.hpp>

#include <deque>
#include <map>
#include <set>

#include "geometry/flatten_fragment.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/refine_schema.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

using tri = std::array<std::uint32_t, 3>;

std::set<std::pair<std::uint32_t, std::uint32_t>> boundary_of(const std::vector<tri>& tris) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> count;
  for (const auto& t : tris)
    for (int e = 0; e < 3; ++e) ++count[{t[e], t[(e + 1) % 3]}];
  std::set<std::pair<std::uint32_t, std::uint32_t>> b;
  for (const auto& [e, c] : count)
    if (!count.count({e.second, e.first})) b.insert(e);
  return b;
}

// Pieces of each fragment under edge adjacency (1 each when connected), by flood fill.
std::vector<int> pieces(const triangle_mesh& m, const fragmentation& f) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::uint32_t>> by_edge;
  for (std::uint32_t face = 0; face < m.faces.size(); ++face)
    for (int e = 0; e < 3; ++e) {
      const auto a = m.faces[face][e], b = m.faces[face][(e + 1) % 3];
      by_edge[{std::min(a, b), std::max(a, b)}].push_back(face);
    }
  std::vector<char> seen(m.faces.size(), 0);
  std::vector<int> count(f.count(), 0);
  for (std::uint32_t s = 0; s < m.faces.size(); ++s) {
    if (seen[s]) continue;
    ++count[f.fragment_of_face[s]];
    std::deque<std::uint32_t> q{s};
    seen[s] = 1;
    while (!q.empty()) {
      const auto face = q.front();
      q.pop_front();
      for (int e = 0; e < 3; ++e) {
        const auto a = m.faces[face][e], b = m.faces[face][(e + 1) % 3];
        for (auto g : by_edge[{std::min(a, b), std::max(a, b)}])
          if (!seen[g] && f.fragment_of_face[g] == f.fragment_of_face[s]) {
            seen[g] = 1;
            q.push_back(g);
          }
      }
    }
  }
  return count;
}

void check_invariants(const std::string& name, const triangle_mesh& m) {
  for (const char* schema : {"gaea-1", "gaea-3", "gaea-3,2,4"}) {
    INFO(name << " " << schema);
    partition_options o;
    o.schema = gaea_schema::parse(schema);
    const auto grouped = partition_mesh(m, o);
    o.weeding = weeding_options{};
    const auto weeded = partition_mesh(m, o);
    for (const auto* p : {&grouped, &weeded}) {
      std::size_t sum = 0;
      for (auto s : p->fragments.fragment_size) sum += s;
      REQUIRE(sum == m.faces.size());
      const auto c = pieces(m, p->fragments);
      REQUIRE(std::all_of(c.begin(), c.end(), [](int k) { return k == 1; }));
    }
    CHECK(weeded.summary.orphans == weeded.stranded);
    mask_options mo;
    mo.tolerance = 0.005;
    const auto masks = flatten_fragments(m, weeded.fragments, mo);
    std::vector<std::vector<tri>> faces_of(weeded.fragments.count());
    for (std::uint32_t f = 0; f < m.faces.size(); ++f) faces_of[weeded.fragments.fragment_of_face[f]].push_back(m.faces[f]);
    for (std::size_t k = 0; k < faces_of.size(); ++k) {
      REQUIRE(!masks.masks[k].triangles.empty());
      REQUIRE(masks.masks[k].triangles.size() <= faces_of[k].size());
      REQUIRE(boundary_of(masks.masks[k].triangles) == boundary_of(faces_of[k]));
    }
  }
  schema_search_options s;
  s.max_vectors = 100;
  const auto search = refine_schema(m, s);
  for (std::size_t i = 1; i < search.steps.size(); ++i)
    CHECK(search.steps[i].density.highest < search.steps[i - 1].density.highest);
}

} // namespace

TEST_CASE("emp: invariants hold on every small mesh of the mesh folder", "[geometry]") {
  for (const char* name : {"bunny.ply", "horse.ply", "armadillo.off", "blade.off", "fandisk.obj", "rocker_arm.obj",
                           "torus.stl", "bunny_low.obj", "cube_quads.off", "two_triangles.off", "cube_shuffled.off",
                           "corner_with_hole.off"}) {
    const auto* m = ecove::testing::need_mesh(name, "the invariants are checked over every mesh of the folder");
    if (m) check_invariants(name, *m);
  }
}

TEST_CASE("emp: invariants hold on the large meshes", "[geometry][slow]") {
  for (const char* name : {"igea.ply", "dragon.ply"}) {
    const auto* m = ecove::testing::need_mesh(name, "the invariants are checked over every mesh of the folder");
    if (m) check_invariants(name, *m);
  }
}
