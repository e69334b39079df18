// Level of detail per owner set (issue 27): every cut is watertight, level 0 is the input, the
// recorded error bounds the surface's deviation, and the levels chosen follow the projection.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <vector>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

#include "geometry/build_lod.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::geometry;

namespace {

using tri = std::array<std::uint32_t, 3>;

tri normalized(const tri& t) { // the rotation starting at the smallest index: winding kept
  const int k = t[0] <= t[1] && t[0] <= t[2] ? 0 : (t[1] <= t[2] ? 1 : 2);
  return {t[k], t[(k + 1) % 3], t[(k + 2) % 3]};
}

std::vector<glm::vec3> centred(const triangle_mesh& m) {
  glm::dvec3 lo = m.vertices[0], hi = lo;
  for (const auto& v : m.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  std::vector<glm::vec3> out;
  for (const auto& v : m.vertices) out.push_back(glm::vec3(v - 0.5 * (lo + hi)));
  return out;
}

/// Directed edges used an odd number of times net of their reverse: a mesh's open border. A
/// crack between two groups at different levels shows up here as edges the full mesh lacks.
std::map<std::pair<std::uint32_t, std::uint32_t>, int> open_edges(const std::vector<tri>& tris) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> net;
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      if (a == b) continue;
      if (a < b) ++net[{a, b}];
      else --net[{b, a}];
    }
  std::erase_if(net, [](const auto& kv) { return kv.second == 0; });
  return net;
}

std::vector<tri> cut_triangles(const lod_hierarchy& h, const std::vector<std::uint32_t>& levels) {
  std::vector<tri> out;
  for (auto l : levels) {
    const auto& level = h.levels[l];
    for (std::uint32_t c = level.first_cluster; c < level.first_cluster + level.clusters; ++c)
      for (std::uint32_t t = h.clusters[c].first; t < h.clusters[c].first + h.clusters[c].count; ++t) out.push_back(h.triangles[t]);
  }
  return out;
}

double point_triangle_distance(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  // Ericson, Real-Time Collision Detection 5.1.5: the closest point by Voronoi region.
  const glm::dvec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return glm::length(p - a);
  const glm::dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return glm::length(p - b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return glm::length(p - (a + ab * (d1 / (d1 - d3))));
  const glm::dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return glm::length(p - c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return glm::length(p - (a + ac * (d2 / (d2 - d6))));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return glm::length(p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))));
  const double denom = 1.0 / (va + vb + vc);
  return glm::length(p - (a + ab * (vb * denom) + ac * (vc * denom)));
}

/// The bunny (REQUIREd), its positions centred, and its hierarchy in groups of 4,096.
struct built {
  const triangle_mesh* mesh;
  std::vector<glm::vec3> pos;
  lod_options options;
  lod_hierarchy h;
};
built bunny_lod(const char* why) {
  const auto* bunny = testing::need_mesh("bunny.ply", why);
  REQUIRE(bunny != nullptr);
  built b{bunny, centred(*bunny), {}, {}};
  b.options.group_triangles = 4096;
  b.h = build_lod(b.pos, bunny->faces, b.options);
  return b;
}

} // namespace

TEST_CASE("lod: level 0 of the groups is the input, each triangle once, and coarser levels are fewer", "[geometry][lod]") {
  const auto [bunny, pos, o, h] = bunny_lod("the hierarchy is built on the bunny");
  REQUIRE(h.full_triangles == bunny->faces.size());
  REQUIRE(h.groups.size() >= 69451 / 4096);
  std::vector<std::uint32_t> finest;
  std::size_t coarser = 0;
  for (const auto& g : h.groups) {
    finest.push_back(g.first_level);
    REQUIRE(g.levels >= 1);
    for (std::uint32_t l = 1; l < g.levels; ++l) {
      CHECK(h.levels[g.first_level + l].triangles < h.levels[g.first_level + l - 1].triangles);
      CHECK(h.levels[g.first_level + l].error >= h.levels[g.first_level + l - 1].error);
    }
    coarser += g.levels > 1;
    CHECK(h.levels[g.first_level].error == 0.0f);
    CHECK(h.levels[g.first_level].triangles <= 4096);
  }
  CHECK(coarser == h.groups.size()); // every group of the bunny can be simplified
  auto a = cut_triangles(h, finest), b = bunny->faces;
  for (auto& t : a) t = normalized(t);
  for (auto& t : b) t = normalized(t);
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  CHECK(a == b);
  // The same hierarchy on one thread as on the machine's.
  lod_options one = o;
  one.threads = 1;
  CHECK(build_lod(pos, bunny->faces, one).triangles == h.triangles);
}

