#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <vector>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

#include "geometry/complement_mask.hpp"
#include "geometry/decimate_openmesh.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/partition_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::geometry;

namespace {

using tri = std::array<std::uint32_t, 3>;
// A position by its bits: equal keys are bit-identical doubles (-0.0 and 0.0 differ).
using pos_key = std::array<std::uint64_t, 3>;

pos_key key_of(const glm::dvec3& p) {
  pos_key k{};
  for (int i = 0; i < 3; ++i) std::memcpy(&k[i], &p[i], sizeof(double));
  return k;
}

// Faces whose centroid's x is below the median centroid x: one compact half of the mesh.
std::vector<std::uint8_t> owned_below_median_x(const triangle_mesh& m) {
  std::vector<double> cx(m.faces.size());
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    cx[f] = (m.vertices[m.faces[f][0]].x + m.vertices[m.faces[f][1]].x + m.vertices[m.faces[f][2]].x) / 3.0;
  std::vector<double> sorted = cx;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  std::vector<std::uint8_t> owned(m.faces.size());
  for (std::size_t f = 0; f < m.faces.size(); ++f) owned[f] = cx[f] < median ? 1 : 0;
  return owned;
}

std::vector<tri> complement_of(const triangle_mesh& m, const std::vector<std::uint8_t>& owned) {
  std::vector<tri> rest;
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    if (!owned[f]) rest.push_back(m.faces[f]);
  return rest;
}

// Independent border: undirected edges (by index) used by exactly one triangle, kept with the
// direction that triangle gives them. std::map, not the library's hash table.
std::vector<std::pair<std::uint32_t, std::uint32_t>> directed_border(const std::vector<tri>& tris) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::pair<int, std::pair<std::uint32_t, std::uint32_t>>> uses;
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) {
      const auto a = t[k], b = t[(k + 1) % 3];
      auto& u = uses[{std::min(a, b), std::max(a, b)}];
      ++u.first;
      u.second = {a, b};
    }
  std::vector<std::pair<std::uint32_t, std::uint32_t>> out;
  for (const auto& [e, u] : uses)
    if (u.first == 1) out.push_back(u.second);
  return out;
}

// Edges of the mask by position: directed, and undirected with their use counts.
struct mask_edges {
  std::set<std::pair<pos_key, pos_key>> directed;
  std::map<std::pair<pos_key, pos_key>, int> undirected;
};
mask_edges edges_of(const complement_mask& m) {
  mask_edges e;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const pos_key a = key_of(m.vertices[t[k]]), b = key_of(m.vertices[t[(k + 1) % 3]]);
      e.directed.insert({a, b});
      ++e.undirected[{std::min(a, b), std::max(a, b)}];
    }
  return e;
}

// Squared distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5).
double distance2_to_triangle(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  const glm::dvec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  auto d2of = [&](const glm::dvec3& q) { return glm::dot(p - q, p - q); };
  if (d1 <= 0 && d2 <= 0) return d2of(a);
  const glm::dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return d2of(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return d2of(a + ab * (d1 / (d1 - d3)));
  const glm::dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return d2of(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return d2of(a + ac * (d2 / (d2 - d6)));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return d2of(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))));
  const double denom = 1.0 / (va + vb + vc);
  return d2of(a + ab * (vb * denom) + ac * (vc * denom));
}

