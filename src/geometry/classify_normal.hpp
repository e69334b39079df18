#pragma once
/// Classification of a normal to its code-vector (thesis eq. 2.1): the code-vector with the
/// largest dot product, ties to the lowest index. Dot products within tie_tolerance of the
/// largest count as ties: mirror-image code-vectors differ in their last bits, so a normal
/// exactly on a mirror plane (the dragon has hundreds, from its voxel grid) would otherwise go
/// to whichever rounding favours, and the rounding of a moved or scaled copy decides otherwise.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/code_book.hpp"

namespace ecove::geometry {

/// Dot product in one fixed order of operations. Both classifiers use it, so they round alike.
inline double dot3(const glm::dvec3& a, const glm::dvec3& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}

/// Dot products this close to the largest tie with it, relative to the normal's largest
/// component (so an unnormalized normal classifies like its direction; rounding is ~3e-16).
inline constexpr double tie_tolerance = 1e-12;
inline double tie_band(const glm::dvec3& n) {
  return tie_tolerance * std::max({std::abs(n.x), std::abs(n.y), std::abs(n.z)});
}

/// The reference: O(S) scan, largest dot3, ties (within tie_tolerance) to the lowest index. A
/// zero or non-finite normal gets index 0 (every comparison fails or ties).
std::uint32_t classify_brute_force(const glm::dvec3& normal, std::span<const glm::dvec3> vectors);

/// Exact constant-time classification. A grid over each cube face (in gnomonic coordinates)
/// stores, per cell, every code-vector that can be nearest to some direction in that cell,
/// proved with a bounding cap and a margin far above rounding; a query maps the normal to its
/// cell and scans those few candidates with dot3. The answer is bit-identical to
/// classify_brute_force for every input (the tests check 10^7 random and all boundary cases).
/// Works for any set of distinct unit vectors; the grid is sized from the code-book schema.
class normal_classifier {
public:
  explicit normal_classifier(const code_book& book);
  /// `cells_per_axis[a]`: grid cells along cube axis a (>= 1).
  normal_classifier(std::vector<glm::dvec3> vectors, std::array<int, 3> cells_per_axis);

  /// Same contract as classify_brute_force.
  std::uint32_t operator()(const glm::dvec3& normal) const {
    const std::uint32_t cell = locate(normal);
    return cell == no_cell ? 0 : resolve(normal, cell);
  }

  /// The same for many normals at once; faster on large code-books, where it overlaps the
  /// lookups' cache misses (prefetch in stages over a batch).
  void classify(std::span<const glm::dvec3> normals, std::span<std::uint32_t> out) const;

  std::size_t size() const { return vectors_.size(); }
  std::size_t grid_cells() const { return offsets_.size() - 1; }
  /// Mean candidates per grid cell, and the largest count.
  double mean_candidates() const;
  std::size_t max_candidates() const;
  /// Bytes held by the lookup structure (grid, candidate lists, vectors).
  std::size_t memory_bytes() const;

private:
  struct face_grid {
    std::uint32_t first_cell = 0;
    int cells_u = 1, cells_v = 1;
    double half_cells_u = 0.5, half_cells_v = 0.5;
  };
  void build();

  static constexpr std::uint32_t no_cell = ~0u;

  // Grid cell of a normal, or no_cell for a zero or non-finite normal.
  std::uint32_t locate(const glm::dvec3& normal) const {
    const double ax = std::abs(normal.x), ay = std::abs(normal.y), az = std::abs(normal.z);
    int axis;
    double major;
    if (ax >= ay && ax >= az) { axis = 0; major = ax; }
    else if (ay >= az) { axis = 1; major = ay; }
    else { axis = 2; major = az; }
    if (!(major > 0.0) || !(major <= max_finite_)) return no_cell;
    const int key = 2 * axis + (normal[axis] < 0.0 ? 1 : 0);
    const face_grid& g = faces_[key];
    const double u = normal[(axis + 1) % 3] / major, v = normal[(axis + 2) % 3] / major;
    if (!(std::abs(u) <= 1.0 && std::abs(v) <= 1.0)) return no_cell; // NaN in a minor component
    int p = static_cast<int>((u + 1.0) * g.half_cells_u);
    int q = static_cast<int>((v + 1.0) * g.half_cells_v);
    p = p < g.cells_u ? p : g.cells_u - 1;
    q = q < g.cells_v ? q : g.cells_v - 1;
    return g.first_cell + static_cast<std::uint32_t>(p * g.cells_v + q);
  }

  // Nearest of the cell's candidates: the largest dot, then (candidates ascend) the first
  // within tie_tolerance of it, as classify_brute_force decides.
  std::uint32_t resolve(const glm::dvec3& normal, std::uint32_t cell) const {
    const std::uint32_t begin = offsets_[cell], end = offsets_[cell + 1];
    if (end - begin == 1) return candidates_[begin];
    double best_dot = -std::numeric_limits<double>::infinity();
    for (std::uint32_t k = begin; k < end; ++k) best_dot = std::max(best_dot, dot3(normal, vectors_[candidates_[k]]));
    const double lowest = best_dot - tie_band(normal);
    for (std::uint32_t k = begin; k < end; ++k)
      if (dot3(normal, vectors_[candidates_[k]]) >= lowest) return candidates_[k];
    return candidates_[begin]; // NaN dot products: every comparison fails
  }

  std::vector<glm::dvec3> vectors_;
  std::array<int, 3> cells_per_axis_;
  std::array<face_grid, key_count> faces_;
  std::vector<std::uint32_t> offsets_;    // CSR: grid cell -> range in candidates_
  std::vector<std::uint32_t> candidates_; // ascending within each cell
  double max_finite_;
};

} // namespace ecove::geometry
