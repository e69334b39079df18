#pragma once
/// Vertex-to-face incidence in compressed (CSR) form: the adjacency every grouping step walks.

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// For each vertex, the faces that use it, in ascending face order.
class vertex_faces {
public:
  explicit vertex_faces(const triangle_mesh& mesh);

  std::span<const std::uint32_t> operator[](std::uint32_t vertex) const {
    return {faces_.data() + offsets_[vertex], faces_.data() + offsets_[vertex + 1]};
  }
  std::size_t vertex_count() const { return offsets_.size() - 1; }

private:
  std::vector<std::uint32_t> offsets_;
  std::vector<std::uint32_t> faces_;
};

/// Calls visit(f, g) once for every pair of distinct faces that share an edge (both ends), in
/// a fixed order. Around each vertex a, the edges (a, b) with b > a of the faces at a are
/// sorted by b; equal b means a shared edge, so each edge is seen once, from its lower end,
/// and the faces' corners are read once per vertex (no per-edge search). This overload visits
/// the edges whose lower end is in [first, last): ranges that split the vertices split the edges.
template <class Visit>
void for_each_shared_edge(const triangle_mesh& mesh, const vertex_faces& incidence, std::uint32_t first, std::uint32_t last,
                          Visit&& visit) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> spokes; // (b, face)
  for (std::uint32_t a = first; a < last; ++a) {
    spokes.clear();
    for (std::uint32_t g : incidence[a])
      for (std::uint32_t b : mesh.faces[g])
        if (b > a) spokes.emplace_back(b, g);
    std::sort(spokes.begin(), spokes.end());
    for (std::size_t i = 0; i < spokes.size();) {
      std::size_t j = i + 1;
      while (j < spokes.size() && spokes[j].first == spokes[i].first) ++j;
      for (std::size_t k = i + 1; k < j; ++k) // a run of faces on one edge: two unless non-manifold
        for (std::size_t m = i; m < k; ++m) visit(spokes[m].second, spokes[k].second);
      i = j;
    }
  }
}
template <class Visit> void for_each_shared_edge(const triangle_mesh& mesh, const vertex_faces& incidence, Visit&& visit) {
  for_each_shared_edge(mesh, incidence, 0, incidence.vertex_count(), visit);
}

/// True when face `f` of `mesh` has vertex `v` among its corners.
inline bool face_has_vertex(const triangle_mesh& mesh, std::uint32_t f, std::uint32_t v) {
  const auto& t = mesh.faces[f];
  return t[0] == v || t[1] == v || t[2] == v;
}

} // namespace ecove::geometry
