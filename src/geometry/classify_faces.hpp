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

/// Classifies the normal of each face (triangle_normal, computed on the fly: no normal array
/// is stored). A degenerate face (zero normal: no orientation of its own) takes the code of an
/// edge-neighbour, so that it joins the fragment around it instead of becoming an orphan:
/// rounds of "the lowest-indexed already-coded edge-neighbour's code", repeated until nothing
/// changes (a chain of degenerate faces fills in from its ends). A degenerate face with no
/// coded face reachable through edges gets code 0 (+X key vector). The result depends only on
/// the mesh, never on iteration order.
/// A unit normal rounded to multiples of 2^-24 per component (at most 3e-8 off, far below any
/// code cell: Gaea-4096 cells are 2.4e-4 apart), as classify_faces and weeding see it. Faces of
/// grid-built models (the dragon's voxels) have normals exactly on cell boundaries, where the
/// tie rule decides; without the rounding, a scaled copy's 1e-11 of noise moved 109 of the
/// dragon's faces to the other side. Symmetric in sign, so exact ties stay exact.
glm::dvec3 quantize_normal(const glm::dvec3& n);

/// Blocks of 65,536 faces go to `threads` worker threads (0: the machine's cores); the codes do
/// not depend on it. `progress` is called after each block, from one thread at a time.
face_codes classify_faces(const triangle_mesh& mesh, const vertex_faces& incidence, const normal_classifier& classify,
                          const progress_fn& progress = {}, unsigned threads = 1);

/// The degenerate-face step of classify_faces on its own, for codes classified elsewhere (the
/// brute-force reference): the faces listed in `degenerate` (ascending) get codes as described
/// above; other codes are left as they are.
face_codes resolve_degenerate_faces(const triangle_mesh& mesh, const vertex_faces& incidence,
                                    std::vector<std::uint32_t> codes, const std::vector<std::uint32_t>& degenerate);

} // namespace ecove::geometry
