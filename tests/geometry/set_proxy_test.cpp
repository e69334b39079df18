#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

#include "geometry/complement_mask.hpp"
#include "geometry/set_proxy.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::geometry;

namespace {

using tri = std::array<std::uint32_t, 3>;
using pos_key = std::array<std::uint64_t, 3>; // a position by its bits

pos_key key_of(const glm::dvec3& p) {
  pos_key k;
  for (int i = 0; i < 3; ++i) std::memcpy(&k[i], &p[i], 8);
  return k;
}

/// P owner sets of compact slabs: faces by their centroid's x, in P equal counts.
std::vector<std::vector<std::uint32_t>> slabs(const triangle_mesh& m, std::uint32_t P) {
  std::vector<std::uint32_t> order(m.faces.size());
  std::iota(order.begin(), order.end(), 0u);
  const auto cx = [&](std::uint32_t f) {
    return m.vertices[m.faces[f][0]].x + m.vertices[m.faces[f][1]].x + m.vertices[m.faces[f][2]].x;
  };
  std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return cx(a) < cx(b); });
  std::vector<std::vector<std::uint32_t>> sets(P);
  for (std::size_t i = 0; i < order.size(); ++i) sets[i * P / order.size()].push_back(order[i]);
  for (auto& s : sets) std::sort(s.begin(), s.end());
  return sets;
}

/// Border edges of a triangle list as pairs of positions (by bits, smaller first): an edge one
/// triangle uses. Computed by brute force with a std::map, not the code under test's sort.
std::set<std::pair<pos_key, pos_key>> border_edges(const std::vector<glm::dvec3>& v, const std::vector<tri>& t) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
  for (const auto& f : t)
    for (int k = 0; k < 3; ++k) ++uses[{std::min(f[k], f[(k + 1) % 3]), std::max(f[k], f[(k + 1) % 3])}];
  std::set<std::pair<pos_key, pos_key>> out;
  for (const auto& [e, n] : uses)
    if (n == 1) {
      auto a = key_of(v[e.first]), b = key_of(v[e.second]);
      out.insert({std::min(a, b), std::max(a, b)});
    }
  return out;
}

std::vector<tri> faces_of(const triangle_mesh& m, const std::vector<std::uint32_t>& set) {
  std::vector<tri> out;
  for (auto f : set) out.push_back(m.faces[f]);
  return out;
}

} // namespace

TEST_CASE("set proxies: every inter-set border kept bit for bit, no new border vertex, fewer triangles, bunny",
          "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "owner-set proxies are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  // Whole sets (one stage), and pieces of at most 2,000 triangles (two stages: 5 to 18 pieces a set).
  const std::size_t piece = GENERATE(std::size_t{131072}, std::size_t{2000});
  for (std::uint32_t P : {2u, 4u, 7u}) {
    INFO("P = " << P << ", pieces of " << piece);
    const auto sets = slabs(*bunny, P);
    complement_options o; // the cluster's defaults: budget 0.1, error 0.01 of the extent
    o.piece_triangles = piece;
    const auto proxies = build_set_proxies(*bunny, sets, proxy_fraction(o.budget, P), o);
    REQUIRE(proxies.size() == P);
    for (std::uint32_t s = 0; s < P; ++s) {
      INFO("set " << s);
      const auto& p = proxies[s];
      CHECK(p.source_triangles == sets[s].size());
      CHECK(p.simplified);
      CHECK(p.triangles.size() < sets[s].size() / 2);
      CHECK(p.error <= o.error * (1 + 1e-6));
      // The proxy's border is the set's, edge for edge (positions by bits: nothing moved).
      CHECK(border_edges(bunny->vertices, p.triangles) == border_edges(bunny->vertices, faces_of(*bunny, sets[s])));
      // Every proxy vertex is one of the set's own (no position invented).
      std::set<std::uint32_t> own_vertices;
      for (auto f : sets[s]) own_vertices.insert(bunny->faces[f].begin(), bunny->faces[f].end());
      bool all_own = true;
      for (const auto& t : p.triangles)
        for (auto v : t) all_own &= own_vertices.count(v) == 1;
      CHECK(all_own);
    }
  }
}

