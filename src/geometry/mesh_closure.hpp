#pragma once
/// Whether back faces of a mesh can ever be seen (issue 12, render.cull = auto).

#include <cstddef>

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

struct mesh_closure {
  std::size_t boundary_edges = 0;    ///< edges one face uses
  std::size_t unpaired_edges = 0;    ///< directed edges without their reverse (open, non-manifold or flipped faces)
  double signed_volume = 0.0;        ///< divergence theorem; below 0: the faces wind inward (clockwise from outside)
  /// Every directed edge has exactly one reverse: closed, 2-manifold along edges and consistently
  /// oriented, so from outside only faces wound toward the eye show.
  bool closed() const { return unpaired_edges == 0; }
};

/// Edges compared by vertex index (a seam of duplicated vertices counts as open).
mesh_closure measure_closure(const triangle_mesh& mesh);

} // namespace ecove::geometry
