#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

#include "geometry/build_clusters.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::geometry;

namespace {

using tri = std::array<std::uint32_t, 3>;

// The rotation of a triangle that starts at its smallest index: the same triangle with the
// same winding normalizes to the same array, a flipped one does not.
tri normalized(const tri& t) {
  const int k = t[0] <= t[1] && t[0] <= t[2] ? 0 : (t[1] <= t[2] ? 1 : 2);
  return {t[k], t[(k + 1) % 3], t[(k + 2) % 3]};
}

std::vector<tri> sorted_normalized(const std::vector<tri>& ts) {
  std::vector<tri> out;
  out.reserve(ts.size());
  for (const auto& t : ts) out.push_back(normalized(t));
  std::sort(out.begin(), out.end());
  return out;
}

// Positions relative to the bounding box centre, in float, as agent_scene uploads them.
std::vector<glm::vec3> centred(const triangle_mesh& m) {
  glm::dvec3 lo = m.vertices[0], hi = lo;
  for (const auto& v : m.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const glm::dvec3 c = 0.5 * (lo + hi);
  std::vector<glm::vec3> out;
  for (const auto& v : m.vertices) out.push_back(glm::vec3(v - c));
  return out;
}

// Every structural property of a clustering of `tris`.
void check_clustering(std::span<const glm::vec3> pos, const std::vector<tri>& tris, const clustered_triangles& c,
                      const cluster_options& o) {
  // Every input triangle exactly once, with its winding.
  REQUIRE(c.triangles.size() == tris.size());
  CHECK(sorted_normalized(c.triangles) == sorted_normalized(tris));
  // Ranges contiguous, in order, disjoint, covering [0, n); within the limits.
  std::uint32_t next = 0;
  std::size_t over_triangles = 0, over_vertices = 0, empty = 0;
  for (const auto& k : c.clusters) {
    CHECK(k.first == next);
    next = k.first + k.count;
    empty += k.count == 0;
    over_triangles += k.count > o.max_triangles;
    std::set<std::uint32_t> vs;
    for (std::uint32_t t = k.first; t < k.first + k.count && t < c.triangles.size(); ++t)
      vs.insert(c.triangles[t].begin(), c.triangles[t].end());
    over_vertices += vs.size() > o.max_vertices;
  }
  CHECK(next == c.triangles.size());
  CHECK(empty == 0);
  CHECK(over_triangles == 0);
  CHECK(over_vertices == 0);
  // Bounding spheres hold their triangles' vertices. Margin: 1e-5 of the radius plus 1e-6 of
  // the largest coordinate (meshoptimizer computes the sphere in float; measured worst excess
  // 2.1e-7 of the radius on the bunny).
  float scale = 0.0f;
  for (const auto& p : pos) scale = std::max({scale, std::abs(p.x), std::abs(p.y), std::abs(p.z)});
  std::size_t outside = 0;
  double worst = 0.0;
  for (const auto& k : c.clusters)
    for (std::uint32_t t = k.first; t < k.first + k.count; ++t)
      for (auto v : c.triangles[t]) {
        const double d = glm::length(glm::dvec3(pos[v]) - glm::dvec3(k.center));
        worst = std::max(worst, (d - k.radius) / std::max(1e-30, double(k.radius)));
        outside += d > k.radius * (1.0 + 1e-5) + 1e-6 * scale;
      }
  CHECK(outside == 0);
  WARN("worst sphere excess " << worst << " of the radius (negative: all inside)");
}

// Normal cones, brute force: where a cluster has one (cutoff < 1), every triangle with area has
// its unit normal within the cone, dot(n, axis) >= sqrt(1 - cutoff^2) (meshoptimizer's
// definition), and from random eyes that pass the cone test every such triangle faces away.
void check_cones(std::span<const glm::vec3> pos, const clustered_triangles& c, float spread, std::size_t eyes) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-spread, spread);
  std::size_t cones = 0, outside_cone = 0, culled = 0, wrongly_culled = 0;
  for (std::size_t e = 0; e < eyes; ++e) {
    const glm::dvec3 eye(u(rng), u(rng), u(rng));
    for (const auto& k : c.clusters) {
      if (!(k.cutoff < 1.0f)) continue;
      const glm::dvec3 to_apex = glm::dvec3(k.apex) - eye;
      if (glm::dot(glm::normalize(to_apex), glm::dvec3(k.axis)) < double(k.cutoff)) continue;
      ++culled;
      for (std::uint32_t t = k.first; t < k.first + k.count; ++t) {
        const glm::dvec3 a(pos[c.triangles[t][0]]), b(pos[c.triangles[t][1]]), d(pos[c.triangles[t][2]]);
        const glm::dvec3 n = glm::cross(b - a, d - a);
        const double len = glm::length(n);
        if (len == 0.0) continue;
        // Faces away: eye on the back side of the plane. Margin 1e-6 of the eye distance for
        // float positions (edge-on triangles may land either side).
        if (glm::dot(n / len, eye - a) > 1e-6 * glm::length(eye - a)) {
          ++wrongly_culled;
          break;
        }
      }
    }
  }
  for (const auto& k : c.clusters) {
    if (!(k.cutoff < 1.0f)) continue;
    ++cones;
    const double min_dot = std::sqrt(std::max(0.0, 1.0 - double(k.cutoff) * k.cutoff));
    for (std::uint32_t t = k.first; t < k.first + k.count; ++t) {
      const glm::dvec3 a(pos[c.triangles[t][0]]), b(pos[c.triangles[t][1]]), d(pos[c.triangles[t][2]]);
      const glm::dvec3 n = glm::cross(b - a, d - a);
      if (glm::length(n) == 0.0) continue;
      // Margin 1e-3: meshoptimizer's float normals and axis.
      outside_cone += glm::dot(glm::normalize(n), glm::dvec3(k.axis)) < min_dot - 1e-3;
    }
  }
  WARN(cones << " of " << c.clusters.size() << " clusters have a cone; " << culled << " cone culls from " << eyes
             << " random eyes");
  CHECK(outside_cone == 0);
  CHECK(wrongly_culled == 0);
}

} // namespace

