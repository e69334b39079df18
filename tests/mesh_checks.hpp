#pragma once
// Independent checks on fragments and masks, shared by the geometry tests. They use plain
// std::map edge tables, not the library's incidence structures, so they check it from outside.

#include <array>
#include <cstdint>
#include <deque>
#include <map>
#include <set>
#include <vector>

#include "geometry/group_polygons.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::testing {

using tri = std::array<std::uint32_t, 3>;

/// Directed edges used once: the boundary of a set of consistently wound triangles.
inline std::set<std::pair<std::uint32_t, std::uint32_t>> boundary_of(const std::vector<tri>& tris) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> count;
  for (const auto& t : tris)
    for (int e = 0; e < 3; ++e) ++count[{t[e], t[(e + 1) % 3]}];
  std::set<std::pair<std::uint32_t, std::uint32_t>> b;
  for (const auto& [e, c] : count)
    if (!count.count({e.second, e.first})) b.insert(e);
  return b;
}

/// Connected pieces of each fragment under edge adjacency (1 each when all are connected).
inline std::vector<int> fragment_pieces(const geometry::triangle_mesh& m, const geometry::fragmentation& f) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::uint32_t>> by_edge;
  for (std::uint32_t face = 0; face < m.faces.size(); ++face)
    for (int e = 0; e < 3; ++e) {
      const auto a = m.faces[face][e], b = m.faces[face][(e + 1) % 3];
      by_edge[{std::min(a, b), std::max(a, b)}].push_back(face);
    }
  std::vector<char> seen(m.faces.size(), 0);
  std::vector<int> count(f.count(), 0);
  for (std::uint32_t s = 0; s < m.faces.size(); ++s) {
    if (seen[s]) continue;
    ++count[f.fragment_of_face[s]];
    std::deque<std::uint32_t> q{s};
    seen[s] = 1;
    while (!q.empty()) {
      const auto face = q.front();
      q.pop_front();
      for (int e = 0; e < 3; ++e) {
        const auto a = m.faces[face][e], b = m.faces[face][(e + 1) % 3];
        for (auto g : by_edge[{std::min(a, b), std::max(a, b)}])
          if (!seen[g] && f.fragment_of_face[g] == f.fragment_of_face[s]) {
            seen[g] = 1;
            q.push_back(g);
          }
      }
    }
  }
  return count;
}

inline bool fragments_connected(const geometry::triangle_mesh& m, const geometry::fragmentation& f) {
  const auto c = fragment_pieces(m, f);
  for (int k : c)
    if (k != 1) return false;
  return true;
}

} // namespace ecove::testing