TEST_CASE("set proxies in two stages: about the triangles of one stage, the same on any number of threads, bunny",
          "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "owner-set proxies are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const std::uint32_t P = 3;
  const auto sets = slabs(*bunny, P);
  complement_options whole, pieces;
  pieces.piece_triangles = 1500;
  const double fraction = proxy_fraction(whole.budget, P);
  const auto one_stage = build_set_proxies(*bunny, sets, fraction, whole);
  const auto on_one = build_set_proxies(*bunny, sets, fraction, pieces, 1);
  const auto on_two = build_set_proxies(*bunny, sets, fraction, pieces, 2);
  const auto on_five = build_set_proxies(*bunny, sets, fraction, pieces, 5);
  for (std::uint32_t s = 0; s < P; ++s) {
    INFO("set " << s << ": " << sets[s].size() << " faces, one stage " << one_stage[s].triangles.size() << " triangles, two "
                << on_one[s].triangles.size());
    CHECK(on_one[s].triangles == on_two[s].triangles);
    CHECK(on_one[s].triangles == on_five[s].triangles);
    CHECK(on_one[s].error == on_two[s].error);
    // Both stop at the same target; the pieces' locked borders may leave a few more.
    const auto target = static_cast<std::size_t>(std::ceil(fraction * double(sets[s].size())));
    CHECK(one_stage[s].triangles.size() <= target);
    CHECK(on_one[s].triangles.size() <= target + target / 10);
    CHECK(on_one[s].triangles.size() >= target / 2);
  }
}

TEST_CASE("set proxies: an agent's complement from proxies has the same border as the whole complement's, bunny",
          "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "owner-set proxies are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const std::uint32_t P = 4;
  const auto sets = slabs(*bunny, P);
  complement_options o;
  const auto proxies = build_set_proxies(*bunny, sets, proxy_fraction(o.budget, P), o);
  const auto holes = border_edges(bunny->vertices, bunny->faces);
  std::size_t whole_triangles = 0, proxy_triangles = 0;
  for (std::uint32_t a = 0; a < P; ++a) {
    INFO("agent " << a);
    std::vector<const set_proxy*> others;
    for (std::uint32_t s = 0; s < P; ++s)
      if (s != a) others.push_back(&proxies[s]);
    const auto from_proxies = complement_from_proxies(*bunny, others);
    std::vector<std::uint8_t> owned(bunny->faces.size(), 0);
    for (auto f : sets[a]) owned[f] = 1;
    const auto whole = build_complement_mask(*bunny, owned, o); // the reference: one surface, one border locked
    CHECK(border_edges(from_proxies.vertices, from_proxies.triangles) == border_edges(whole.vertices, whole.triangles));
    // Both are the agent's own border, the mesh's own boundary (the bunny's holes) aside.
    const auto without_holes = [&](std::set<std::pair<pos_key, pos_key>> e) {
      for (const auto& h : holes) e.erase(h);
      return e;
    };
    CHECK(without_holes(border_edges(from_proxies.vertices, from_proxies.triangles)) ==
          without_holes(border_edges(bunny->vertices, faces_of(*bunny, sets[a]))));
    CHECK(from_proxies.source_triangles == bunny->faces.size() - sets[a].size());
    whole_triangles += whole.triangles.size();
    proxy_triangles += from_proxies.triangles.size();
  }
  // The same budget in all: within 1.5x of the whole complements' triangles (the other sets'
  // borders, locked in the proxies, cost some).
  INFO("whole complements " << whole_triangles << " triangles, from proxies " << proxy_triangles);
  CHECK(proxy_triangles <= whole_triangles * 3 / 2);
}

