#pragma once
// The CAD-like shapes tests compare on (geometry/cad_shapes.hpp), by name.

#include <string>
#include <vector>

#include "geometry/cad_shapes.hpp"

namespace ecove::testing {

using geometry::filleted_box, geometry::pipe, geometry::plate_with_hole, geometry::torus_knot;

struct named_shape {
  std::string name;
  geometry::triangle_mesh mesh;
};

/// Every shape at its default size.
inline std::vector<named_shape> cad_shapes() {
  return {{"torus knot", torus_knot()}, {"pipe", pipe()}, {"plate with hole", plate_with_hole()}, {"filleted box", filleted_box()}};
}

} // namespace ecove::testing
