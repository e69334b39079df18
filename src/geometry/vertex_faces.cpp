#include "geometry/vertex_faces.hpp"

namespace ecove::geometry {

vertex_faces::vertex_faces(const triangle_mesh& mesh) : offsets_(mesh.vertices.size() + 1, 0) {
  for (const auto& t : mesh.faces)
    for (std::uint32_t v : t) ++offsets_[v + 1];
  for (std::size_t v = 0; v + 1 < offsets_.size(); ++v) offsets_[v + 1] += offsets_[v];
  faces_.resize(offsets_.back());
  std::vector<std::uint32_t> cursor(offsets_.begin(), offsets_.end() - 1);
  for (std::uint32_t f = 0; f < mesh.faces.size(); ++f)
    for (std::uint32_t v : mesh.faces[f]) faces_[cursor[v]++] = f; // ascending: f grows
}

} // namespace ecove::geometry
