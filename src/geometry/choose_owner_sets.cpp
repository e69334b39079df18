#include "geometry/choose_owner_sets.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>

#include <glm/geometric.hpp>

namespace ecove::geometry {
namespace {

double dist2(const glm::dvec3& a, const glm::dvec3& b) { return glm::dot(a - b, a - b); }

// Incremental state of a partition: per-set render time, per-set per-cell coverage counts.
class partition_state {
public:
  partition_state(const std::vector<camp_fragment>& f, std::vector<std::uint32_t> set_of, const camp_options& o)
      : f_(f), o_(o), set_of_(std::move(set_of)), rt_(o.nodes, 0.0), fps_(o.nodes, 0),
        cover_(static_cast<std::size_t>(o.nodes) * o.grid_cells, 0), sum_(o.nodes, glm::dvec3(0.0)), count_(o.nodes, 0) {
    // A footprint is a set of cells: each counted once however often a fragment lists it.
    cells_.reserve(f_.size());
    for (const auto& x : f_) {
      auto c = x.cells;
      std::sort(c.begin(), c.end());
      c.erase(std::unique(c.begin(), c.end()), c.end());
      cells_.push_back(std::move(c));
    }
    for (std::size_t k = 0; k < f_.size(); ++k) {
      add(k, set_of_[k]);
      mask_total_ += f_[k].mask_ms;
    }
  }

  void move(std::size_t k, std::uint32_t to) {
    remove(k, set_of_[k]);
    add(k, to);
    set_of_[k] = to;
  }
  double render(std::uint32_t s) const { return rt_[s] + (mask_total_ - mask_[s]); }

  /// Set s's load were fragment k (not in s) added to it with s's footprint `fps` cells. The
  /// same operations as move() then load(), so the same value to the last bit; with fps_[s] it
  /// bounds that load from below (a footprint only grows).
  double load_with(std::uint32_t s, std::size_t k, std::size_t fps) const {
    return (rt_[s] + f_[k].render_ms) + (mask_total_ - (mask_[s] + f_[k].mask_ms)) + o_.cell_ms * static_cast<double>(fps);
  }

  /// (cost, maximum load) after moving fragment k to set `to`, state unchanged: equal to
  /// move(k, to) then cost() and max_load(), without the rounding an undo would leave.
  std::pair<double, double> peek(std::size_t k, std::uint32_t to) const {
    const std::uint32_t from = set_of_[k];
    std::size_t fps_from = fps_[from], fps_to = fps_[to];
    for (auto c : cells_[k]) {
      fps_from -= cover_[from * o_.grid_cells + c] == 1;
      fps_to += cover_[to * o_.grid_cells + c] == 0;
    }
    double max_load = 0.0;
    std::size_t total = 0;
    for (std::uint32_t s = 0; s < o_.nodes; ++s) {
      double l;
      if (s == from) {
        l = (rt_[s] - f_[k].render_ms) + (mask_total_ - (mask_[s] - f_[k].mask_ms)) + o_.cell_ms * static_cast<double>(fps_from);
        total += fps_from;
      } else if (s == to) {
        l = load_with(s, k, fps_to);
        total += fps_to;
      } else {
        l = load(s);
        total += fps_[s];
      }
      max_load = std::max(max_load, l);
    }
    return {std::max(max_load, o_.cell_ms * static_cast<double>(total)), max_load};
  }
  std::size_t footprint(std::uint32_t s) const { return fps_[s]; }
  double load(std::uint32_t s) const { return render(s) + o_.cell_ms * static_cast<double>(fps_[s]); }
  double max_load() const {
    double m = 0.0;
    for (std::uint32_t s = 0; s < o_.nodes; ++s) m = std::max(m, load(s));
    return m;
  }
  double transmission() const {
    return o_.cell_ms * static_cast<double>(std::accumulate(fps_.begin(), fps_.end(), std::size_t{0}));
  }
  double cost() const { return std::max(max_load(), transmission()); }
  glm::dvec3 centre(std::uint32_t s) const { return count_[s] ? sum_[s] / double(count_[s]) : glm::dvec3(0.0); }
  std::size_t count(std::uint32_t s) const { return count_[s]; }
  const std::vector<std::uint32_t>& set_of() const { return set_of_; }

