#include <catch2/catch.hpp>

#include <algorithm>
#include <numeric>
#include <limits>
#include <random>
#include <tuple>

#include <glm/geometric.hpp>

#include "geometry/buddy_ring.hpp"
#include "geometry/choose_owner_sets.hpp"
#include "geometry/partition_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

camp_fragment frag(double x, double y, double ms, std::vector<std::uint16_t> cells) {
  camp_fragment f;
  f.centroid = {x, y, 0.0};
  f.render_ms = ms;
  f.cells = std::move(cells);
  return f;
}

std::vector<camp_fragment> random_fragments(std::mt19937_64& rng, std::size_t n, std::size_t cells) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<camp_fragment> out;
  for (std::size_t k = 0; k < n; ++k) {
    const double x = u(rng), y = u(rng);
    // Footprints follow position, as projected boxes do: a 2x2 block of a 10 x 8 grid.
    const int cx = std::min(8, int(x * 9)), cy = std::min(6, int(y * 7));
    std::vector<std::uint16_t> c;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) c.push_back(static_cast<std::uint16_t>((cy + dy) * 10 + cx + dx));
    (void)cells;
    out.push_back(frag(x, y, 0.1 + 2.0 * u(rng) * u(rng), c));
  }
  return out;
}

// Fragments of a real mesh: centroids and render time from the face count.
std::vector<camp_fragment> mesh_fragments(const triangle_mesh& m) {
  partition_options o;
  o.schema = gaea_schema::uniform(3);
  o.weeding = weeding_options{};
  const auto p = partition_mesh(m, o);
  std::vector<camp_fragment> out(p.fragments.count());
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    auto& c = out[p.fragments.fragment_of_face[f]];
    const auto& t = m.faces[f];
    c.centroid += (m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]) / 3.0;
    c.render_ms += 1e-4; // 0.1 us per face
  }
  for (std::size_t k = 0; k < out.size(); ++k) out[k].centroid /= double(p.fragments.fragment_size[k]);
  return out;
}

} // namespace

TEST_CASE("evaluate_owner_sets: loads and footprints by eq. 3.1", "[geometry]") {
  const std::vector<camp_fragment> f{frag(0, 0, 2.0, {0, 1}), frag(1, 0, 3.0, {1, 2}), frag(5, 0, 1.0, {7})};
  camp_options o;
  o.nodes = 2;
  o.grid_cells = 8;
  o.cell_ms = 0.5;
  const auto r = evaluate_owner_sets(f, {0, 0, 1}, o);
  CHECK(r.render_ms == std::vector<double>{5.0, 1.0});
  CHECK(r.footprint == std::vector<std::size_t>{3, 1}); // cells {0,1,2} and {7}: a union, not a sum
  CHECK(r.load_ms == std::vector<double>{6.5, 1.5});
  CHECK(r.max_load_ms == 6.5);
  CHECK(r.transmission_ms == 2.0);
  CHECK(r.cost_ms == 6.5);
  CHECK(r.locality_violations == 0);
  CHECK_THROWS_AS(evaluate_owner_sets(f, {0, 2, 1}, o), std::invalid_argument);
  // With masks: a node also draws the masks of the fragments it does not own.
  auto masked = f;
  masked[0].mask_ms = 0.25, masked[1].mask_ms = 0.5, masked[2].mask_ms = 1.0;
  const auto m = evaluate_owner_sets(masked, {0, 0, 1}, o);
  CHECK(m.render_ms == std::vector<double>{5.0 + 1.0, 1.0 + 0.75});
  CHECK(m.load_ms == std::vector<double>{7.5, 2.25});
  CHECK_THROWS_AS(evaluate_owner_sets({frag(0, 0, 1, {9})}, {0}, o), std::invalid_argument);
}

TEST_CASE("kmeans_owner_sets: edge cases P = 1, P > N, coincident centroids, determinism", "[geometry]") {
  camp_options o;
  o.grid_cells = 80;
  std::mt19937_64 rng(1);
  const auto f = random_fragments(rng, 200, 80);
  o.nodes = 1;
  CHECK(kmeans_owner_sets(f, o).set_of == std::vector<std::uint32_t>(200, 0));
  o.nodes = 7;
  CHECK(kmeans_owner_sets(f, o).set_of == kmeans_owner_sets(f, o).set_of);
  // P larger than the fragment count: one fragment per set, the rest idle.
  const std::vector<camp_fragment> three{frag(0, 0, 1, {0}), frag(1, 0, 1, {1}), frag(2, 0, 1, {2})};
  o.nodes = 5;
  const auto big = kmeans_owner_sets(three, o);
  CHECK(big.set_of == std::vector<std::uint32_t>{0, 1, 2}); // each alone
  CHECK(big.load_ms.size() == 5);
  // All centroids in one point: every set still gets fragments.
  std::vector<camp_fragment> same(10, frag(3, 3, 1.0, {5}));
  o.nodes = 3;
  const auto s = kmeans_owner_sets(same, o);
  std::vector<int> count(3, 0);
  for (auto k : s.set_of) ++count[k];
  CHECK(count[0] > 0);
  CHECK(count[1] > 0);
  CHECK(count[2] > 0);
  // Two far-apart groups split cleanly.
  std::vector<camp_fragment> groups;
  for (int i = 0; i < 5; ++i) groups.push_back(frag(0.01 * i, 0, 1, {0}));
  for (int i = 0; i < 5; ++i) groups.push_back(frag(100 + 0.01 * i, 0, 1, {1}));
  o.nodes = 2;
  const auto g = kmeans_owner_sets(groups, o);
  for (int i = 1; i < 5; ++i) CHECK(g.set_of[i] == g.set_of[0]);
  for (int i = 6; i < 10; ++i) CHECK(g.set_of[i] == g.set_of[5]);
  CHECK(g.set_of[0] != g.set_of[5]);
  CHECK(g.locality_violations == 0);
  CHECK(kmeans_owner_sets({}, o).set_of.empty());
}

