#pragma once
// An owner set for the render tests: the faces whose centroid x is below the mesh's median
// (half 0), or the others (half 1); the rest of the mesh is everyone else's.

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "geometry/triangle_mesh.hpp"

namespace ecove::testing {

struct median_split {
  std::vector<std::array<std::uint32_t, 3>> own, others;
  std::vector<std::uint32_t> owner; ///< per face: 0 own, 1 other
  std::vector<std::uint8_t> owned;  ///< per face: 1 own
};

inline median_split split_at_median_x(const geometry::triangle_mesh& m, int half = 0) {
  std::vector<double> cx(m.faces.size());
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    cx[f] = m.vertices[m.faces[f][0]].x + m.vertices[m.faces[f][1]].x + m.vertices[m.faces[f][2]].x;
  auto sorted = cx;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  median_split s;
  s.owner.resize(m.faces.size());
  s.owned.resize(m.faces.size());
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    s.owned[f] = (cx[f] < median) == (half == 0);
    s.owner[f] = s.owned[f] ? 0 : 1;
    (s.owned[f] ? s.own : s.others).push_back(m.faces[f]);
  }
  return s;
}

} // namespace ecove::testing