  owner_sets result(std::size_t moves) const {
    owner_sets r;
    r.set_of = set_of_;
    for (std::uint32_t s = 0; s < o_.nodes; ++s) r.render_ms.push_back(render(s));
    r.footprint = fps_;
    for (std::uint32_t s = 0; s < o_.nodes; ++s) r.load_ms.push_back(load(s));
    r.max_load_ms = max_load();
    r.transmission_ms = transmission();
    r.cost_ms = std::max(r.max_load_ms, r.transmission_ms);
    r.moves = moves;
    for (std::size_t k = 0; k < f_.size(); ++k) {
      const double own = dist2(f_[k].centroid, centre(set_of_[k]));
      for (std::uint32_t s = 0; s < o_.nodes; ++s)
        if (s != set_of_[k] && count_[s] && dist2(f_[k].centroid, centre(s)) < own) {
          ++r.locality_violations;
          break;
        }
    }
    return r;
  }

private:
  void add(std::size_t k, std::uint32_t s) {
    rt_[s] += f_[k].render_ms;
    mask_[s] += f_[k].mask_ms;
    sum_[s] += f_[k].centroid;
    ++count_[s];
    for (auto c : cells_[k])
      if (cover_[s * o_.grid_cells + c]++ == 0) ++fps_[s];
  }
  void remove(std::size_t k, std::uint32_t s) {
    rt_[s] -= f_[k].render_ms;
    mask_[s] -= f_[k].mask_ms;
    sum_[s] -= f_[k].centroid;
    --count_[s];
    for (auto c : cells_[k])
      if (--cover_[s * o_.grid_cells + c] == 0) --fps_[s];
  }