TEST_CASE("choose_owner_sets: never worse than k-means alone on cost and maximum load", "[geometry]") {
  std::mt19937_64 rng(2026);
  std::size_t strictly_better = 0, cases = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const auto f = random_fragments(rng, 50 + trial * 7, 80);
    for (std::uint32_t p : {2u, 3u, 4u, 8u}) {
      camp_options o;
      o.nodes = p;
      o.cell_ms = 0.01 * (trial % 5);
      const auto km = kmeans_owner_sets(f, o);
      const auto camp = choose_owner_sets(f, o);
      INFO("trial " << trial << " P " << p);
      // Model costs computed from the inputs (eq. 3.1), not timings: exact to compare.
      const double camp_cost = camp.cost_ms, kmeans_cost = km.cost_ms;
      const double camp_load = camp.max_load_ms, kmeans_load = km.max_load_ms;
      REQUIRE(camp_cost <= kmeans_cost + 1e-12);
      REQUIRE(camp_load <= kmeans_load + 1e-12);
      // The figures are those of the assignment returned.
      REQUIRE(evaluate_owner_sets(f, camp.set_of, o).cost_ms == Approx(camp.cost_ms));
      strictly_better += camp.max_load_ms < km.max_load_ms - 1e-9;
      ++cases;
    }
  }
  WARN("CAMP lowered the maximum load below k-means in " << strictly_better << " of " << cases << " random cases");
  CHECK(strictly_better > cases / 2);
}

TEST_CASE("choose_owner_sets: balances the bunny's fragments and stays near the locality criterion", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "owner sets are chosen for the thesis's bunny");
  if (!bunny) return;
  const auto f = mesh_fragments(*bunny);
  for (std::uint32_t p : {2u, 4u, 8u}) {
    camp_options o;
    o.nodes = p;
    o.cell_ms = 0.0; // footprints left out: pure load balance
    const auto km = kmeans_owner_sets(f, o);
    const auto camp = choose_owner_sets(f, o);
    const double ideal = std::accumulate(camp.render_ms.begin(), camp.render_ms.end(), 0.0) / p;
    INFO("P " << p << ": k-means max " << km.max_load_ms << ", CAMP max " << camp.max_load_ms << ", ideal " << ideal
              << ", CAMP locality violations " << camp.locality_violations << " of " << f.size());
    CHECK(camp.max_load_ms < km.max_load_ms);
    CHECK(camp.max_load_ms < 1.05 * ideal);
  }
}

TEST_CASE("owner_sets_after_leave and _after_join move fewer fragments than a full re-run", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "membership changes are replayed on the bunny");
  if (!bunny) return;
  const auto f = mesh_fragments(*bunny);
  camp_options o;
  o.nodes = 4;
  o.cell_ms = 0.0;
  const auto before = choose_owner_sets(f, o);
  const auto left = owner_sets_after_leave(f, before, 1, o);
  camp_options three = o;
  three.nodes = 3;
  const auto rerun3 = choose_owner_sets(f, three);
  // Compare with the old assignment, the leaving node's fragments mapped anywhere.
  std::vector<std::uint32_t> old_without(before.set_of);
  for (auto& s : old_without) s = s == 1 ? 0 : s - (s > 1);
  const std::size_t own = before.render_ms.size() ? std::count(before.set_of.begin(), before.set_of.end(), 1u) : 0;
  const std::size_t moved_incremental = fragments_moved(old_without, left.set_of, 3);
  const std::size_t moved_rerun = fragments_moved(old_without, rerun3.set_of, 3);
  WARN("leave: incremental moved " << moved_incremental << ", full re-run " << moved_rerun << " (the node held " << own << ")");
  CHECK(moved_incremental < moved_rerun);
  CHECK(left.max_load_ms < 1.1 * rerun3.max_load_ms);

  const auto joined = owner_sets_after_join(f, before, o);
  camp_options five = o;
  five.nodes = 5;
  const auto rerun5 = choose_owner_sets(f, five);
  std::vector<std::uint32_t> old5 = before.set_of;
  const std::size_t join_inc = fragments_moved(old5, joined.set_of, 5), join_rerun = fragments_moved(old5, rerun5.set_of, 5);
  WARN("join: incremental moved " << join_inc << ", full re-run " << join_rerun);
  CHECK(join_inc < join_rerun);
  CHECK(joined.max_load_ms < before.max_load_ms);
}

