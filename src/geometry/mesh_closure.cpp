#include "geometry/mesh_closure.hpp"

#include <algorithm>
#include <unordered_map>

#include <glm/geometric.hpp>

namespace ecove::geometry {

mesh_closure measure_closure(const triangle_mesh& mesh) {
  mesh_closure c;
  // Directed edge (a, b) -> +1, (b, a) -> -1 under the undirected key; count uses too.
  struct tally {
    std::int32_t balance = 0;
    std::uint32_t uses = 0;
  };
  std::unordered_map<std::uint64_t, tally> edges;
  edges.reserve(mesh.faces.size() * 2);
  const glm::dvec3 origin = mesh.vertices.empty() ? glm::dvec3(0.0) : mesh.vertices[0]; // volume relative to a vertex: no cancellation far from 0
  for (const auto& t : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t a = t[k], b = t[(k + 1) % 3];
      auto& e = edges[std::min(a, b) << 32 | std::max(a, b)];
      e.balance += a < b ? 1 : -1;
      ++e.uses;
    }
    c.signed_volume += glm::dot(mesh.vertices[t[0]] - origin, glm::cross(mesh.vertices[t[1]] - origin, mesh.vertices[t[2]] - origin)) / 6.0;
  }
  for (const auto& [key, e] : edges) {
    c.boundary_edges += e.uses == 1;
    // A paired edge is used twice, once each way; anything else leaves directed edges unpaired.
    if (!(e.uses == 2 && e.balance == 0)) c.unpaired_edges += e.uses == 2 ? 2 : std::max<std::uint32_t>(e.uses, 1);
  }
  return c;
}

} // namespace ecove::geometry
