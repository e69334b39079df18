#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>

#include "geometry/classify_normal.hpp"
#include "geometry/face_normals.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/partition_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

std::string two_decimals(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", x);
  return buf;
}

struct table_column {
  const char* schema;
  const char* highest;
  const char* lowest;
  const char* average;
};

// Thesis Tables 4.2-4.5 as printed.
constexpr table_column bunny_column[] = {
    {"gaea-1", "21.05", "13.84", "16.67"},
    {"gaea-3", "6.89", "0.58", "1.85"},
    {"gaea-4", "3.14", "0.20", "1.04"},
    {"gaea-3,2,4", "4.66", "0.51", "1.92"},
};

mesh_partition run(const triangle_mesh& m, const char* schema, code_vector_rule rule = code_vector_rule::quad_normal,
                   adjacency a = adjacency::edge) {
  partition_options o;
  o.schema = gaea_schema::parse(schema);
  o.rule = rule;
  o.connectivity = a;
  return partition_mesh(m, o);
}

} // namespace

TEST_CASE("partition_mesh: reproduces the thesis's bunny column of Tables 4.2-4.5 exactly", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the thesis's tables are for the 69,451-face bunny");
  if (!bunny) return;
  REQUIRE(bunny->faces.size() == 69'451);
  for (const auto& c : bunny_column) {
    INFO(c.schema);
    const auto p = run(*bunny, c.schema);
    CHECK(two_decimals(p.density.highest) == c.highest);
    CHECK(two_decimals(p.density.lowest) == c.lowest);
    CHECK(two_decimals(p.density.average) == c.average);
  }
}

TEST_CASE("partition_mesh: only the quad-normal code-vectors reproduce the bunny column", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the thesis's tables are for the 69,451-face bunny");
  if (!bunny) return;
  for (auto rule : {code_vector_rule::corner_mean, code_vector_rule::cell_centre}) {
    int matching = 0;
    for (const auto& c : bunny_column) {
      const auto p = run(*bunny, c.schema, rule);
      matching += two_decimals(p.density.highest) == c.highest && two_decimals(p.density.lowest) == c.lowest;
    }
    INFO(name_of(rule));
    CHECK(matching == 1); // Gaea-1 is the same for every rule (its code-vectors are the axes)
  }
}

TEST_CASE("partition_mesh: bunny Gaea-3 fragment counts under both rules", "[geometry]") {
  // The thesis reports 5,076 fragments (2.2.1.3). The edge rule gives 5,083 (0.14% more);
  // the vertex rule, the thesis's written definition, gives about half.
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the thesis's 5,076 fragments are for the bunny");
  if (!bunny) return;
  const auto edge = run(*bunny, "gaea-3", code_vector_rule::quad_normal, adjacency::edge);
  const auto vertex = run(*bunny, "gaea-3", code_vector_rule::quad_normal, adjacency::vertex);
  WARN("bunny gaea-3 fragments: edge " << edge.summary.fragments << ", vertex " << vertex.summary.fragments
                                       << " (thesis 5,076)");
  CHECK(std::abs(static_cast<double>(edge.summary.fragments) - 5076.0) / 5076.0 < 0.005);
  CHECK(std::abs(static_cast<double>(vertex.summary.fragments) - 5076.0) / 5076.0 > 0.3);
}

TEST_CASE("partition_mesh: the Gaea-5 sphere gives the thesis's Gaea-5 column", "[geometry]") {
  const triangle_mesh sphere = gaea_sphere_mesh(5);
  REQUIRE(sphere.faces.size() == 300);
  const auto g1 = run(sphere, "gaea-1");
  CHECK(two_decimals(g1.density.highest) == "16.67");
  CHECK(two_decimals(g1.density.lowest) == "16.67");
  CHECK(faces_per_code(g1.codes.codes, 6) == std::vector<std::uint32_t>(6, 50));
  for (const char* s : {"gaea-3", "gaea-4"}) {
    INFO(s);
    const auto p = run(sphere, s);
    CHECK(two_decimals(p.density.highest) == "2.67"); // 8 of 300 triangles
    CHECK(two_decimals(p.density.lowest) == "0.67");  // 2 of 300
  }
}

TEST_CASE("partition_mesh: the Gaea-5 sphere's Gaea-4 column depends on the tie rule", "[geometry]") {
  // With Gaea-4 (even: a cell boundary runs through each cube face centre) 108 of the sphere's
  // 300 triangle normals lie exactly on Voronoi boundaries, so which code-vector gets each
  // depends on the tie rule. Ties to the lowest index (our rule) give the thesis's figures;
  // ties to the highest index move triangles between code-vectors but, by the sphere's
  // symmetry, leave the highest and lowest shares as they are. With Gaea-3 nothing ties.
  const triangle_mesh sphere = gaea_sphere_mesh(5);
  const auto normals = compute_face_normals(sphere).normals;
  for (int n : {3, 4}) {
    INFO("gaea-" << n);
    const code_book book(gaea_schema::uniform(n));
    std::size_t ties = 0;
    std::vector<std::uint32_t> lowest, highest;
    for (const auto& nf : normals) {
      double best = -2.0;
      for (const auto& v : book.vectors()) best = std::max(best, dot3(nf, v));
      std::uint32_t lo = ~0u, hi = 0, at_best = 0;
      for (std::uint32_t i = 0; i < book.size(); ++i)
        if (dot3(nf, book[i]) == best) {
          lo = std::min(lo, i);
          hi = i;
          ++at_best;
        }
      ties += at_best > 1;
      lowest.push_back(lo);
      highest.push_back(hi);
    }
    const auto lo = code_densities(lowest, book.size()), hi = code_densities(highest, book.size());
    WARN("gaea-" << n << ": " << ties << " of 300 sphere triangles tie; ties to lowest index: " << two_decimals(lo.highest)
                 << " / " << two_decimals(lo.lowest) << ", to highest: " << two_decimals(hi.highest) << " / "
                 << two_decimals(hi.lowest));
    CHECK(two_decimals(lo.highest) == "2.67");
    CHECK(two_decimals(lo.lowest) == "0.67");
    if (n == 3) CHECK(ties == 0);
    if (n == 4) {
      CHECK(ties > 0);
      CHECK(faces_per_code(lowest, book.size()) != faces_per_code(highest, book.size()));
      CHECK(two_decimals(hi.highest) == "2.67");
      CHECK(two_decimals(hi.lowest) == "0.67");
    }
  }
}