TEST_CASE("set proxies: the same set gives the same proxy, whatever its faces' order or the threads", "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "owner-set proxies are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  const auto sets = slabs(*bunny, 3);
  complement_options o;
  const auto one = build_set_proxies(*bunny, sets, 0.05, o, 1);
  const auto two = build_set_proxies(*bunny, sets, 0.05, o, 2);
  auto shuffled = sets;
  std::mt19937 rng(7);
  for (auto& s : shuffled) std::shuffle(s.begin(), s.end(), rng);
  const auto again = build_set_proxies(*bunny, shuffled, 0.05, o, 2);
  for (std::size_t s = 0; s < sets.size(); ++s) {
    CHECK(one[s].triangles == two[s].triangles);
    // Shuffled faces reach meshoptimizer in another order: the proxy may differ, its border not.
    CHECK(border_edges(bunny->vertices, again[s].triangles) == border_edges(bunny->vertices, one[s].triangles));
    CHECK(again[s].source_triangles == one[s].source_triangles);
  }
}

TEST_CASE("set proxies: empty sets, a set within its target, the fraction per peer, bad options", "[geometry]") {
  const triangle_mesh m{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}, {{0, 1, 2}, {1, 3, 2}}};
  complement_options o;
  const auto frame = frame_of(m);
  CHECK(build_set_proxy(m, frame, std::vector<std::uint32_t>{}, 0.1, o).triangles.empty());
  const auto kept = build_set_proxy(m, frame, std::vector<std::uint32_t>{0, 1}, 1.0, o);
  CHECK_FALSE(kept.simplified);
  CHECK(kept.triangles == std::vector<tri>{{0, 1, 2}, {1, 3, 2}});
  CHECK(proxy_fraction(0.1, 1) == 0.1);
  CHECK(proxy_fraction(0.1, 5) == Approx(0.025));
  o.with = mask_simplifier::openmesh;
  CHECK_THROWS_WITH(build_set_proxy(m, frame, std::vector<std::uint32_t>{0}, 0.1, o), Catch::Contains("meshopt"));
  o.with = mask_simplifier::meshopt;
  o.error = -1;
  CHECK_THROWS_WITH(build_set_proxies(m, {{0}}, 0.1, o), Catch::Contains("mask_error"));
  o.error = 0.01;
  o.piece_triangles = 0;
  CHECK_THROWS_WITH(build_set_proxies(m, {{0}}, 0.1, o), Catch::Contains("piece_triangles"));
  std::atomic<std::size_t> calls{0};
  CHECK_THROWS_WITH(parallel_for(8, 2,
                                 [&](std::size_t i) {
                                   ++calls;
                                   if (i == 3) throw std::runtime_error("item 3");
                                 }),
                    "item 3");
}

TEST_CASE("complement_from_proxies counts the border vertices border_vertices() finds", "[geometry]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "proxies are built over the thesis's bunny");
  REQUIRE(bunny != nullptr);
  complement_options o;
  const auto sets = slabs(*bunny, 4);
  const auto proxies = build_set_proxies(*bunny, sets, proxy_fraction(o.budget, 4), o);
  const std::vector<const set_proxy*> others{&proxies[1], &proxies[2], &proxies[3]};
  const auto m = complement_from_proxies(*bunny, others);
  CHECK(m.border_vertices > 0);
  CHECK(m.border_vertices == border_vertices(m.triangles).size());
  // A closed tetrahedron and a degenerate triangle: {0, 1} twice more (no border), {1, 1} once
  // (a border at vertex 1 alone, though the triangle lists vertex 1 twice).
  triangle_mesh d;
  d.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  d.faces = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}, {0, 1, 1}};
  const auto p = build_set_proxy(d, frame_of(d), std::vector<std::uint32_t>{0, 1, 2, 3, 4}, 1.0, o);
  CHECK(border_vertices(d.faces) == std::vector<std::uint32_t>{1});
  const std::vector<const set_proxy*> just_p{&p};
  CHECK(complement_from_proxies(d, just_p).border_vertices == 1);
}