double extent_of(const triangle_mesh& m) {
  glm::dvec3 lo(std::numeric_limits<double>::max()), hi(std::numeric_limits<double>::lowest());
  for (const auto& v : m.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  return std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
}

// (a), (b), (d), (e), the report fields, and no hole opened by the simplification.
void check_mask_invariants(const triangle_mesh& mesh, const std::vector<std::uint8_t>& owned, const complement_mask& m) {
  const auto rest = complement_of(mesh, owned);
  // (e) every index in range.
  for (const auto& t : m.triangles)
    for (auto v : t) REQUIRE(v < m.vertices.size());
  // (d) no invented positions: every mask vertex is bit-identical to one of the mesh's.
  std::set<pos_key> mesh_positions;
  for (const auto& v : mesh.vertices) mesh_positions.insert(key_of(v));
  std::size_t invented = 0;
  for (const auto& v : m.vertices) invented += !mesh_positions.count(key_of(v));
  CHECK(invented == 0);
  // Every mask vertex is used by some triangle (compacted).
  std::vector<char> used(m.vertices.size(), 0);
  for (const auto& t : m.triangles)
    for (auto v : t) used[v] = 1;
  CHECK(std::count(used.begin(), used.end(), 0) == 0);
  // No degenerate (repeated-index) triangle.
  std::size_t repeated = 0;
  for (const auto& t : m.triangles) repeated += t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
  CHECK(repeated == 0);

  const auto border = directed_border(rest);
  std::set<std::uint32_t> border_v;
  for (const auto& [a, b] : border) border_v.insert({a, b});
  CHECK(m.source_triangles == rest.size());
  CHECK(m.border_vertices == border_v.size());
  CHECK(border_vertices(rest) == std::vector<std::uint32_t>(border_v.begin(), border_v.end()));
  // (a) every border vertex is in the mask with its exact position.
  std::set<pos_key> mask_positions;
  for (const auto& v : m.vertices) mask_positions.insert(key_of(v));
  std::size_t lost_vertices = 0;
  for (auto v : border_v) lost_vertices += !mask_positions.count(key_of(mesh.vertices[v]));
  CHECK(lost_vertices == 0);
  // (b) every border edge of the complement is an edge of the mask, with the same direction.
  const auto e = edges_of(m);
  std::size_t lost_edges = 0, flipped_edges = 0;
  std::set<std::pair<pos_key, pos_key>> border_undirected;
  for (const auto& [a, b] : border) {
    const pos_key pa = key_of(mesh.vertices[a]), pb = key_of(mesh.vertices[b]);
    border_undirected.insert({std::min(pa, pb), std::max(pa, pb)});
    if (!e.directed.count({pa, pb})) {
      ++lost_edges;
      flipped_edges += e.directed.count({pb, pa});
    }
  }
  CHECK(lost_edges == 0);
  CHECK(flipped_edges == 0);
  // No new border: the simplified surface opens no hole (each mask edge used once is a border
  // edge of the complement).
  std::size_t new_border = 0;
  for (const auto& [k, n] : e.undirected) new_border += n == 1 && !border_undirected.count(k);
  CHECK(new_border == 0);
}

} // namespace

TEST_CASE("check_complement_options: bad budgets and errors name the field", "[geometry]") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (double b : {0.0, -1.0, -0.0, nan, inf}) {
    INFO("budget " << b);
    complement_options o;
    o.budget = b;
    CHECK_THROWS_AS(check_complement_options(o), std::invalid_argument);
    CHECK_THROWS_WITH(check_complement_options(o), Catch::Contains("mask_budget"));
  }
  for (double e : {-0.1, -1e-300, nan, inf}) {
    INFO("error " << e);
    complement_options o;
    o.error = e;
    CHECK_THROWS_AS(check_complement_options(o), std::invalid_argument);
    CHECK_THROWS_WITH(check_complement_options(o), Catch::Contains("mask_error"));
  }
  // The edges of the valid ranges pass.
  for (auto [b, e] : {std::pair{1e-9, 0.0}, {0.1, 0.01}, {5.0, 1.0}}) {
    complement_options o;
    o.budget = b;
    o.error = e;
    CHECK_NOTHROW(check_complement_options(o));
  }
  // build_complement_mask checks them too, before anything else.
  const auto sphere = gaea_sphere_mesh(2);
  const std::vector<std::uint8_t> owned(sphere.faces.size(), 0);
  complement_options bad;
  bad.budget = 0.0;
  CHECK_THROWS_WITH(build_complement_mask(sphere, owned, bad), Catch::Contains("mask_budget"));
  bad.budget = 0.1;
  bad.error = -0.1;
  CHECK_THROWS_WITH(build_complement_mask(sphere, owned, bad), Catch::Contains("mask_error"));
}

