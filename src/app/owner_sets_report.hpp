#pragma once
/// `ecove partition --owners P`: CAMP's owner sets for one view, printed, and optionally a PNG
/// of the mesh colored by owner set, drawn by the renderer.

#include <iosfwd>
#include <string>

#include "geometry/group_polygons.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::app {

struct owner_sets_request {
  unsigned nodes = 4;
  double face_us = 0.1;          ///< render-time estimate per polygon before any frame, microseconds
  double mbps = 1000.0;          ///< link to the compositor, for C_T
  int width = 640, height = 512; ///< viewport; the footprint grid is 10 x 8
  double yaw = 30.0, pitch = 15.0;
  std::string png;               ///< empty: no picture
};

/// Prints one line per owner set (fragments, polygons, expected render time, footprint cells,
/// load), then k-means-only and CAMP's eq. 3.1 figures, to `out`.
void report_owner_sets(std::ostream& out, const geometry::triangle_mesh& mesh, const geometry::fragmentation& fragments,
                       const owner_sets_request& request);

} // namespace ecove::app