TEST_CASE("build_clusters: empty input gives no clusters", "[geometry]") {
  const std::vector<glm::vec3> pos{{0, 0, 0}, {1, 0, 0}};
  const auto c = build_clusters(pos, {});
  CHECK(c.clusters.empty());
  CHECK(c.triangles.empty());
  const auto none = build_clusters({}, {});
  CHECK(none.clusters.empty());
}

TEST_CASE("build_clusters: every triangle once with its winding, contiguous ranges, spheres hold their triangles, bunny",
          "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "clusters are built over the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const auto pos = centred(*bunny);
  for (auto [builder, cache] : {std::pair{cluster_builder::meshlets, true}, std::pair{cluster_builder::meshlets, false},
                                std::pair{cluster_builder::grid, false}}) {
    INFO(name_of(builder) << ", optimize_vertex_cache " << cache);
    cluster_options o;
    o.builder = builder;
    o.optimize_vertex_cache = cache;
    const auto c = build_clusters(pos, bunny->faces, o);
    // 69,451 triangles at most 512 each: at least 136 clusters.
    CHECK(c.clusters.size() >= (bunny->faces.size() + 511) / 512);
    check_clustering(pos, bunny->faces, c, o);
  }
}

TEST_CASE("build_clusters: a long list in pieces, on 1 or 3 threads the same clusters, each within one piece", "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "clusters are built over the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const auto pos = centred(*bunny);
  cluster_options o;
  o.builder = cluster_builder::meshlets; // the grid builder is one pass, never in pieces
  o.chunk_triangles = 10000; // the bunny's 69,451 triangles in 7 pieces
  o.threads = 1;
  const auto one = build_clusters(pos, bunny->faces, o);
  check_clustering(pos, bunny->faces, one, o);
  o.threads = 3;
  const auto three = build_clusters(pos, bunny->faces, o);
  CHECK(three.triangles == one.triangles);
  REQUIRE(three.clusters.size() == one.clusters.size());
  std::size_t spanning = 0, differing = 0;
  for (std::size_t i = 0; i < one.clusters.size(); ++i) {
    const auto& c = one.clusters[i];
    spanning += c.first / o.chunk_triangles != (c.first + c.count - 1) / o.chunk_triangles;
    differing += c.first != three.clusters[i].first || c.count != three.clusters[i].count || c.center != three.clusters[i].center ||
                 c.radius != three.clusters[i].radius || c.axis != three.clusters[i].axis || c.cutoff != three.clusters[i].cutoff;
  }
  CHECK(spanning == 0);
  CHECK(differing == 0);
  // Piece by piece is what one call per piece gives.
  cluster_options whole;
  whole.builder = cluster_builder::meshlets;
  const auto last = build_clusters(pos, std::span(bunny->faces).subspan(60000), whole);
  REQUIRE(last.clusters.size() <= one.clusters.size());
  const std::size_t at = one.clusters.size() - last.clusters.size();
  CHECK(one.clusters[at].first == 60000);
  CHECK(std::equal(last.triangles.begin(), last.triangles.end(), one.triangles.begin() + 60000));
}