TEST_CASE("build_complement_mask: owner flags must match the faces", "[geometry]") {
  const auto sphere = gaea_sphere_mesh(2);
  for (std::size_t n : {std::size_t{0}, sphere.faces.size() - 1, sphere.faces.size() + 1}) {
    INFO(n << " flags for " << sphere.faces.size() << " faces");
    const std::vector<std::uint8_t> owned(n, 0);
    CHECK_THROWS_AS(build_complement_mask(sphere, owned, {}), std::invalid_argument);
  }
}

TEST_CASE("build_complement_mask: all owned gives an empty mask", "[geometry]") {
  const auto sphere = gaea_sphere_mesh(4);
  const std::vector<std::uint8_t> owned(sphere.faces.size(), 1);
  for (auto with : {mask_simplifier::meshopt, mask_simplifier::openmesh}) {
    complement_options o;
    o.with = with;
    const auto m = build_complement_mask(sphere, owned, o);
    CHECK(m.triangles.empty());
    CHECK(m.vertices.empty());
    CHECK(m.source_triangles == 0);
    CHECK(m.border_vertices == 0);
    CHECK_FALSE(m.simplified);
  }
}

TEST_CASE("build_complement_mask: a complement within the budget is kept exactly", "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "complement masks are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  // Own all but 7 scattered faces: the target (ceil(0.1 * 69,444)) is far above 7.
  std::vector<std::uint8_t> owned(bunny->faces.size(), 1);
  for (std::size_t f : {0u, 1u, 2u, 1000u, 20000u, 50000u, 69450u}) owned[f] = 0;
  const auto rest = complement_of(*bunny, owned);
  REQUIRE(rest.size() == 7);
  for (auto with : {mask_simplifier::meshopt, mask_simplifier::openmesh}) {
    INFO(name_of(with));
    complement_options o;
    o.with = with;
    const auto m = build_complement_mask(*bunny, owned, o);
    CHECK_FALSE(m.simplified);
    CHECK(m.error == 0.0);
    REQUIRE(m.triangles.size() == rest.size());
    // The same triangles, in face order, corner by corner, bit-identical positions.
    for (std::size_t t = 0; t < rest.size(); ++t)
      for (int k = 0; k < 3; ++k) CHECK(key_of(m.vertices[m.triangles[t][k]]) == key_of(bunny->vertices[rest[t][k]]));
    check_mask_invariants(*bunny, owned, m);
  }
}

TEST_CASE("build_complement_mask: a complement that is all border cannot be simplified", "[geometry]") {
  const auto* two = testing::need_mesh("two_triangles.off", "a complement of nothing but border");
  REQUIRE(two != nullptr);
  REQUIRE(two->faces.size() == 2);
  // Nothing owned: the target is 0 triangles, but every vertex lies on the border (locked).
  const std::vector<std::uint8_t> owned(2, 0);
  for (auto with : {mask_simplifier::meshopt, mask_simplifier::openmesh}) {
    INFO(name_of(with));
    complement_options o;
    o.with = with;
    o.error = 1.0;
    const auto m = build_complement_mask(*two, owned, o);
    CHECK_FALSE(m.simplified);
    REQUIRE(m.triangles.size() == 2);
    for (std::size_t t = 0; t < 2; ++t)
      for (int k = 0; k < 3; ++k) CHECK(key_of(m.vertices[m.triangles[t][k]]) == key_of(two->vertices[two->faces[t][k]]));
    CHECK(m.border_vertices == 4);
  }
}

TEST_CASE("border_vertices: the ends of edges one triangle uses, sorted and unique", "[geometry]") {
  // A closed tetrahedron has no border; without its fourth face, the three vertices of the
  // missing face are the border; a closed fan's centre is interior.
  const std::vector<tri> tetra{{0, 1, 2}, {0, 3, 1}, {1, 3, 2}, {0, 2, 3}};
  CHECK(border_vertices(tetra).empty());
  const std::vector<tri> open_tetra{{0, 1, 2}, {0, 3, 1}, {1, 3, 2}};
  CHECK(border_vertices(open_tetra) == std::vector<std::uint32_t>{0, 2, 3});
  const std::vector<tri> fan{{9, 1, 2}, {9, 2, 3}, {9, 3, 4}, {9, 4, 1}}; // closed fan: 9 interior
  CHECK(border_vertices(fan) == std::vector<std::uint32_t>{1, 2, 3, 4});
  CHECK(border_vertices({}).empty());
  // Large indices: the 64-bit edge key must not mix them up.
  const std::vector<tri> big{{4000000000u, 7, 4000000001u}};
  CHECK(border_vertices(big) == std::vector<std::uint32_t>{7, 4000000000u, 4000000001u});
}

