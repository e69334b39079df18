// EMP's invariants over every mesh in the mesh folder (../shared/meshes/MANIFEST.md): each
// face in exactly one fragment, fragments connected, weeding leaves no orphan that had a
// neighbour, every mask has its fragment's boundary, the schema search's largest share falls.
#include <catch2/catch.hpp>

#include "geometry/flatten_fragment.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/refine_schema.hpp"
#include "mesh_checks.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

using ecove::testing::boundary_of;
using ecove::testing::tri;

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
      REQUIRE(ecove::testing::fragments_connected(m, p->fragments));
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
  for (const char* name : {"bunny.ply", "horse.ply", "armadillo.off", "blade.off", "fandisk.obj",
                           "torus.stl", "bunny_low.obj", "cube_quads.off", "two_triangles.off", "cube_shuffled.off",
                           "corner_with_hole.off"}) {
    const auto* m = ecove::testing::need_mesh(name, "the invariants are checked over every mesh of the folder");
    if (m) check_invariants(name, *m);
  }
}

TEST_CASE("emp: invariants hold on the large meshes", "[geometry][slow]") {
  for (const char* name : {"dragon.ply"}) {
    const auto* m = ecove::testing::need_mesh(name, "the invariants are checked over every mesh of the folder");
    if (m) check_invariants(name, *m);
  }
}

TEST_CASE("emp: the partition is the same on any number of threads", "[geometry]") {
  // The bunny (69,451 faces) is two classification blocks of 65,536 and two grouping blocks of
  // 32,768 vertices; a grid-built model, so many normals lie on cell boundaries, where a tie
  // rule that depended on order would show. The armadillo is 6 grouping blocks, so fragments
  // are joined from several threads at once.
  const char* name = GENERATE("bunny.ply", "armadillo.off");
  const auto* m = ecove::testing::need_mesh(name, "the partition is compared across thread counts");
  REQUIRE(m != nullptr);
  INFO(name);
  partition_options o;
  o.weeding = weeding_options{};
  const auto one = partition_mesh(*m, o);
  for (unsigned threads : {2u, 3u, 0u}) {
    INFO(threads << " threads");
    o.threads = threads;
    const auto many = partition_mesh(*m, o);
    CHECK(many.codes.codes == one.codes.codes);
    CHECK(many.codes.degenerate == one.codes.degenerate);
    CHECK(many.fragments.fragment_of_face == one.fragments.fragment_of_face);
    CHECK(many.weeded == one.weeded);
  }
}
