#include <catch2/catch.hpp>

#include <algorithm>

#include <glm/geometric.hpp>

#include <cmath>
#include <random>

#include "geometry/classify_normal.hpp"

using namespace ecove::geometry;

namespace {

glm::dvec3 unit(const glm::dvec3& v) { return v / std::sqrt(dot3(v, v)); }

glm::dvec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  for (;;) {
    const glm::dvec3 v{g(rng), g(rng), g(rng)};
    const double l2 = dot3(v, v);
    if (l2 > 1e-20) return v / std::sqrt(l2);
  }
}

// Every component of n nudged by -k..k ulps, one component at a time.
void push_with_ulp_neighbours(std::vector<glm::dvec3>& out, const glm::dvec3& n) {
  out.push_back(n);
  for (int c = 0; c < 3; ++c)
    for (int k : {1, 3}) {
      glm::dvec3 up = n, down = n;
      for (int s = 0; s < k; ++s) {
        up[c] = std::nextafter(up[c], 2.0);
        down[c] = std::nextafter(down[c], -2.0);
      }
      out.push_back(up);
      out.push_back(down);
    }
}

// Normals on the Voronoi boundaries of `vectors`, and a few ulps off them: the midpoint of
// every neighbouring pair whose midpoint is a boundary point, points further along that
// bisector, the cube's corners, edge midpoints and face centres.
// With stride > 1 only every stride-th code-vector's boundaries are probed (the reference's
// O(S) cost per normal makes every boundary of Gaea-64 about 10^11 dot products).
std::vector<glm::dvec3> boundary_normals(const std::vector<glm::dvec3>& vectors, std::size_t stride = 1) {
  std::vector<glm::dvec3> out;
  const std::size_t s = vectors.size();
  for (std::size_t a = 0; a < s; a += stride) {
    // The 8 nearest others are the candidate neighbours.
    std::vector<std::pair<double, std::size_t>> near;
    for (std::size_t b = 0; b < s; ++b)
      if (b != a) near.emplace_back(-dot3(vectors[a], vectors[b]), b);
    const std::size_t k = std::min<std::size_t>(8, near.size());
    std::partial_sort(near.begin(), near.begin() + static_cast<std::ptrdiff_t>(k), near.end());
    for (std::size_t r = 0; r < k; ++r) {
      const std::size_t b = near[r].second;
      if (b < a && stride == 1) continue; // each pair once
      const glm::dvec3 m = unit(vectors[a] + vectors[b]);
      const double da = dot3(m, vectors[a]);
      bool boundary = true;
      for (std::size_t c = 0; c < s && boundary; ++c)
        if (c != a && c != b && dot3(m, vectors[c]) > da + 1e-12) boundary = false;
      if (!boundary) continue;
      push_with_ulp_neighbours(out, m);
      // Along the bisector great circle: still equidistant from a and b.
      const glm::dvec3 w = unit(glm::cross(vectors[a], vectors[b]));
      for (double t : {-0.05, 0.05}) push_with_ulp_neighbours(out, unit(m + t * w));
    }
  }
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z)
        if (x || y || z) push_with_ulp_neighbours(out, unit(glm::dvec3(x, y, z)));
  return out;
}

void require_agreement(const normal_classifier& fast, const std::vector<glm::dvec3>& vectors,
                       const std::vector<glm::dvec3>& normals) {
  std::size_t mismatches = 0;
  for (const auto& n : normals) {
    const std::uint32_t expected = classify_brute_force(n, vectors);
    const std::uint32_t got = fast(n);
    if (got != expected && ++mismatches <= 5) {
      UNSCOPED_INFO("normal (" << n.x << ", " << n.y << ", " << n.z << "): fast " << got << ", brute force "
                               << expected);
    }
  }
  REQUIRE(mismatches == 0);
}

std::vector<gaea_schema> non_uniform_schemas() {
  return {{{3, 2, 4}}, {{4, 7, 3}}, {{4, 3, 2}}, {{2, 2, 5}}, {{1, 1, 9}}, {{1, 17, 2}}, {{40, 1, 1}}};
}

} // namespace

TEST_CASE("classify_brute_force: nearest by dot product, ties to the lowest index", "[geometry]") {
  const code_book g1(gaea_schema::uniform(1));
  CHECK(classify_brute_force({1, 0, 0}, g1.vectors()) == 0);
  CHECK(classify_brute_force({0, 0, -1}, g1.vectors()) == 5);
  CHECK(classify_brute_force(unit({0, 1, 1}), g1.vectors()) == 2);   // +Y and +Z tie: +Y is lower
  CHECK(classify_brute_force(unit({-1, -1, -1}), g1.vectors()) == 1); // -X, -Y, -Z tie
  CHECK(classify_brute_force({0, 0, 0}, g1.vectors()) == 0);
  CHECK(classify_brute_force({NAN, 1, 0}, g1.vectors()) == 0);
  CHECK(classify_brute_force({INFINITY, 0, 0}, g1.vectors()) == 0);
}