namespace {

// The bunny, owner set = faces with centroid x below the median (a compact half). For each
// (budget, error): invariants (a), (b), (d), (e); (c) fewer triangles and the budget reached
// unless the border forces more; the mask stays within the error bound of the surface it replaces.
void check_bunny_masks(mask_simplifier with) {
  const auto* bunny = testing::need_mesh("bunny.ply", "complement masks are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const auto owned = owned_below_median_x(*bunny);
  const std::size_t own = static_cast<std::size_t>(std::count(owned.begin(), owned.end(), 1));
  const auto rest = complement_of(*bunny, owned);
  REQUIRE(own > 30000);
  REQUIRE(rest.size() > 30000);
  const double extent = extent_of(*bunny);
  std::map<pos_key, glm::dvec3> normal_at; // area-weighted vertex normals, by position
  for (const auto& f : bunny->faces) {
    const glm::dvec3 n = glm::cross(bunny->vertices[f[1]] - bunny->vertices[f[0]], bunny->vertices[f[2]] - bunny->vertices[f[0]]);
    for (auto v : f) normal_at[key_of(bunny->vertices[v])] += n;
  }
  // budget 0.1: the budget limits; error 1: nothing but the budget; budget 0.001: the border
  // forces more than the target; budget 0.001 with error 0.002: the error bound limits.
  for (auto [budget, error] : {std::pair{0.1, 0.01}, {0.1, 1.0}, {0.001, 1.0}, {0.001, 0.002}}) {
    INFO(name_of(with) << ", budget " << budget << ", error " << error);
    complement_options o;
    o.budget = budget;
    o.error = error;
    o.with = with;
    const auto m = build_complement_mask(*bunny, owned, o);
    const std::size_t target = static_cast<std::size_t>(std::ceil(o.budget * double(own)));
    // One-sided distance, every 97th complement face's first corner to the nearest mask triangle.
    double worst = 0.0;
    for (std::size_t t = 0; t < rest.size(); t += 97) {
      const glm::dvec3 p = bunny->vertices[rest[t][0]];
      double best = std::numeric_limits<double>::max();
      for (const auto& mt : m.triangles)
        best = std::min(best, distance2_to_triangle(p, m.vertices[mt[0]], m.vertices[mt[1]], m.vertices[mt[2]]));
      worst = std::max(worst, std::sqrt(best));
    }
    // Orientation, measured only (no contract): mask triangles whose normal opposes the mesh's
    // area-weighted normals at their corners.
    std::size_t flipped = 0;
    for (const auto& t : m.triangles) {
      const glm::dvec3 n = glm::cross(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]);
      glm::dvec3 s(0.0);
      for (auto v : t) s += normal_at.at(key_of(m.vertices[v]));
      flipped += glm::dot(n, s) < 0.0;
    }
    WARN(name_of(with) << " budget " << budget << " error " << error << ": " << rest.size() << " -> " << m.triangles.size()
                         << " triangles (target " << target << "), " << m.border_vertices << " border vertices, "
                         << m.vertices.size() << " vertices, error reported " << m.error << ", worst sampled distance "
                         << worst / extent << " of the extent, " << flipped << " facing against the surface");
    check_mask_invariants(*bunny, owned, m);
    // (c)
    CHECK(m.simplified);
    CHECK(m.triangles.size() < rest.size());
    if (error >= 1.0) {
      // Budget-limited: the target, or what a surface with all n border vertices locked needs
      // (about n triangles: n - 2 for a disc, plus 2 per further border loop). Margin 10% of n:
      // measured meshopt 434 triangles for n = 424 at budget 0.001; 3,472 for a target of 3,473.
      CHECK(m.triangles.size() <= std::max(target, m.border_vertices + m.border_vertices / 10));
    }
    CHECK(m.error <= error * (1.0 + 1e-6));
    if (error < 1.0 && with == mask_simplifier::meshopt) {
      // Within the error bound: margin 2x since quadric error is no strict distance bound
      // (measured meshopt: 1.36x the bound in the error-limited run, 0.26x at budget 0.1).
      // OpenMesh's quadrics are area-weighted, so its bound is no distance (measured 9.3x the
      // bound at budget 0.001, error 0.002): complement_mask.hpp says so, and only meshopt is held to it.
      CHECK(worst <= 2.0 * error * extent);
    }
  }
}

} // namespace

