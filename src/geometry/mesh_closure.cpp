#include "geometry/mesh_closure.hpp"

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include <glm/geometric.hpp>

#include "geometry/release_memory.hpp"

namespace ecove::geometry {

mesh_closure measure_closure(const triangle_mesh& mesh) {
  mesh_closure c;
  const glm::dvec3 origin = mesh.vertices.empty() ? glm::dvec3(0.0) : mesh.vertices[0]; // volume relative to a vertex: no cancellation far from 0
  for (const auto& t : mesh.faces)
    c.signed_volume += glm::dot(mesh.vertices[t[0]] - origin, glm::cross(mesh.vertices[t[1]] - origin, mesh.vertices[t[2]] - origin)) / 6.0;
  // Each directed edge (a, b) filed under min(a, b) by a counting sort, its other end and its
  // direction kept: O(n) with no hash map (one at 42 M edges took 8 s and 2 GB at dragon x16).
  std::size_t nv = mesh.vertices.size();
  for (const auto& t : mesh.faces) nv = std::max<std::size_t>(nv, std::size_t{*std::max_element(t.begin(), t.end())} + 1);
  if (nv >= (std::size_t{1} << 31)) throw std::length_error("measure_closure: more than 2^31 vertices");
  std::vector<std::uint32_t> start(nv + 1, 0);
  for (const auto& t : mesh.faces)
    for (int k = 0; k < 3; ++k) ++start[std::min(t[k], t[(k + 1) % 3]) + 1];
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::uint32_t> other(start[nv]), fill(start.begin(), start.end() - 1);
  for (const auto& t : mesh.faces)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      // The low bit says the direction: set for (min, max), clear for (max, min).
      other[fill[std::min(a, b)]++] = std::max(a, b) << 1 | (a < b ? 1u : 0u);
    }
  release(fill);
  for (std::size_t v = 0; v < nv; ++v) {
    auto* lo = other.data() + start[v];
    auto* hi = other.data() + start[v + 1];
    std::sort(lo, hi); // a handful per vertex
    while (lo != hi) {
      const std::uint32_t end = *lo >> 1;
      std::int32_t balance = 0;
      std::uint32_t uses = 0;
      for (; lo != hi && (*lo >> 1) == end; ++lo, ++uses) balance += (*lo & 1u) ? 1 : -1;
      c.boundary_edges += uses == 1;
      // A paired edge is used twice, once each way; anything else leaves directed edges unpaired.
      if (!(uses == 2 && balance == 0)) c.unpaired_edges += uses == 2 ? 2 : std::max<std::uint32_t>(uses, 1);
    }
  }
  return c;
}

} // namespace ecove::geometry