  const std::vector<camp_fragment>& f_;
  const camp_options& o_;
  std::vector<std::uint32_t> set_of_;
  std::vector<double> rt_;
  std::vector<double> mask_ = std::vector<double>(o_.nodes, 0.0); // mask time of the set's own fragments
  double mask_total_ = 0.0;
  std::vector<std::size_t> fps_;
  std::vector<std::uint32_t> cover_;
  std::vector<std::vector<std::uint16_t>> cells_; ///< each fragment's footprint, ascending, no repeats
  std::vector<glm::dvec3> sum_;
  std::vector<std::size_t> count_;
};

void check(const std::vector<camp_fragment>& fragments, const camp_options& o) {
  if (o.nodes < 1) throw std::invalid_argument("CAMP: at least one node");
  if (o.grid_cells < 1 || o.grid_cells > 65536) throw std::invalid_argument("CAMP: grid cells must be 1..65536");
  for (const auto& f : fragments)
    for (auto c : f.cells)
      if (c >= o.grid_cells) throw std::invalid_argument("CAMP: footprint cell beyond the grid");
}

std::uint32_t nearest(const glm::dvec3& p, const std::vector<glm::dvec3>& centres) {
  std::uint32_t best = 0;
  double d = std::numeric_limits<double>::infinity();
  for (std::uint32_t s = 0; s < centres.size(); ++s)
    if (const double e = dist2(p, centres[s]); e < d) { // strict: ties to the lower set
      d = e;
      best = s;
    }
  return best;
}

} // namespace

owner_sets evaluate_owner_sets(const std::vector<camp_fragment>& fragments, std::vector<std::uint32_t> set_of,
                               const camp_options& options) {
  check(fragments, options);
  if (set_of.size() != fragments.size()) throw std::invalid_argument("CAMP: one set per fragment");
  for (auto s : set_of)
    if (s >= options.nodes) throw std::invalid_argument("CAMP: set beyond the node count");
  return partition_state(fragments, std::move(set_of), options).result(0);
}

owner_sets kmeans_owner_sets(const std::vector<camp_fragment>& fragments, const camp_options& options) {
  check(fragments, options);
  const std::size_t n = fragments.size();
  const std::uint32_t p = options.nodes;
  std::vector<std::uint32_t> set_of(n, 0);
  if (n == 0 || p == 1) return partition_state(fragments, set_of, options).result(0);
  // Seeds: the fragment with the most render time (lowest index on ties), then farthest-point.
  std::vector<glm::dvec3> centres;
  std::vector<char> chosen(n, 0);
  std::size_t first = 0;
  for (std::size_t k = 1; k < n; ++k)
    if (fragments[k].render_ms > fragments[first].render_ms) first = k;
  centres.push_back(fragments[first].centroid);
  chosen[first] = 1;
  std::vector<double> d(n);
  for (std::size_t k = 0; k < n; ++k) d[k] = dist2(fragments[k].centroid, centres[0]);
  while (centres.size() < std::min<std::size_t>(p, n)) {
    std::size_t far = n;
    for (std::size_t k = 0; k < n; ++k)
      if (!chosen[k] && (far == n || d[k] > d[far])) far = k; // coincident centroids: by index
    chosen[far] = 1;
    centres.push_back(fragments[far].centroid);
    for (std::size_t k = 0; k < n; ++k) d[k] = std::min(d[k], dist2(fragments[k].centroid, centres.back()));
  }
  if (n <= p) { // each fragment alone; sets n..P-1 stay empty
    for (std::size_t k = 0; k < n; ++k) set_of[k] = static_cast<std::uint32_t>(k);
    return partition_state(fragments, set_of, options).result(0);
  }
  for (std::size_t it = 0; it < options.max_kmeans_iterations; ++it) {
    bool changed = false;
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t s = nearest(fragments[k].centroid, centres);
      changed |= s != set_of[k] || it == 0;
      set_of[k] = s;
    }
    std::vector<glm::dvec3> sum(p, glm::dvec3(0.0));
    std::vector<std::size_t> count(p, 0);
    for (std::size_t k = 0; k < n; ++k) {
      sum[set_of[k]] += fragments[k].centroid;
      ++count[set_of[k]];
    }
    for (std::uint32_t s = 0; s < p; ++s) {
      if (count[s]) {
        centres[s] = sum[s] / double(count[s]);
        continue;
      }
      // Empty cluster: take the fragment farthest from its centre in the largest cluster.
      std::uint32_t big = 0;
      for (std::uint32_t t = 1; t < p; ++t)
        if (count[t] > count[big]) big = t;
      std::size_t far = n;
      for (std::size_t k = 0; k < n; ++k)
        if (set_of[k] == big && (far == n || dist2(fragments[k].centroid, centres[big]) > dist2(fragments[far].centroid, centres[big])))
          far = k;
      set_of[far] = s;
      --count[big];
      count[s] = 1;
      centres[s] = fragments[far].centroid;
      changed = true;
    }
    if (!changed) break;
  }
  // Coincident centroids can leave clusters that share a centre and so get no fragment from
  // `nearest`; give each empty set one fragment of the largest set, by index.
  std::vector<std::size_t> count(p, 0);
  for (auto s : set_of) ++count[s];
  for (std::uint32_t s = 0; s < p; ++s)
    if (!count[s]) {
      std::uint32_t big = 0;
      for (std::uint32_t t = 1; t < p; ++t)
        if (count[t] > count[big]) big = t;
      for (std::size_t k = n; k-- > 0;)
        if (set_of[k] == big) {
          set_of[k] = s;
          --count[big];
          ++count[s];
          break;
        }
    }
  return partition_state(fragments, set_of, options).result(0);
}

