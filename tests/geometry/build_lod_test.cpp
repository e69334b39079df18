// Level of detail per owner set (issue 27): every cut of the tree is watertight, the leaves'
// level 0 is the input, the recorded error bounds the surface's deviation, and the cut chosen
// follows the projection.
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

/// The group each level belongs to.
std::vector<std::uint32_t> group_of_levels(const lod_hierarchy& h) {
  std::vector<std::uint32_t> out(h.levels.size(), no_group);
  for (std::uint32_t g = 0; g < h.groups.size(); ++g)
    for (std::uint32_t l = 0; l < h.groups[g].levels; ++l) out[h.groups[g].first_level + l] = g;
  return out;
}

/// The leaves under group g (g itself for a leaf).
std::vector<std::uint32_t> leaves_under(const lod_hierarchy& h, std::uint32_t g) {
  if (h.groups[g].leaf()) return {g};
  auto a = leaves_under(h, h.groups[g].child[0]);
  const auto b = leaves_under(h, h.groups[g].child[1]);
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

/// Triangles of what a parent starts from: g's coarsest level, or its children's.
std::size_t coarsest_triangles(const lod_hierarchy& h, std::uint32_t g) {
  const auto& gr = h.groups[g];
  if (gr.levels) return h.levels[gr.first_level + gr.levels - 1].triangles;
  return coarsest_triangles(h, gr.child[0]) + coarsest_triangles(h, gr.child[1]);
}
float coarsest_error(const lod_hierarchy& h, std::uint32_t g) {
  const auto& gr = h.groups[g];
  if (gr.levels) return h.levels[gr.first_level + gr.levels - 1].error;
  return std::max(coarsest_error(h, gr.child[0]), coarsest_error(h, gr.child[1]));
}

/// A random cut of the tree below g: each node with levels is taken with probability `take`
/// (1: the coarsest cut), at a random level (or its coarsest, with `coarsest`); a leaf always.
void random_cut(const lod_hierarchy& h, std::uint32_t g, double take, bool coarsest, std::mt19937& rng,
                std::vector<std::uint32_t>& out) {
  const auto& gr = h.groups[g];
  if (gr.leaf() || (gr.levels && std::uniform_real_distribution<double>(0, 1)(rng) < take)) {
    const std::uint32_t l = coarsest ? gr.levels - 1 : std::uniform_int_distribution<std::uint32_t>(0, gr.levels - 1)(rng);
    out.push_back(gr.first_level + l);
    return;
  }
  random_cut(h, gr.child[0], take, coarsest, rng, out);
  random_cut(h, gr.child[1], take, coarsest, rng, out);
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

TEST_CASE("lod: level 0 of the leaves is the input, each triangle once, and each level is coarser than those below it", "[geometry][lod]") {
  const auto [bunny, pos, o, h] = bunny_lod("the hierarchy is built on the bunny");
  REQUIRE(h.full_triangles == bunny->faces.size());
  REQUIRE(h.leaves >= 69451 / 4096);
  REQUIRE(h.groups.size() == 2 * h.leaves - 1); // a binary tree
  REQUIRE(h.root == h.groups.size() - 1);
  std::vector<std::uint32_t> finest;
  std::size_t coarser = 0, inner_with_levels = 0;
  for (std::uint32_t g = 0; g < h.groups.size(); ++g) {
    const auto& gr = h.groups[g];
    CHECK(gr.leaf() == (g < h.leaves));
    for (std::uint32_t l = 1; l < gr.levels; ++l) {
      CHECK(h.levels[gr.first_level + l].triangles < h.levels[gr.first_level + l - 1].triangles);
      CHECK(h.levels[gr.first_level + l].error >= h.levels[gr.first_level + l - 1].error);
      CHECK(h.levels[gr.first_level + l].rank == h.levels[gr.first_level + l - 1].rank + 1);
    }
    if (gr.leaf()) {
      finest.push_back(gr.first_level);
      REQUIRE(gr.levels >= 1);
      coarser += gr.levels > 1;
      CHECK(h.levels[gr.first_level].error == 0.0f);
      CHECK(h.levels[gr.first_level].rank == 0);
      CHECK(h.levels[gr.first_level].triangles <= 4096);
      continue;
    }
    for (auto c : gr.child) {
      REQUIRE(c < g); // children first
      CHECK(glm::all(glm::lessThanEqual(gr.lo, h.groups[c].lo)));
      CHECK(glm::all(glm::greaterThanEqual(gr.hi, h.groups[c].hi)));
    }
    if (!gr.levels) continue;
    ++inner_with_levels;
    // An inner node's first level: fewer triangles than its children's coarsest together, and
    // more error than either.
    const auto& first = h.levels[gr.first_level];
    CHECK(first.triangles < coarsest_triangles(h, gr.child[0]) + coarsest_triangles(h, gr.child[1]));
    CHECK(first.error >= std::max(coarsest_error(h, gr.child[0]), coarsest_error(h, gr.child[1])));
  }
  CHECK(coarser == h.leaves); // every leaf of the bunny can be simplified
  CHECK(inner_with_levels > 0);
  // Merging goes past the leaves' locked borders: the root's coarsest is far below the leaves'.
  std::size_t leaves_coarsest = 0;
  for (std::uint32_t g = 0; g < h.leaves; ++g) leaves_coarsest += coarsest_triangles(h, g);
  INFO("leaves' coarsest " << leaves_coarsest << ", the root's " << coarsest_triangles(h, h.root));
  CHECK(coarsest_triangles(h, h.root) * 4 < leaves_coarsest);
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
    for (int trial = 0; trial < 8; ++trial) {
      INFO("trial " << trial);
      std::vector<tri> cut;
      std::size_t inner = 0;
      for (const auto& hs : h) {
        std::vector<std::uint32_t> levels;
        if (trial == 1) // every leaf at its coarsest
          for (std::uint32_t l = 0; l < hs.leaves; ++l) levels.push_back(hs.groups[l].first_level + hs.groups[l].levels - 1);
        else // trial 0: the coarsest cut from the root; then random cuts
          random_cut(hs, hs.root, trial == 0 ? 1.0 : 0.3, trial == 0, g, levels);
        const auto owner = group_of_levels(hs);
        for (auto l : levels) inner += !hs.groups[owner[l]].leaf();
        const auto part = cut_triangles(hs, levels);
        cut.insert(cut.end(), part.begin(), part.end());
      }
      if (trial != 1) CHECK(inner > 0);
      CHECK(cut.size() < mesh->faces.size());
      CHECK(open_edges(cut) == full);
    }
  }
}

TEST_CASE("lod: each level's error bounds how far the full-detail vertices lie from its surface", "[geometry][lod]") {
  const auto [bunny, pos, o, h] = bunny_lod("the error is checked on the bunny");
  // Brute force over a few groups, leaves and inner nodes: vertices of the full detail below
  // the group (at most about 3,000 of them, evenly spaced) against every triangle of level l.
  // meshopt_simplify's error is a quadric's (distances to the planes of the triangles folded
  // into a vertex), not a distance to the final triangles: summed over the levels it is an
  // estimate, not a bound (measured on the bunny: the brute-force distance is at most 1.63x it).
  double worst_ratio = 0.0, worst_excess = 0.0;
  float extent = 0.0f;
  for (const auto& p : pos) extent = std::max({extent, std::abs(p.x), std::abs(p.y), std::abs(p.z)});
  std::size_t inner = 0;
  for (std::uint32_t gi = 0; gi < h.groups.size(); gi += 5) {
    const auto& gr = h.groups[gi];
    std::vector<std::uint32_t> finest;
    for (auto leaf : leaves_under(h, gi)) finest.push_back(h.groups[leaf].first_level);
    std::vector<std::uint32_t> vertices;
    for (const auto& t : cut_triangles(h, finest))
      for (auto v : t) vertices.push_back(v);
    std::sort(vertices.begin(), vertices.end());
    vertices.erase(std::unique(vertices.begin(), vertices.end()), vertices.end());
    const std::size_t stride = 1 + vertices.size() / 3000;
    inner += !gr.leaf() && gr.levels > 0;
    for (std::uint32_t l = gr.leaf() ? 1 : 0; l < gr.levels; ++l) {
      const auto coarse = cut_triangles(h, {gr.first_level + l});
      const float err = h.levels[gr.first_level + l].error;
      double worst = 0.0;
      for (std::size_t i = 0; i < vertices.size(); i += stride) {
        double d = 1e300;
        for (const auto& c : coarse) d = std::min(d, point_triangle_distance(pos[vertices[i]], pos[c[0]], pos[c[1]], pos[c[2]]));
        worst = std::max(worst, d);
      }
      worst_ratio = std::max(worst_ratio, worst / std::max(double(err), 1e-30));
      worst_excess = std::max(worst_excess, worst - 2.0 * err - 1e-6 * extent);
    }
  }
  INFO("worst distance / error " << worst_ratio);
  CHECK(inner > 0);
  CHECK(worst_excess <= 0.0); // margin 2x over the error, and float rounding
}

TEST_CASE("lod: the cut covers every leaf once, each node at the coarsest level whose error projects to at most the budget", "[geometry][lod]") {
  const auto [bunny, pos, o, h] = bunny_lod("levels are chosen on the bunny");
  const glm::dvec3 forward(0, 0, -1);
  const double ppu = 768 / 2 * (1 / std::tan(0.5 * 0.7));
  const auto owner = group_of_levels(h);
  std::vector<std::uint32_t> parent(h.groups.size(), no_group);
  for (std::uint32_t g = 0; g < h.groups.size(); ++g)
    if (!h.groups[g].leaf())
      for (auto c : h.groups[g].child) parent[c] = g;
  const auto box_depth = [&](const lod_group& gr, const glm::dvec3& eye) {
    double depth = 1e300;
    for (int k = 0; k < 8; ++k)
      depth = std::min(depth, glm::dot(glm::dvec3(k & 1 ? gr.hi.x : gr.lo.x, k & 2 ? gr.hi.y : gr.lo.y, k & 4 ? gr.hi.z : gr.lo.z) - eye, forward));
    return std::max(depth, 0.01);
  };
  std::size_t before = 0, inner = 0;
  for (const double distance : {0.05, 0.2, 0.5, 1.0, 4.0, 16.0}) {
    const glm::dvec3 eye(0, 0, distance + 0.1);
    for (const double budget : {0.0, 0.5, 2.0}) {
      INFO("distance " << distance << ", budget " << budget);
      const auto chosen = choose_levels(h, eye, forward, ppu, 0.01, budget);
      std::vector<int> covered(h.leaves, 0);
      std::size_t triangles = 0;
      for (const auto level : chosen) {
        const auto g = owner[level];
        const auto& gr = h.groups[g];
        for (auto leaf : leaves_under(h, g)) ++covered[leaf];
        triangles += h.levels[level].triangles;
        inner += !gr.leaf();
        if (budget == 0.0) {
          CHECK((gr.leaf() && level == gr.first_level));
          continue;
        }
        // Brute force: the least depth over the full-detail vertices below the node. The
        // box's is at most theirs, so a level chosen by the box fits by the vertices too.
        double depth = 1e300;
        std::vector<std::uint32_t> finest;
        for (auto leaf : leaves_under(h, g)) finest.push_back(h.groups[leaf].first_level);
        for (const auto& t : cut_triangles(h, finest))
          for (auto v : t) depth = std::min(depth, glm::dot(glm::dvec3(pos[v]) - eye, forward));
        depth = std::max(depth, 0.01);
        if (!(gr.leaf() && level == gr.first_level)) CHECK(h.levels[level].error * ppu / depth <= budget);
        // The coarsest that fits: the node's next level does not, nor does the parent's first.
        if (level + 1 < gr.first_level + gr.levels) CHECK(h.levels[level + 1].error * ppu / box_depth(gr, eye) > budget);
        if (parent[g] != no_group && h.groups[parent[g]].levels) {
          const auto& p = h.groups[parent[g]];
          CHECK(h.levels[p.first_level].error * ppu / box_depth(p, eye) > budget);
        }
      }
      CHECK(std::all_of(covered.begin(), covered.end(), [](int n) { return n == 1; }));
      if (budget == 2.0) { // farther, fewer triangles
        if (before) CHECK(triangles <= before);
        before = triangles;
      }
    }
  }
  CHECK(inner > 0); // some cuts use the merged levels
  CHECK(before < bunny->faces.size());
}
