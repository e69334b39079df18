#include "geometry/decimate_openmesh.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

namespace ecove::geometry {
namespace {

struct traits : OpenMesh::DefaultTraitsDouble {
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::Normal);
};
using om_mesh = OpenMesh::TriMesh_ArrayKernelT<traits>;

} // namespace

decimated decimate_openmesh(std::span<const glm::dvec3> vertices, std::span<const std::array<std::uint32_t, 3>> triangles,
                            std::size_t target, double max_error, const glm::dvec3& centre, double extent) {
  const double scale = extent > 0.0 ? 1.0 / extent : 1.0;
  decimated out;
  om_mesh m;
  std::unordered_map<std::uint32_t, om_mesh::VertexHandle> handle;
  std::vector<std::uint32_t> source; // mesh vertex of each OpenMesh vertex
  handle.reserve(triangles.size());
  for (const auto& t : triangles)
    for (auto v : t)
      if (handle.try_emplace(v).second) {
        const glm::dvec3 p = (vertices[v] - centre) * scale;
        handle[v] = m.add_vertex(om_mesh::Point(p.x, p.y, p.z));
        source.push_back(v);
      }
  for (const auto& t : triangles) {
    // Non-manifold faces come back invalid: they stay as they are, outside the decimation.
    if (!m.add_face(handle[t[0]], handle[t[1]], handle[t[2]]).is_valid()) out.triangles.push_back(t);
  }
  const std::size_t refused = out.triangles.size();
  for (auto v : m.vertices())
    if (m.is_boundary(v)) m.status(v).set_locked(true);
  // A refused face stays as it is, so its corners must not move under the faces around it.
  for (std::size_t i = 0; i < refused; ++i)
    for (auto v : out.triangles[i]) m.status(handle[v]).set_locked(true);
  m.update_face_normals();
  OpenMesh::Decimater::DecimaterT<om_mesh> dec(m);
  OpenMesh::Decimater::ModQuadricT<om_mesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<om_mesh>::Handle no_flip; // a flipped mask triangle would be culled
  dec.add(quadric);
  dec.add(no_flip);
  dec.module(quadric).set_max_err(max_error * max_error, false); // quadrics measure squared distance
  dec.initialize();
  const std::size_t faces_wanted = target > refused ? target - refused : 0;
  dec.decimate_to_faces(0, faces_wanted);
  // No garbage collection: it renumbers the vertices that `source` maps back.
  for (auto f : m.faces()) {
    if (m.status(f).deleted()) continue;
    std::array<std::uint32_t, 3> t{};
    int k = 0;
    for (auto v : m.fv_range(f)) t[k++] = source[static_cast<std::size_t>(v.idx())];
    out.triangles.push_back(t);
  }
  return out;
}

} // namespace ecove::geometry