TEST_CASE("expected_frame_time and the buddy ring", "[geometry]") {
  owner_sets now, before;
  now.max_load_ms = 10.0;
  before.transmission_ms = 12.0;
  CHECK(expected_frame_time(now, before) == 12.0);
  before.transmission_ms = 3.0;
  CHECK(expected_frame_time(now, before) == 10.0);
  CHECK(assign_buddies({5, 9, 2}) == std::vector<std::uint64_t>{9, 2, 5});
  CHECK(assign_buddies({7}) == std::vector<std::uint64_t>{7});
  CHECK(assign_buddies({}).empty());
}

// Algorithm 3.2 as written: every candidate of the most loaded set, sorted (distance, fragment,
// set), each tried by evaluating the whole assignment afresh. Quarter-millisecond times and
// integer coordinates keep every sum exact, so the incremental rebalance must agree move for move.
static std::vector<std::uint32_t> rebalance_by_brute_force(const std::vector<camp_fragment>& f, std::vector<std::uint32_t> set_of,
                                                    const camp_options& o, std::size_t& moves) {
  moves = 0;
  for (;;) {
    const owner_sets now = evaluate_owner_sets(f, set_of, o);
    std::uint32_t worst = 0;
    for (std::uint32_t s = 1; s < o.nodes; ++s)
      if (now.load_ms[s] > now.load_ms[worst]) worst = s;
    std::vector<std::size_t> count(o.nodes, 0);
    std::vector<glm::dvec3> sum(o.nodes, glm::dvec3(0.0));
    for (std::size_t k = 0; k < f.size(); ++k) {
      ++count[set_of[k]];
      sum[set_of[k]] += f[k].centroid;
    }
    if (count[worst] <= 1) return set_of;
    std::vector<std::tuple<double, std::size_t, std::uint32_t>> c;
    for (std::size_t k = 0; k < f.size(); ++k)
      if (set_of[k] == worst)
        for (std::uint32_t s = 0; s < o.nodes; ++s)
          if (s != worst) {
            const glm::dvec3 d = f[k].centroid - sum[s] / double(count[s]);
            c.emplace_back(count[s] ? glm::dot(d, d) : std::numeric_limits<double>::max(), k, s);
          }
    std::sort(c.begin(), c.end());
    bool moved = false;
    for (const auto& [d, k, s] : c) {
      auto next = set_of;
      next[k] = s;
      const owner_sets then = evaluate_owner_sets(f, next, o);
      if (then.cost_ms < now.cost_ms || (then.cost_ms == now.cost_ms && then.max_load_ms < now.max_load_ms)) {
        set_of = std::move(next);
        moved = true;
        ++moves;
        break;
      }
    }
    if (!moved) return set_of;
  }
}

TEST_CASE("rebalance_owner_sets: move for move what Algorithm 3.2 gives tried by brute force", "[geometry]") {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> coord(-50, 50), quarters(1, 40), side(0, 4);
  std::size_t total_moves = 0;
  for (int round = 0; round < 24; ++round) {
    const std::size_t n = 20 + 10 * (round % 6);
    std::vector<camp_fragment> f;
    for (std::size_t k = 0; k < n; ++k) {
      std::vector<std::uint16_t> cells;
      const int cx = side(rng), cy = side(rng);
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 3; ++dx) cells.push_back(static_cast<std::uint16_t>((cy + dy) * 10 + cx + dx));
      if (k % 5 == 0) cells.push_back(cells.front()); // a repeated cell counts once
      camp_fragment c = frag(coord(rng), coord(rng), 0.25 * quarters(rng), cells);
      c.mask_ms = round % 2 ? 0.25 * (k % 3) : 0.0;
      f.push_back(c);
    }
    camp_options o;
    o.nodes = 2 + round % 4;
    o.cell_ms = round % 3 == 0 ? 0.0 : 0.5 * (round % 3);
    // A lopsided start (everything in set 0 but one fragment per other set), so that many moves follow.
    std::vector<std::uint32_t> start(n, 0);
    for (std::uint32_t s = 1; s < o.nodes; ++s) start[s] = s;
    std::size_t moves = 0;
    const auto reference = rebalance_by_brute_force(f, start, o, moves);
    const owner_sets got = rebalance_owner_sets(f, start, o);
    INFO("round " << round << ": " << n << " fragments, P = " << o.nodes);
    CHECK(got.set_of == reference);
    CHECK(got.moves == moves);
    const owner_sets fresh = evaluate_owner_sets(f, got.set_of, o); // the incremental figures are the assignment's
    CHECK(got.cost_ms == fresh.cost_ms);
    CHECK(got.footprint == fresh.footprint);
    total_moves += moves;
  }
  CHECK(total_moves > 200); // the rounds exercise the loop, not just its exit
}
