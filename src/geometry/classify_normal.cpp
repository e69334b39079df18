#include "geometry/classify_normal.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

namespace ecove::geometry {
namespace {

bool is_zero_or_non_finite(const glm::dvec3& n) {
  if (!std::isfinite(n.x) || !std::isfinite(n.y) || !std::isfinite(n.z)) return true;
  return n.x == 0.0 && n.y == 0.0 && n.z == 0.0;
}

glm::dvec3 normalized(const glm::dvec3& v) { return v / std::sqrt(dot3(v, v)); }

// Angle between two unit vectors, accurate near 0 and pi (atan2 of |a x b| and a . b).
double angle(const glm::dvec3& a, const glm::dvec3& b) {
  const glm::dvec3 c{a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
  return std::atan2(std::sqrt(dot3(c, c)), dot3(a, b));
}

// Margin in radians added to every bound. Far above the tie tolerance (a non-candidate then
// loses by at least ~2 margin^2 = 8e-12 in dot product, against tie_tolerance 1e-12 and a
// rounding error near 3e-16), and far below any code-vector spacing (Gaea-4096: 2.4e-4).
constexpr double margin = 2e-6;

// Unit vectors bucketed in a 3D grid of cell size h, for "all vectors within angle r of m".
class sphere_point_index {
public:
  sphere_point_index(const std::vector<glm::dvec3>& points, double h) : points_(points), h_(h) {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(points.size());
    for (std::uint32_t i = 0; i < points.size(); ++i) keyed[i] = {key_of(points[i]), i};
    std::sort(keyed.begin(), keyed.end());
    order_.resize(points.size());
    for (std::size_t k = 0; k < keyed.size(); ++k) {
      order_[k] = keyed[k].second;
      auto& r = buckets_[keyed[k].first];
      if (r.second == 0) r.first = static_cast<std::uint32_t>(k);
      r.second = static_cast<std::uint32_t>(k + 1);
    }
  }

  // Appends to `out` every index whose angle to m is <= r (r < pi).
  void within(const glm::dvec3& m, double r, std::vector<std::uint32_t>& out) const {
    const double chord = 2.0 * std::sin(std::min(r, 3.1) * 0.5) + 1e-12;
    const auto lo = cell_of(m - glm::dvec3(chord)), hi = cell_of(m + glm::dvec3(chord));
    for (int x = lo[0]; x <= hi[0]; ++x)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int z = lo[2]; z <= hi[2]; ++z) {
          const auto it = buckets_.find(pack(x, y, z));
          if (it == buckets_.end()) continue;
          for (std::uint32_t k = it->second.first; k < it->second.second; ++k) {
            const std::uint32_t i = order_[k];
            if (angle(m, points_[i]) <= r) out.push_back(i);
          }
        }
  }

private:
  std::array<int, 3> cell_of(const glm::dvec3& p) const {
    return {static_cast<int>(std::floor((p.x + 2.0) / h_)), static_cast<int>(std::floor((p.y + 2.0) / h_)),
            static_cast<int>(std::floor((p.z + 2.0) / h_))};
  }
  static std::uint64_t pack(int x, int y, int z) {
    return (static_cast<std::uint64_t>(x) << 42) | (static_cast<std::uint64_t>(y) << 21) |
           static_cast<std::uint64_t>(z);
  }
  std::uint64_t key_of(const glm::dvec3& p) const {
    const auto c = cell_of(p);
    return pack(c[0], c[1], c[2]);
  }

  const std::vector<glm::dvec3>& points_;
  double h_;
  std::vector<std::uint32_t> order_;
  std::unordered_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> buckets_;
};

std::array<int, 3> grid_for(const gaea_schema& s) {
  // Four grid cells per code-book cell along each axis keeps most grid cells at a single
  // candidate (no dot product at all); two beyond ~100k code-vectors bounds the memory.
  const int factor = s.size() <= 100'000 ? 4 : 2;
  std::array<int, 3> g{};
  for (int a = 0; a < 3; ++a) g[a] = std::max(8, factor * s.n[a]);
  return g;
}

} // namespace

std::uint32_t classify_brute_force(const glm::dvec3& normal, std::span<const glm::dvec3> vectors) {
  if (vectors.empty() || is_zero_or_non_finite(normal)) return 0;
  double best_dot = -std::numeric_limits<double>::infinity();
  for (const auto& v : vectors) best_dot = std::max(best_dot, dot3(normal, v));
  const double lowest = best_dot - tie_band(normal);
  for (std::uint32_t i = 0; i < vectors.size(); ++i)
    if (dot3(normal, vectors[i]) >= lowest) return i;
  return 0; // NaN dot products: every comparison fails
}

normal_classifier::normal_classifier(const code_book& book)
    : normal_classifier(book.vectors(), grid_for(book.schema())) {}

normal_classifier::normal_classifier(std::vector<glm::dvec3> vectors, std::array<int, 3> cells_per_axis)
    : vectors_(std::move(vectors)), cells_per_axis_(cells_per_axis),
      max_finite_(std::numeric_limits<double>::max()) {
  if (vectors_.empty()) throw std::invalid_argument("normal_classifier: no code-vectors");
  for (int c : cells_per_axis_)
    if (c < 1) throw std::invalid_argument("normal_classifier: grid cells per axis must be >= 1");
  build();
}

void normal_classifier::build() {
  std::uint32_t cells = 0;
  for (int key = 0; key < key_count; ++key) {
    const int axis = key / 2;
    face_grid& g = faces_[key];
    g.first_cell = cells;
    g.cells_u = cells_per_axis_[(axis + 1) % 3];
    g.cells_v = cells_per_axis_[(axis + 2) % 3];
    g.half_cells_u = 0.5 * g.cells_u;
    g.half_cells_v = 0.5 * g.cells_v;
    cells += static_cast<std::uint32_t>(g.cells_u * g.cells_v);
  }
  const double spacing = std::sqrt(4.0 * 3.141592653589793 / static_cast<double>(vectors_.size()));
  const sphere_point_index index(vectors_, std::clamp(2.0 * spacing, 1e-4, 4.0));

  offsets_.assign(cells + 1, 0);
  candidates_.clear();
  std::vector<std::uint32_t> found;
  for (int key = 0; key < key_count; ++key) {
    const face_grid& g = faces_[key];
    for (int p = 0; p < g.cells_u; ++p) {
      const double u0 = -1.0 + 2.0 * p / g.cells_u, u1 = -1.0 + 2.0 * (p + 1) / g.cells_u;
      for (int q = 0; q < g.cells_v; ++q) {
        const double v0 = -1.0 + 2.0 * q / g.cells_v, v1 = -1.0 + 2.0 * (q + 1) / g.cells_v;
        // The cell's directions form a spherically convex quad (gnomonic image of a
        // rectangle), so the cap about m through its farthest corner holds all of them.
        const glm::dvec3 m = normalized(cube_point(key, 0.5 * (u0 + u1), 0.5 * (v0 + v1)));
        double rho = 0.0;
        for (const auto& [u, v] : {std::pair{u0, v0}, {u1, v0}, {u1, v1}, {u0, v1}})
          rho = std::max(rho, angle(m, normalized(cube_point(key, u, v))));
        rho += margin;
        // Nearest code-vector to m, found by widening the search until something is in it.
        double r = 2.0 * rho + spacing;
        found.clear();
        index.within(m, r, found);
        while (found.empty()) {
          r *= 2.0;
          index.within(m, r, found);
        }
        double theta_min = std::numeric_limits<double>::infinity();
        for (std::uint32_t i : found) theta_min = std::min(theta_min, angle(m, vectors_[i]));
        // A vector can be nearest somewhere in the cap only if its angle to m is at most
        // theta_min + 2 rho (triangle inequality on both), plus the margin once more.
        const double limit = theta_min + 2.0 * rho + margin;
        if (limit > r) {
          found.clear();
          index.within(m, limit, found);
        }
        const std::size_t before = candidates_.size();
        for (std::uint32_t i : found)
          if (angle(m, vectors_[i]) <= limit) candidates_.push_back(i);
        std::sort(candidates_.begin() + static_cast<std::ptrdiff_t>(before), candidates_.end());
        const std::uint32_t cell = g.first_cell + static_cast<std::uint32_t>(p * g.cells_v + q);
        offsets_[cell + 1] = static_cast<std::uint32_t>(candidates_.size());
      }
    }
  }
  candidates_.shrink_to_fit();
}

void normal_classifier::classify(std::span<const glm::dvec3> normals, std::span<std::uint32_t> out) const {
  if (out.size() < normals.size()) throw std::invalid_argument("normal_classifier::classify: output too small");
  constexpr std::size_t batch = 32;
  std::uint32_t cell[batch];
  for (std::size_t first = 0; first < normals.size(); first += batch) {
    const std::size_t count = std::min(batch, normals.size() - first);
    for (std::size_t i = 0; i < count; ++i) {
      cell[i] = locate(normals[first + i]);
      if (cell[i] != no_cell) __builtin_prefetch(&offsets_[cell[i]]);
    }
    for (std::size_t i = 0; i < count; ++i)
      if (cell[i] != no_cell) {
        const std::uint32_t begin = offsets_[cell[i]];
        __builtin_prefetch(&candidates_[begin]);
      }
    for (std::size_t i = 0; i < count; ++i)
      if (cell[i] != no_cell && offsets_[cell[i] + 1] - offsets_[cell[i]] > 1)
        __builtin_prefetch(&vectors_[candidates_[offsets_[cell[i]]]]);
    for (std::size_t i = 0; i < count; ++i)
      out[first + i] = cell[i] == no_cell ? 0 : resolve(normals[first + i], cell[i]);
  }
}

double normal_classifier::mean_candidates() const {
  return static_cast<double>(candidates_.size()) / static_cast<double>(grid_cells());
}

std::size_t normal_classifier::max_candidates() const {
  std::size_t best = 0;
  for (std::size_t c = 0; c + 1 < offsets_.size(); ++c)
    best = std::max<std::size_t>(best, offsets_[c + 1] - offsets_[c]);
  return best;
}

std::size_t normal_classifier::memory_bytes() const {
  return offsets_.capacity() * sizeof(std::uint32_t) + candidates_.capacity() * sizeof(std::uint32_t) +
         vectors_.capacity() * sizeof(glm::dvec3);
}

} // namespace ecove::geometry
