#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <set>

#include <glm/geometric.hpp>

#include "geometry/flatten_fragment.hpp"
#include "geometry/partition_mesh.hpp"
#include "mesh_checks.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

using ecove::testing::boundary_of;
using ecove::testing::tri;

// An n x n grid of squares in the plane z = 0, two triangles each, counter-clockwise from +Z.
triangle_mesh grid(int n, double bend = 0.0) {
  triangle_mesh m;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) m.vertices.push_back({i * 1.0, j * 1.0, bend * (i - n / 2.0) * (i - n / 2.0)});
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const auto a = static_cast<std::uint32_t>(i * (n + 1) + j), b = a + n + 1;
      m.faces.push_back({a, b, b + 1});
      m.faces.push_back({a, b + 1, a + 1});
    }
  return m;
}

std::vector<std::uint32_t> all_faces(const triangle_mesh& m) {
  std::vector<std::uint32_t> f(m.faces.size());
  for (std::uint32_t i = 0; i < f.size(); ++i) f[i] = i;
  return f;
}

} // namespace

TEST_CASE("flatten_fragment: a flat disk keeps only its boundary", "[geometry]") {
  const triangle_mesh m = grid(10);
  const auto mask = flatten_fragment(m, all_faces(m), {}, bounding_diagonal(m));
  REQUIRE(mask.kind == mask_kind::flattened);
  CHECK(mask.triangles.size() == 40 - 2); // 40 boundary corners
  CHECK(boundary_of(mask.triangles) == boundary_of(m.faces));
  fragmentation one;
  one.fragment_of_face.assign(m.faces.size(), 0);
  one.fragment_size = {static_cast<std::uint32_t>(m.faces.size())};
  mask_set set;
  set.masks = {mask};
  CHECK(measure_mask_error(m, one, set).max < 1e-12);
}

TEST_CASE("flatten_fragment: curved beyond the tolerance stays exact", "[geometry]") {
  const triangle_mesh m = grid(10, 0.01); // sags by 0.25 over a 14-unit diagonal
  mask_options strict;
  strict.tolerance = 0.001;
  const auto exact = flatten_fragment(m, all_faces(m), strict, bounding_diagonal(m));
  CHECK(exact.kind == mask_kind::exact_curved);
  CHECK(exact.triangles == m.faces);
  mask_options loose;
  loose.tolerance = 0.1;
  CHECK(flatten_fragment(m, all_faces(m), loose, bounding_diagonal(m)).kind == mask_kind::flattened);
}

TEST_CASE("flatten_fragment: a holed fragment is simplified with its boundary kept", "[geometry]") {
  triangle_mesh ring = grid(8);
  std::vector<std::uint32_t> faces;
  std::vector<tri> kept;
  for (std::uint32_t f = 0; f < ring.faces.size(); ++f) {
    const int square = static_cast<int>(f / 2), i = square / 8, j = square % 8;
    if (!(i >= 3 && i <= 4 && j >= 3 && j <= 4)) { // a 2x2 hole in the middle
      faces.push_back(f);
      kept.push_back(ring.faces[f]);
    }
  }
  mask_options any;
  any.tolerance = INFINITY;
  const auto mask = flatten_fragment(ring, faces, any, bounding_diagonal(ring));
  REQUIRE(mask.kind == mask_kind::simplified);
  CHECK(boundary_of(mask.triangles) == boundary_of(kept));
  CHECK(mask.triangles.size() < kept.size());
  // Flat: the mask covers the same area, once (every triangle faces +Z).
  double area = 0.0;
  for (const auto& t : mask.triangles) {
    const glm::dvec3 c = glm::cross(ring.vertices[t[1]] - ring.vertices[t[0]], ring.vertices[t[2]] - ring.vertices[t[0]]);
    REQUIRE(c.z > 0.0);
    area += 0.5 * c.z;
  }
  CHECK(area == Approx(64.0 - 4.0));
}

TEST_CASE("flatten_fragment: a folded strip with no interior vertex stays exact", "[geometry]") {
  // A strip wrapped 300 degrees around the Z axis: projected onto its mean plane it folds, and
  // every vertex is on its boundary, so nothing can be removed.
  triangle_mesh strip;
  const int steps = 30;
  for (int s = 0; s <= steps; ++s) {
    const double a = 300.0 / steps * s * 3.14159265358979 / 180.0;
    strip.vertices.push_back({std::cos(a), std::sin(a), 0.0});
    strip.vertices.push_back({std::cos(a), std::sin(a), 0.3});
  }
  for (std::uint32_t s = 0; s < steps; ++s) {
    const std::uint32_t a = 2 * s;
    strip.faces.push_back({a, a + 2, a + 3});
    strip.faces.push_back({a, a + 3, a + 1});
  }
  mask_options any;
  any.tolerance = INFINITY;
  const auto folded = flatten_fragment(strip, all_faces(strip), any, bounding_diagonal(strip));
  CHECK(folded.kind == mask_kind::exact);
  CHECK(folded.triangles == strip.faces);
}

TEST_CASE("flatten_fragments: every mask covers its fragment's boundary on real meshes", "[geometry]") {
  for (const char* name : {"bunny.ply", "fandisk.obj", "blade.off", "armadillo.off", "torus.stl", "cube_quads.off"}) {
    const auto* m = ecove::testing::need_mesh(name, "masks are checked on real meshes");
    if (!m) continue;
    partition_options o;
    o.schema = gaea_schema::uniform(3);
    o.weeding = weeding_options{};
    const auto p = partition_mesh(*m, o);
    for (double tolerance : {0.0, 0.002, 0.02}) {
      INFO(name << " tolerance " << tolerance);
      mask_options mo;
      mo.tolerance = tolerance;
      const auto set = flatten_fragments(*m, p.fragments, mo);
      REQUIRE(set.masks.size() == p.fragments.count());
      std::vector<std::vector<tri>> faces_of(p.fragments.count());
      for (std::uint32_t f = 0; f < m->faces.size(); ++f) faces_of[p.fragments.fragment_of_face[f]].push_back(m->faces[f]);
      std::size_t flattened = 0;
      for (std::size_t k = 0; k < set.masks.size(); ++k) {
        const auto& mask = set.masks[k];
        REQUIRE(!mask.triangles.empty());
        REQUIRE(mask.triangles.size() <= faces_of[k].size());
        REQUIRE(boundary_of(mask.triangles) == boundary_of(faces_of[k]));
        if (mask.is_exact()) REQUIRE(mask.triangles == faces_of[k]);
        flattened += !mask.is_exact();
      }
      if (tolerance == 0.0) CHECK(flattened == 0);
      const auto err = measure_mask_error(*m, p.fragments, set);
      if (tolerance == 0.0) CHECK(err.max == 0.0);
      // A flattened fragment lies within the tolerance of its plane, and so does its mask.
      CHECK(err.max <= 2.0 * tolerance + 1e-12);
    }
  }
}