owner_sets rebalance_owner_sets(const std::vector<camp_fragment>& fragments, std::vector<std::uint32_t> set_of,
                                const camp_options& options) {
  check(fragments, options);
  partition_state state(fragments, std::move(set_of), options);
  std::size_t moves = 0;
  // Centroids in one array: the scan below reads nothing else of a fragment.
  std::vector<glm::dvec3> centroid(fragments.size());
  for (std::size_t k = 0; k < fragments.size(); ++k) centroid[k] = fragments[k].centroid;
  struct candidate {
    double d;
    std::size_t k;
    std::uint32_t to;
  };
  // Nearest first, then by fragment, then by set: a strict total order, so a heap pops the
  // candidates in the one order a full sort would give.
  const auto later = [](const candidate& a, const candidate& b) {
    return a.d != b.d ? a.d > b.d : a.k != b.k ? a.k > b.k : a.to > b.to;
  };
  std::vector<candidate> candidates;
  // Each set's fragments, ascending: the scans visit the most loaded set's only, in k order.
  std::vector<std::vector<std::uint32_t>> members(options.nodes);
  for (std::uint32_t k = 0; k < fragments.size(); ++k) members[state.set_of()[k]].push_back(k);
  while (moves < options.max_moves) {
    // A move must lower (cost, maximum load) lexicographically: while the load term sets the
    // cost that is Algorithm 3.2's rule; once the transmission term sets it, the maximum load
    // still falls as long as the cost does not rise.
    const double cost = state.cost(), load = state.max_load();
    std::uint32_t worst = 0;
    for (std::uint32_t s = 1; s < options.nodes; ++s)
      if (state.load(s) > state.load(worst)) worst = s;
    if (state.count(worst) <= 1) break; // its last fragment stays
    // Candidates: fragments of the most loaded set, towards every other set, nearest first.
    // One whose target's load would reach the cost even with no new footprint cell cannot be
    // taken (the new maximum load would be at least the cost, so neither the cost nor the
    // maximum load falls) and is left out: most are (the dragon at P = 4: 13,356 moves, and
    // 6.3 M candidates tried and refused before them when all were tried).
    std::vector<glm::dvec3> centre(options.nodes);
    for (std::uint32_t s = 0; s < options.nodes; ++s) centre[s] = state.centre(s);
    const auto viable = [&](std::size_t k, std::uint32_t s) { return state.load_with(s, k, state.footprint(s)) < cost; };
    const auto distance = [&](std::size_t k, std::uint32_t s) {
      return state.count(s) ? dist2(centroid[k], centre[s]) : std::numeric_limits<double>::max();
    };
    const auto take = [&](const candidate& c) {
      const auto [new_cost, new_load] = state.peek(c.k, c.to);
      if (!(new_cost < cost || (new_cost == cost && new_load < load))) return false;
      state.move(c.k, c.to);
      auto& from = members[worst];
      from.erase(std::lower_bound(from.begin(), from.end(), c.k));
      auto& to = members[c.to];
      to.insert(std::lower_bound(to.begin(), to.end(), c.k), static_cast<std::uint32_t>(c.k));
      ++moves;
      return true;
    };
    // The nearest is nearly always taken (all 13,356 moves on the dragon at P = 4): one scan
    // finds it, in k then s order so that only a strictly nearer one replaces it, which is the
    // heap's order below. Only when it is refused are the others ordered.
    candidate first{std::numeric_limits<double>::infinity(), 0, 0};
    for (const std::size_t k : members[worst])
      for (std::uint32_t s = 0; s < options.nodes; ++s)
        if (s != worst)
          if (const double d = distance(k, s); d < first.d && viable(k, s)) first = {d, k, s};
    if (first.d == std::numeric_limits<double>::infinity()) break; // no candidate
    if (take(first)) continue;
    candidates.clear();
    for (const std::size_t k : members[worst])
      for (std::uint32_t s = 0; s < options.nodes; ++s)
        if (s != worst && !(k == first.k && s == first.to) && viable(k, s)) candidates.push_back({distance(k, s), k, s});
    std::make_heap(candidates.begin(), candidates.end(), later);
    bool moved = false;
    for (auto end = candidates.end(); end != candidates.begin() && !moved; --end) {
      std::pop_heap(candidates.begin(), end, later);
      moved = take(*(end - 1));
    }
    if (!moved) break;
  }
  return state.result(moves);
}

