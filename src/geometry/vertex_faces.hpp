#pragma once
/// Vertex-to-face incidence in compressed (CSR) form: the adjacency every grouping step walks.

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

/// True when face `f` of `mesh` has vertex `v` among its corners.
inline bool face_has_vertex(const triangle_mesh& mesh, std::uint32_t f, std::uint32_t v) {
  const auto& t = mesh.faces[f];
  return t[0] == v || t[1] == v || t[2] == v;
}

} // namespace ecove::geometry