TEST_CASE("build_clusters: smaller limits are kept (64 vertices, 126 triangles asked: 124)", "[geometry]") {
  const auto builder = GENERATE(cluster_builder::meshlets, cluster_builder::grid);
  INFO(name_of(builder));
  const auto sphere = gaea_sphere_mesh(24);
  std::vector<glm::vec3> pos;
  for (const auto& v : sphere.vertices) pos.push_back(glm::vec3(v));
  cluster_options o;
  o.builder = builder;
  o.max_vertices = 64;
  o.max_triangles = 126;
  o.cone_weight = 0.0f;
  const auto c = build_clusters(pos, sphere.faces, o);
  check_clustering(pos, sphere.faces, c, o);
  std::size_t over = 0;
  for (const auto& k : c.clusters) over += k.count > 124; // multiples of 4 (meshoptimizer's rule, kept by both)
  CHECK(over == 0);
  CHECK(c.clusters.size() >= sphere.faces.size() / 124);
}

TEST_CASE("build_clusters: normal cones hold every triangle's normal and cull only back faces", "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "normal cones are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const auto builder = GENERATE(cluster_builder::meshlets, cluster_builder::grid);
  INFO(name_of(builder));
  const auto pos = centred(*bunny);
  cluster_options o;
  o.builder = builder;
  o.cone_weight = 0.8f;
  const auto c = build_clusters(pos, bunny->faces, o);
  // Eyes within 4 half-extents of the centre (the bunny is about 0.16 across).
  check_cones(pos, c, 0.3f, 40);
  const auto sphere = gaea_sphere_mesh(16);
  std::vector<glm::vec3> sp;
  for (const auto& v : sphere.vertices) sp.push_back(glm::vec3(v));
  cluster_options small = o;
  small.max_triangles = 64;
  const auto cs = build_clusters(sp, sphere.faces, small);
  // 64 triangles of a Gaea-16 sphere span a few degrees: every cluster has a cone.
  std::size_t coneless = 0;
  for (const auto& k : cs.clusters) coneless += !(k.cutoff < 1.0f);
  CHECK(coneless == 0);
  check_cones(sp, cs, 3.0f, 200);
}

TEST_CASE("build_clusters: zero-area triangles are kept but do not widen a cone", "[geometry]") {
  // A flat 8 x 8 grid in z = 0, facing +z, plus zero-area triangles: one with a repeated
  // index, two with three collinear corners (both windings).
  std::vector<glm::vec3> pos;
  std::vector<tri> tris;
  for (int j = 0; j <= 8; ++j)
    for (int i = 0; i <= 8; ++i) pos.push_back({float(i), float(j), 0.0f});
  const auto at = [](int i, int j) { return static_cast<std::uint32_t>(j * 9 + i); };
  for (int j = 0; j < 8; ++j)
    for (int i = 0; i < 8; ++i) {
      tris.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      tris.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  const std::size_t flat = tris.size();
  tris.push_back({at(2, 2), at(2, 2), at(3, 3)});
  tris.push_back({at(0, 0), at(1, 0), at(2, 0)});
  tris.push_back({at(0, 4), at(0, 6), at(0, 5)});
  const auto builder = GENERATE(cluster_builder::meshlets, cluster_builder::grid);
  INFO(name_of(builder));
  cluster_options o;
  o.builder = builder;
  const auto c = build_clusters(pos, tris, o);
  check_clustering(pos, tris, c, o);
  REQUIRE(c.clusters.size() == 1); // 131 triangles, 81 vertices: one cluster
  CHECK(c.clusters[0].count == flat + 3);
  // The cone of a flat patch: axis +z, any cutoff below 1 (a cone exists).
  CHECK(c.clusters[0].cutoff < 1.0f);
  CHECK(c.clusters[0].axis.z > 0.999f);
  // Without the zero-area triangles the cone is the same.
  const auto plain = build_clusters(pos, std::span(tris.data(), flat), o);
  REQUIRE(plain.clusters.size() == 1);
  CHECK(plain.clusters[0].cutoff == Approx(c.clusters[0].cutoff).margin(1e-6));
}
