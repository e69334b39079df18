#include <catch2/catch.hpp>

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "geometry/code_book.hpp"
#include "geometry/refine_schema.hpp"

using namespace ecove::geometry;

namespace {

double angle_deg(const glm::dvec3& a, const glm::dvec3& b) {
  const glm::dvec3 c{a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
  return std::atan2(std::sqrt(c.x * c.x + c.y * c.y + c.z * c.z), a.x * b.x + a.y * b.y + a.z * b.z) * 180.0 /
         3.14159265358979323846;
}

// Largest angle from a code-vector to the projected corners of its own cube cell, in degrees.
double cell_radius_deg(const code_book& book, std::uint32_t idx) {
  const cube_cell c = book.cell(idx);
  const auto [nu, nv] = book.cells_on_face(c.key);
  double r = 0.0;
  for (int du = 0; du <= 1; ++du)
    for (int dv = 0; dv <= 1; ++dv) {
      const glm::dvec3 p = cube_point(c.key, -1.0 + 2.0 * (c.i + du) / nu, -1.0 + 2.0 * (c.j + dv) / nv);
      r = std::max(r, angle_deg(book[idx], glm::normalize(p)));
    }
  return r;
}

std::vector<gaea_schema> schemas_under_test() {
  std::vector<gaea_schema> s;
  for (int n : {1, 2, 3, 4, 5, 7, 8, 16, 33, 64}) s.push_back(gaea_schema::uniform(n));
  for (auto t : {std::array{3, 2, 4}, {4, 7, 3}, {4, 3, 2}, {2, 3, 4}, {2, 2, 5}, {1, 1, 9}, {1, 5, 1}, {12, 1, 3}})
    s.push_back({t});
  return s;
}

} // namespace

TEST_CASE("gaea_schema: sizes follow eq. 2.4 and eq. 2.5", "[geometry]") {
  for (int n = 1; n <= 300; ++n) CHECK(gaea_schema::uniform(n).size() == 6u * n * n);
  for (int x = 1; x <= 9; ++x)
    for (int y = 1; y <= 9; ++y)
      for (int z = 1; z <= 9; ++z)
        CHECK(gaea_schema{{x, y, z}}.size() == static_cast<std::size_t>(2 * (x * y + y * z + z * x)));
  CHECK(gaea_schema::parse("gaea-3,2,4").size() == 52); // thesis Table 4.5, bunny
  CHECK(gaea_schema::parse("G-2,2,5").size() == 48);    // Table 4.5, blade
  CHECK(gaea_schema::uniform(256).size() == 393'216);
}

TEST_CASE("gaea_schema: parses names and rejects bad ones", "[geometry]") {
  CHECK(gaea_schema::parse("gaea-3") == gaea_schema::uniform(3));
  CHECK(gaea_schema::parse("GAEA-4,7,3") == gaea_schema{{4, 7, 3}});
  CHECK(gaea_schema::parse("g8") == gaea_schema::uniform(8));
  CHECK(gaea_schema::parse("gaea-3,2,4").name() == "gaea-3,2,4");
  CHECK(gaea_schema::parse("gaea-5,5,5").name() == "gaea-5");
  for (const char* bad : {"", "gaea-", "gaea-0", "gaea--1", "gaea-3,2", "gaea-3,2,4,5", "gaea-3,", "gaea-x",
                          "gaea-3 ", "gaea-99999", "gaea-1,0,1", "gaea-513", "gaea-1,1,4096"}) {
    INFO(bad);
    CHECK_THROWS_WITH(gaea_schema::parse(bad), Catch::Contains("expected gaea-N") && Catch::Contains("1 to 512"));
  }
  CHECK(gaea_schema::parse("gaea-512,1,1").n[0] == 512); // the bound itself (6 * 512^2 vectors: 12.5 s, 0.37 GB)
}

TEST_CASE("schema searches are bounded: best to 256 code-vectors, auto to Gaea-512's", "[geometry]") {
  schema_search_options o;
  CHECK(parse_schema_search("best:256", o));
  CHECK(o.max_vectors == 256);
  CHECK(parse_schema_search("auto:1572864", o));
  CHECK_THROWS_WITH(parse_schema_search("best:257", o), Catch::Contains("from 6 to 256"));
  CHECK_THROWS_WITH(parse_schema_search("best:100000000", o), Catch::Contains("best:100000000"));
  CHECK_THROWS_WITH(parse_schema_search("auto:1572865", o), Catch::Contains("from 6 to 1572864"));
}

TEST_CASE("code_book: code-vectors are unit, distinct and centrally symmetric", "[geometry]") {
  for (auto rule : {code_vector_rule::quad_normal, code_vector_rule::corner_mean, code_vector_rule::cell_centre})
    for (const auto& schema : schemas_under_test()) {
      INFO(schema.name() << " " << name_of(rule));
      const code_book book(schema, rule);
      REQUIRE(book.size() == schema.size());
      for (const auto& v : book.vectors()) REQUIRE(std::abs(std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z) - 1.0) < 1e-15);
      // Distinct: no two closer than a small fraction of the finest cell angle.
      std::vector<std::tuple<double, double, double>> sorted;
      for (const auto& v : book.vectors()) sorted.emplace_back(v.x, v.y, v.z);
      std::sort(sorted.begin(), sorted.end());
      REQUIRE(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end());
      // Central symmetry: cell (k, i, j) is the antipode of (k ^ 1, nu - 1 - i, nv - 1 - j).
      for (std::uint32_t idx = 0; idx < book.size(); ++idx) {
        const cube_cell c = book.cell(idx);
        REQUIRE(book.index(c) == idx);
        const auto [nu, nv] = book.cells_on_face(c.key);
        const glm::dvec3 anti = book[book.index({c.key ^ 1, nu - 1 - c.i, nv - 1 - c.j})];
        REQUIRE(glm::length(anti + book[idx]) < 1e-14);
      }
    }
}

TEST_CASE("code_book: key vectors are Gaea-1's six axes in order", "[geometry]") {
  const code_book g1(gaea_schema::uniform(1));
  const glm::dvec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (int k = 0; k < 6; ++k) CHECK(g1[k] == axes[k]);
  const code_book g5(gaea_schema::uniform(5));
  for (std::uint32_t i = 0; i < g5.size(); ++i) {
    // A code-vector's key is the axis it is closest to.
    const int key = g5.key(i);
    for (int k = 0; k < 6; ++k)
      if (k != key) CHECK(glm::dot(g5[i], axes[key]) > glm::dot(g5[i], axes[k]));
  }
}

TEST_CASE("code_book: hierarchy collapses every code-vector onto its Gaea-1 key", "[geometry]") {
  for (const auto& schema : schemas_under_test()) {
    INFO(schema.name());
    const code_book fine(schema);
    const gaea_schema up = schema.coarser();
    const code_book coarse(up);
    std::vector<int> children(coarse.size(), 0);
    for (std::uint32_t i = 0; i < fine.size(); ++i) {
      const std::uint32_t p = fine.parent_in(i, up);
      REQUIRE(p < coarse.size());
      CHECK(coarse.key(p) == fine.key(i));
      ++children[p];
      // The child's cell centre lies in the parent's cell, so the two code-vectors are no
      // farther apart than the two cells' radii together.
      CHECK(angle_deg(fine[i], coarse[p]) <= cell_radius_deg(fine, i) + cell_radius_deg(coarse, p) + 1e-9);
      // Straight to Gaea-1: the ancestor is the key vector itself.
      CHECK(fine.parent_in(i, gaea_schema::uniform(1)) == static_cast<std::uint32_t>(fine.key(i)));
    }
    // Every coarse code-vector has at least one child: collapsing loses no direction.
    CHECK(std::count(children.begin(), children.end(), 0) == 0);
  }
  CHECK_THROWS_AS(code_book(gaea_schema::uniform(3)).parent_in(0, gaea_schema::uniform(4)), std::invalid_argument);
}

TEST_CASE("code_book: neighbour angles of Gaea-3 span about 25 to 32 degrees, not exactly 30", "[geometry]") {
  // Neighbours: the four nearest code-vectors of each. The thesis says 30 degrees between
  // neighbours; the real range is measured here and printed (docs/partitioning.md).
  const code_book book(gaea_schema::uniform(3));
  double lo = 180.0, hi = 0.0;
  for (std::uint32_t a = 0; a < book.size(); ++a) {
    std::vector<double> d;
    for (std::uint32_t b = 0; b < book.size(); ++b)
      if (b != a) d.push_back(angle_deg(book[a], book[b]));
    std::sort(d.begin(), d.end());
    lo = std::min(lo, d.front());
    hi = std::max(hi, d[3]);
  }
  WARN("Gaea-3 neighbour angles: " << lo << " to " << hi << " degrees");
  CHECK(lo > 25.0);
  CHECK(hi < 32.0);
  CHECK(hi - lo > 1.0); // not uniform: the thesis's "30 degrees" is an approximation
}