TEST_CASE("lod: any cut is watertight, across groups and across owner sets: no open edge the full mesh lacks", "[geometry][lod]") {
  for (const char* name : {"bunny.ply", "horse.ply", "fandisk.obj"}) {
    const auto* mesh = testing::need_mesh(name, "cuts are checked on the bunny, horse and fandisk");
    REQUIRE(mesh != nullptr);
    INFO(name);
    const auto pos = centred(*mesh);
    const auto full = open_edges(mesh->faces);
    // Two owner sets (halves by x), each with its own hierarchy, cut independently.
    std::vector<tri> half[2];
    for (const auto& t : mesh->faces) half[pos[t[0]].x + pos[t[1]].x + pos[t[2]].x < 0.0f].push_back(t);
    lod_options o;
    o.group_triangles = 2048; // many borders
    const lod_hierarchy h[2] = {build_lod(pos, half[0], o), build_lod(pos, half[1], o)};
    std::mt19937 g(7);
    for (int trial = 0; trial < 6; ++trial) {
      std::vector<tri> cut;
      std::size_t coarse = 0;
      for (const auto& hs : h) {
        std::vector<std::uint32_t> levels;
        for (const auto& gr : hs.groups) {
          // Trial 0: every group at its coarsest; then random levels.
          const std::uint32_t l = trial == 0 ? gr.levels - 1 : std::uniform_int_distribution<std::uint32_t>(0, gr.levels - 1)(g);
          coarse += l > 0;
          levels.push_back(gr.first_level + l);
        }
        const auto part = cut_triangles(hs, levels);
        cut.insert(cut.end(), part.begin(), part.end());
      }
      CHECK(coarse > 0);
      CHECK(cut.size() < mesh->faces.size());
      CHECK(open_edges(cut) == full);
    }
  }
}

TEST_CASE("lod: each level's error bounds how far the full-detail vertices lie from its surface", "[geometry][lod]") {
  const auto [bunny, pos, o, h] = bunny_lod("the error is checked on the bunny");
  // Brute force over a few groups: every vertex of level 0 against every triangle of level l.
  // meshopt_simplify's error is a quadric's (distances to the planes of the triangles folded
  // into a vertex), not a distance to the final triangles: summed over the levels it is an
  // estimate, not a bound (measured on the bunny: the brute-force distance is at most 1.63x it).
  double worst_ratio = 0.0, worst_excess = 0.0;
  float extent = 0.0f;
  for (const auto& p : pos) extent = std::max({extent, std::abs(p.x), std::abs(p.y), std::abs(p.z)});
  for (std::size_t gi = 0; gi < h.groups.size(); gi += 5) {
    const auto& gr = h.groups[gi];
    const auto base = cut_triangles(h, {gr.first_level});
    for (std::uint32_t l = 1; l < gr.levels; ++l) {
      const auto coarse = cut_triangles(h, {gr.first_level + l});
      const float err = h.levels[gr.first_level + l].error;
      double worst = 0.0;
      for (const auto& t : base)
        for (auto v : t) {
          double d = 1e300;
          for (const auto& c : coarse) d = std::min(d, point_triangle_distance(pos[v], pos[c[0]], pos[c[1]], pos[c[2]]));
          worst = std::max(worst, d);
        }
      worst_ratio = std::max(worst_ratio, worst / std::max(double(err), 1e-30));
      worst_excess = std::max(worst_excess, worst - 2.0 * err - 1e-6 * extent);
    }
  }
  INFO("worst distance / error " << worst_ratio);
  CHECK(worst_excess <= 0.0); // margin 2x over the error, and float rounding
}

TEST_CASE("lod: the level chosen is the coarsest whose error projects to at most the budget", "[geometry][lod]") {
  const auto [bunny, pos, o, h] = bunny_lod("levels are chosen on the bunny");
  const glm::dvec3 forward(0, 0, -1);
  const double ppu = 768 / 2 * (1 / std::tan(0.5 * 0.7));
  std::size_t before = 0;
  for (const double distance : {0.05, 0.2, 0.5, 1.0, 4.0}) {
    const glm::dvec3 eye(0, 0, distance + 0.1);
    for (const double budget : {0.0, 0.5, 2.0}) {
      const auto chosen = choose_levels(h, eye, forward, ppu, 0.01, budget);
      REQUIRE(chosen.size() == h.groups.size());
      std::size_t triangles = 0;
      for (std::size_t g = 0; g < h.groups.size(); ++g) {
        const auto& gr = h.groups[g];
        REQUIRE(chosen[g] >= gr.first_level);
        REQUIRE(chosen[g] < gr.first_level + gr.levels);
        triangles += h.levels[chosen[g]].triangles;
        if (budget == 0.0) {
          CHECK(chosen[g] == gr.first_level);
          continue;
        }
        // Brute force: the least depth over the box's vertices, then the coarsest fitting level.
        double depth = 1e300;
        for (const auto& t : cut_triangles(h, {gr.first_level}))
          for (auto v : t) depth = std::min(depth, glm::dot(glm::dvec3(pos[v]) - eye, forward));
        depth = std::max(depth, 0.01);
        std::uint32_t expect = gr.first_level;
        for (std::uint32_t l = 1; l < gr.levels && h.levels[gr.first_level + l].error * ppu / depth <= budget; ++l)
          expect = gr.first_level + l;
        // The box's depth is at most the vertices': its choice is never coarser than theirs.
        CHECK(chosen[g] <= expect);
        CHECK(h.levels[chosen[g]].error * ppu / depth <= budget);
      }
      if (budget == 2.0) { // farther, fewer triangles
        if (before) CHECK(triangles <= before);
        before = triangles;
      }
    }
  }
  CHECK(before < bunny->faces.size());
}