TEST_CASE("build_complement_mask: meshopt keeps the border exactly, reaches the budget, invents nothing, bunny",
          "[geometry]") {
  check_bunny_masks(mask_simplifier::meshopt);
}

TEST_CASE("build_complement_mask: openmesh keeps the border exactly, reaches the budget, invents nothing, bunny",
          "[geometry]") {
  check_bunny_masks(mask_simplifier::openmesh);
}

TEST_CASE("build_complement_mask: the mask does not depend on the mesh's scale", "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "complement masks are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  // Scaling by a power of two is exact in floating point: every comparison a scale-free
  // simplifier makes comes out the same, so the masks must match triangle for triangle. The
  // error bound is a fraction of the extent, so it scales with the mesh.
  triangle_mesh big = *bunny;
  for (auto& v : big.vertices) v *= 1024.0;
  const auto owned = owned_below_median_x(*bunny);
  for (auto with : {mask_simplifier::meshopt, mask_simplifier::openmesh})
    for (auto [budget, error] : {std::pair{0.001, 0.002}}) {
      INFO(name_of(with) << ", budget " << budget << ", error " << error);
      complement_options o;
      o.budget = budget;
      o.error = error;
      o.with = with;
      const auto a = build_complement_mask(*bunny, owned, o);
      const auto b = build_complement_mask(big, owned, o);
      WARN(name_of(with) << " error " << error << ": " << a.triangles.size() << " triangles at scale 1, "
                           << b.triangles.size() << " at scale 1024");
      CHECK(a.triangles.size() == b.triangles.size());
      CHECK(a.vertices.size() == b.vertices.size());
      if (a.triangles.size() != b.triangles.size() || a.vertices.size() != b.vertices.size()) continue;
      std::size_t differ = 0, moved = 0;
      for (std::size_t t = 0; t < a.triangles.size(); ++t) differ += a.triangles[t] != b.triangles[t];
      for (std::size_t v = 0; v < a.vertices.size(); ++v) moved += a.vertices[v] * 1024.0 != b.vertices[v];
      CHECK(differ == 0);
      CHECK(moved == 0);
    }
}

TEST_CASE("decimate_openmesh: triangles index the given vertices, border vertices kept", "[geometry]") {
  // Half a Gaea-16 sphere (z > 0): an open cap whose rim is locked.
  const auto sphere = gaea_sphere_mesh(16);
  std::vector<tri> cap;
  for (const auto& f : sphere.faces)
    if (sphere.vertices[f[0]].z + sphere.vertices[f[1]].z + sphere.vertices[f[2]].z > 0.0) cap.push_back(f);
  REQUIRE(cap.size() > 1000);
  std::set<std::uint32_t> in_cap;
  for (const auto& t : cap) in_cap.insert(t.begin(), t.end());
  const auto rim = border_vertices(cap);
  REQUIRE(rim.size() > 50);
  const auto d = decimate_openmesh(sphere.vertices, cap, 200, 1.0, glm::dvec3(0.0), 2.0);
  WARN("decimate_openmesh: " << cap.size() << " -> " << d.triangles.size() << " triangles, rim " << rim.size());
  CHECK(d.triangles.size() < cap.size());
  std::set<std::uint32_t> used;
  std::size_t foreign = 0;
  for (const auto& t : d.triangles)
    for (auto v : t) {
      used.insert(v);
      foreign += !in_cap.count(v);
    }
  CHECK(foreign == 0);
  std::size_t lost = 0;
  for (auto v : rim) lost += !used.count(v);
  CHECK(lost == 0);
  // The rim stays the border of the result, edge for edge.
  const auto rim_edges = directed_border(cap);
  const auto out_edges = directed_border(d.triangles);
  const std::set<std::pair<std::uint32_t, std::uint32_t>> out_set(out_edges.begin(), out_edges.end());
  std::size_t rim_lost = 0;
  for (const auto& e : rim_edges) rim_lost += !out_set.count(e);
  CHECK(out_edges.size() == rim_edges.size());
  CHECK(rim_lost == 0);
  // No triangle turned inside out: on the unit sphere the surface normal at a point is the point,
  // so an outward triangle has normal . (a + b + c) >= 0. With back-face culling a flipped mask
  // triangle would be culled and hide nothing.
  std::size_t flipped = 0;
  for (const auto& t : d.triangles) {
    const auto& a = sphere.vertices[t[0]];
    const auto& b = sphere.vertices[t[1]];
    const auto& c = sphere.vertices[t[2]];
    flipped += glm::dot(glm::cross(b - a, c - a), a + b + c) < -1e-9; // rim-only triangles: 0 (plane through the centre)
  }
  CHECK(flipped == 0);
}