owner_sets choose_owner_sets(const std::vector<camp_fragment>& fragments, const camp_options& options) {
  return rebalance_owner_sets(fragments, kmeans_owner_sets(fragments, options).set_of, options);
}

owner_sets owner_sets_after_leave(const std::vector<camp_fragment>& fragments, const owner_sets& before,
                                  std::uint32_t leaving, const camp_options& options) {
  if (options.nodes < 2 || leaving >= options.nodes) throw std::invalid_argument("CAMP: no such node to leave");
  camp_options after = options;
  after.nodes = options.nodes - 1;
  partition_state old(fragments, before.set_of, options);
  std::vector<glm::dvec3> centres;
  for (std::uint32_t s = 0; s < options.nodes; ++s)
    if (s != leaving) centres.push_back(old.centre(s));
  std::vector<std::uint32_t> set_of(fragments.size());
  for (std::size_t k = 0; k < fragments.size(); ++k) {
    const std::uint32_t s = before.set_of[k];
    set_of[k] = s == leaving ? nearest(fragments[k].centroid, centres) : s - (s > leaving ? 1 : 0);
  }
  return rebalance_owner_sets(fragments, set_of, after);
}

owner_sets owner_sets_after_join(const std::vector<camp_fragment>& fragments, const owner_sets& before,
                                 const camp_options& options) {
  camp_options after = options;
  after.nodes = options.nodes + 1;
  partition_state old(fragments, before.set_of, options);
  std::uint32_t worst = 0;
  for (std::uint32_t s = 1; s < options.nodes; ++s)
    if (old.load(s) > old.load(worst)) worst = s;
  std::vector<std::uint32_t> set_of = before.set_of;
  std::size_t seed = fragments.size();
  for (std::size_t k = 0; k < fragments.size(); ++k)
    if (set_of[k] == worst && (seed == fragments.size() || dist2(fragments[k].centroid, old.centre(worst)) >
                                                               dist2(fragments[seed].centroid, old.centre(worst))))
      seed = k;
  if (seed == fragments.size()) return evaluate_owner_sets(fragments, set_of, after); // nothing to take
  const glm::dvec3 c = fragments[seed].centroid;
  for (std::size_t k = 0; k < fragments.size(); ++k)
    if (dist2(fragments[k].centroid, c) < dist2(fragments[k].centroid, old.centre(set_of[k]))) set_of[k] = options.nodes;
  set_of[seed] = options.nodes;
  return rebalance_owner_sets(fragments, set_of, after);
}

double expected_frame_time(const owner_sets& this_frame, const owner_sets& previous_frame) {
  return std::max(this_frame.max_load_ms, previous_frame.transmission_ms);
}

std::size_t fragments_moved(const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b, std::uint32_t sets) {
  if (a.size() != b.size()) throw std::invalid_argument("fragments_moved: sizes differ");
  std::vector<std::size_t> overlap(static_cast<std::size_t>(sets) * sets, 0);
  for (std::size_t k = 0; k < a.size(); ++k) ++overlap[static_cast<std::size_t>(a[k]) * sets + b[k]];
  // Greedy matching of labels, largest overlap first.
  std::vector<std::uint32_t> map(sets, sets);
  std::vector<char> used(sets, 0);
  for (std::uint32_t round = 0; round < sets; ++round) {
    std::size_t best = 0, bi = sets, bj = sets;
    for (std::uint32_t i = 0; i < sets; ++i)
      if (map[i] == sets)
        for (std::uint32_t j = 0; j < sets; ++j)
          if (!used[j] && (bi == sets || overlap[std::size_t(i) * sets + j] > best)) {
            best = overlap[std::size_t(i) * sets + j];
            bi = i;
            bj = j;
          }
    if (bi == sets) break;
    map[bi] = bj;
    used[bj] = 1;
  }
  std::size_t moved = 0;
  for (std::size_t k = 0; k < a.size(); ++k) moved += map[a[k]] != b[k];
  return moved;
}

} // namespace ecove::geometry