TEST_CASE("classify_normal: agrees with brute force on 10 million random normals", "[geometry]") {
  // Budgeted so that the brute-force reference costs about 3e9 dot products in all.
  std::mt19937_64 rng(20261212);
  const auto run = [&](const gaea_schema& schema, std::size_t count) {
    INFO(schema.name());
    const code_book book(schema);
    const normal_classifier fast(book);
    std::vector<glm::dvec3> normals(count);
    for (auto& n : normals) n = random_unit(rng);
    require_agreement(fast, book.vectors(), normals);
    // The sample reaches every code-vector where it is large enough to (at least 100 normals
    // a code): the agreement above covers every cell, not a few.
    if (count >= 100 * book.size()) {
      std::vector<std::uint8_t> seen(book.size(), 0);
      for (const auto& n : normals) seen[fast(n)] = 1;
      CHECK(std::count(seen.begin(), seen.end(), 1) == static_cast<std::ptrdiff_t>(book.size()));
    }
  };
  for (int n = 1; n <= 8; ++n) run(gaea_schema::uniform(n), 1'000'000);
  for (const auto& s : non_uniform_schemas()) run(s, 300'000);
  run(gaea_schema::uniform(16), 100'000);
  run(gaea_schema::uniform(32), 30'000);
  run(gaea_schema::uniform(64), 10'000);
}

TEST_CASE("classify_normal: agrees with brute force on boundary normals, Gaea-1 to Gaea-16", "[geometry]") {
  std::vector<gaea_schema> schemas = non_uniform_schemas();
  for (int n = 1; n <= 16; ++n) schemas.push_back(gaea_schema::uniform(n));
  for (const auto& schema : schemas) {
    INFO(schema.name());
    const code_book book(schema);
    const auto normals = boundary_normals(book.vectors());
    REQUIRE(normals.size() > book.size());
    require_agreement(normal_classifier(book), book.vectors(), normals);
  }
}

TEST_CASE("classify_normal: agrees with brute force on boundary normals, Gaea-17 to Gaea-64", "[geometry][slow]") {
  // The boundaries of about 500 code-vectors per schema, spread evenly by index.
  for (int n : {17, 24, 32, 48, 64}) {
    INFO("gaea-" << n);
    const code_book book(gaea_schema::uniform(n));
    require_agreement(normal_classifier(book), book.vectors(), boundary_normals(book.vectors(), book.size() / 500));
  }
}

TEST_CASE("classify_normal: zero, NaN and Inf normals get index 0 like the reference", "[geometry]") {
  const code_book book(gaea_schema::uniform(4));
  const normal_classifier fast(book);
  const double inf = INFINITY, nan = NAN;
  for (const glm::dvec3 n : {glm::dvec3(0, 0, 0), glm::dvec3(-0.0, 0, -0.0), glm::dvec3(nan, 0, 0), glm::dvec3(0, nan, 1),
                             glm::dvec3(0, 0, nan), glm::dvec3(inf, 0, 0), glm::dvec3(1, -inf, 0), glm::dvec3(nan, nan, nan)}) {
    CHECK(fast(n) == 0);
    CHECK(classify_brute_force(n, book.vectors()) == 0);
  }
  // Unnormalized, tiny and huge (finite) normals classify like their unit direction.
  std::mt19937_64 rng(7);
  for (int i = 0; i < 10000; ++i) {
    const glm::dvec3 n = random_unit(rng);
    for (double scale : {1e-300, 1e-30, 3.0, 1e30, 1e300})
      REQUIRE(fast(n * scale) == classify_brute_force(n * scale, book.vectors()));
  }
}

TEST_CASE("classify_normal: works for an arbitrary set of unit vectors", "[geometry]") {
  // Not a Gaea code-book: random sites, coarse grid. The exactness argument holds for any set.
  std::mt19937_64 rng(99);
  std::vector<glm::dvec3> sites(137);
  for (auto& s : sites) s = random_unit(rng);
  const normal_classifier fast(sites, {3, 5, 2});
  std::vector<glm::dvec3> normals(200'000);
  for (auto& n : normals) n = random_unit(rng);
  const auto boundary = boundary_normals(sites);
  normals.insert(normals.end(), boundary.begin(), boundary.end());
  require_agreement(fast, sites, normals);
}

TEST_CASE("classify_normal: Gaea-256 builds and stays exact", "[geometry][slow]") {
  const code_book book(gaea_schema::uniform(256));
  REQUIRE(book.size() == 393'216);
  const normal_classifier fast(book);
  WARN("Gaea-256 classifier: " << fast.grid_cells() << " grid cells, " << fast.mean_candidates()
                               << " candidates per cell (max " << fast.max_candidates() << "), "
                               << fast.memory_bytes() / (1024.0 * 1024.0) << " MiB");
  std::mt19937_64 rng(256);
  std::vector<glm::dvec3> normals(2'000);
  for (auto& n : normals) n = random_unit(rng);
  require_agreement(fast, book.vectors(), normals);
}
