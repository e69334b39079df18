#include <catch2/catch.hpp>

#include <cmath>

#include "geometry/cad_shapes.hpp"
#include "geometry/mesh_closure.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/mesh_source.hpp"

using namespace ecove::geometry;

TEST_CASE("cad shapes: closed, wound outward, of the sizes their names give", "[geometry]") {
  struct expected {
    const char* spec;
    std::size_t faces;
    double volume; ///< by formula, for the shapes that have one
  };
  const double pi = std::acos(-1.0);
  for (const auto& [spec, faces, volume] : {expected{"torus-knot:300", 300 * 8 * 2, 0.0},
                                             expected{"torus-knot:1200", 1200 * 24 * 2, 0.0},
                                             expected{"pipe:256", 256 * (2 * 51 + 3) * 2, pi * (0.25 - 0.48 * 0.48) * 2.0},
                                             expected{"plate:512", 512 * (2 * 32 + 2) * 2, 4.0 * 0.08 - pi * 0.45 * 0.45 * 0.08},
                                             expected{"filleted-box:24", 6 * 24 * 24 * 2, 0.0}}) {
    INFO(spec);
    const triangle_mesh m = load_mesh_source(spec);
    CHECK(is_built_mesh(spec));
    CHECK(m.faces.size() == faces);
    const mesh_closure c = measure_closure(m);
    CHECK(c.closed());        // every directed edge has its reverse: no seam, no flipped face
    CHECK(c.boundary_edges == 0);
    CHECK(c.signed_volume > 0.0); // counter-clockwise from outside
    // The pipe's annulus and the plate's hole are polygons of 256 and 512 sides: within 0.1%.
    if (volume > 0.0) CHECK(c.signed_volume == Approx(volume).epsilon(2e-3));
  }
  // The filleted box: the box less what its 12 rounded edges and 8 corners cut off.
  const double r = 0.15, box = 2.0 * 1.2 * 0.6;
  const double edges = (1.0 - pi / 4.0) * r * r * 4.0 * ((2.0 - 2 * r) + (1.2 - 2 * r) + (0.6 - 2 * r));
  const double corners = 8.0 * (r * r * r - pi * r * r * r / 6.0);
  CHECK(measure_closure(filleted_box(r, 96)).signed_volume == Approx(box - edges - corners).epsilon(2e-3));
}

TEST_CASE("mesh sources: a built shape's N out of range is refused by name, and a file is still a file", "[geometry]") {
  CHECK_THROWS_WITH(load_mesh_source("torus-knot:3"), Catch::Contains("torus-knot:N with N from 4 to 4096"));
  CHECK_THROWS_WITH(load_mesh_source("pipe:x"), Catch::Contains("pipe:N"));
  CHECK_THROWS_WITH(load_mesh_source("gaea-sphere:0"), Catch::Contains("gaea-sphere:N with N from 1 to 2048"));
  CHECK_FALSE(is_built_mesh("pipe"));          // no colon: a file called pipe
  CHECK_FALSE(is_built_mesh("my-part:2.stl")); // not a built name
  CHECK_THROWS_AS(load_mesh_source("/nonexistent/pipe"), mesh_error);
}