TEST_CASE("build_complement_mask: a scattered owner set (Gaea-3 fragments k % 4 == 0) keeps its whole border, bunny",
          "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "complement masks are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  partition_options po;
  po.schema = gaea_schema::uniform(3);
  const auto p = partition_mesh(*bunny, po);
  std::vector<std::uint8_t> owned(bunny->faces.size());
  for (std::size_t f = 0; f < owned.size(); ++f) owned[f] = p.fragments.fragment_of_face[f] % 4 == 0 ? 1 : 0;
  const auto own = static_cast<std::size_t>(std::count(owned.begin(), owned.end(), 1));
  REQUIRE(own > 5000);
  REQUIRE(own < bunny->faces.size() - 5000);
  for (auto with : {mask_simplifier::meshopt, mask_simplifier::openmesh}) {
    INFO(name_of(with));
    complement_options o;
    o.with = with;
    const auto m = build_complement_mask(*bunny, owned, o);
    WARN(name_of(with) << ", scattered owners: " << m.source_triangles << " -> " << m.triangles.size() << " triangles (target "
                         << std::ceil(o.budget * double(own)) << "), " << m.border_vertices << " border vertices");
    check_mask_invariants(*bunny, owned, m);
    CHECK(m.simplified);
    CHECK(m.triangles.size() < m.source_triangles);
  }
}

TEST_CASE("build_complement_mask: the dragon's masks reach their budget with the default options (4 x slices)", "[geometry]") {
  // The dragon has near-coincident vertices; snapped onto one position they became locked seams
  // for meshoptimizer and kept the masks at 2.5-6x their budget. Measured now: within 4
  // triangles of the budget on every slice.
  const auto* dragon = testing::need_mesh("dragon.ply", "mask budgets are checked on the thesis's large model");
  if (!dragon) return;
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const auto& v : dragon->vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  for (int agent = 0; agent < 4; ++agent) {
    std::vector<std::uint8_t> owned(dragon->faces.size(), 0);
    for (std::size_t f = 0; f < owned.size(); ++f) {
      const auto& t = dragon->faces[f];
      const double x = (dragon->vertices[t[0]].x + dragon->vertices[t[1]].x + dragon->vertices[t[2]].x) / 3.0;
      owned[f] = std::min(3, static_cast<int>((x - lo.x) / (hi.x - lo.x) * 4.0)) == agent;
    }
    const std::size_t own = static_cast<std::size_t>(std::count(owned.begin(), owned.end(), 1));
    const complement_options o;
    const auto m = build_complement_mask(*dragon, owned, o);
    const std::size_t target = static_cast<std::size_t>(std::ceil(o.budget * double(own)));
    INFO("slice " << agent << ": " << m.triangles.size() << " triangles, budget " << target << ", error " << m.error);
    CHECK(m.triangles.size() <= target + target / 100);
    CHECK(m.error < o.error); // the budget stopped it, not the error bound
  }
}
