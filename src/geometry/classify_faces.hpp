#pragma once
/// Code-vector of every face of a mesh, degenerate faces included.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/classify_normal.hpp"
#include "geometry/triangle_mesh.hpp"
#include "geometry/vertex_faces.hpp"

namespace ecove::geometry {

/// Progress of a long step: fraction done in [0, 1].
using progress_fn = std::function<void(double fraction)>;

struct face_codes {
  std::vector<std::uint32_t> codes; ///< code-vector index of each face
  std::size_t degenerate = 0;       ///< faces with a zero normal (see below)
  std::size_t degenerate_unresolved = 0; ///< of those, faces with no classified face near them
};

/// Classifies each face normal. A degenerate face (zero normal: no orientation of its own)
/// takes the code of an edge-neighbour, so that it joins the fragment around it instead of
/// becoming an orphan: rounds of "the lowest-indexed already-coded edge-neighbour's code",
/// repeated until nothing changes (a chain of degenerate faces fills in from its ends). A
/// degenerate face with no coded face reachable through edges gets code 0 (+X key vector).
/// The result depends only on the mesh, never on thread or iteration order.
face_codes classify_faces(const triangle_mesh& mesh, const vertex_faces& incidence,
                          const std::vector<glm::dvec3>& normals, const normal_classifier& classify,
                          const progress_fn& progress = {});

/// The degenerate-face step of classify_faces on its own, for codes classified elsewhere (the
/// brute-force reference): faces with a zero normal get their codes as described above;
/// codes of other faces are left as they are. Returns the counts for face_codes.
face_codes resolve_degenerate_faces(const triangle_mesh& mesh, const vertex_faces& incidence,
                                    const std::vector<glm::dvec3>& normals, std::vector<std::uint32_t> codes);

} // namespace ecove::geometry
