#include <catch2/catch.hpp>

#include <cmath>

#include "geometry/classify_normal.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/partition_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;

namespace {

mesh_partition run(const triangle_mesh& m, const char* schema) {
  partition_options o;
  o.schema = gaea_schema::parse(schema);
  return partition_mesh(m, o);
}

triangle_mesh transformed(const triangle_mesh& m, double scale, glm::dvec3 offset) {
  triangle_mesh out = m;
  for (auto& v : out.vertices) v = v * scale + offset;
  return out;
}

// Faces whose code differs between two partitions of the same connectivity.
std::size_t code_differences(const mesh_partition& a, const mesh_partition& b) {
  std::size_t d = 0;
  for (std::size_t f = 0; f < a.codes.codes.size(); ++f) d += a.codes.codes[f] != b.codes.codes[f];
  return d;
}

} // namespace

TEST_CASE("partition_mesh: scaling by 1e-30 and 1e30 changes no fragment", "[geometry]") {
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the scale test uses a real scanned mesh");
  if (!bunny) return;
  for (const char* schema : {"gaea-3", "gaea-8"}) {
    const auto ref = run(*bunny, schema);
    for (double scale : {1e-30, 1e30, 1e-300, 1e300}) {
      INFO(schema << " scale " << scale);
      const auto p = run(transformed(*bunny, scale, glm::dvec3(0.0)), schema);
      // Scaling by a non-power of two rounds every coordinate (relative 1e-16); a face whose
      // normal lies within ~1e-15 rad of a Voronoi boundary could flip. None does here.
      CHECK(code_differences(ref, p) == 0);
      CHECK(p.fragments.fragment_of_face == ref.fragments.fragment_of_face);
      CHECK(p.codes.degenerate == ref.codes.degenerate);
    }
  }
}

TEST_CASE("partition_mesh: translating by 1e6 keeps the fragments", "[geometry]") {
  // In double, 1e6 + x keeps x to about 1.2e-10 absolute: for the bunny (size 0.15) that moves
  // vertices by 1e-9 of its size. Only a face whose normal lies that close to a Voronoi
  // boundary could change code; the test counts them and requires none.
  const auto* bunny = ecove::testing::need_mesh("bunny.ply", "the translation test uses a real scanned mesh");
  if (!bunny) return;
  const auto ref = run(*bunny, "gaea-3");
  for (const glm::dvec3 offset : {glm::dvec3(1e6, 0, 0), glm::dvec3(1e6, -1e6, 1e6)}) {
    const auto p = run(transformed(*bunny, 1.0, offset), "gaea-3");
    CHECK(code_differences(ref, p) == 0);
    CHECK(p.summary.fragments == ref.summary.fragments);
  }
}

TEST_CASE("partition_mesh: a flat plane under Gaea-1 is one fragment", "[geometry]") {
  // A 100 x 100 grid, tilted slightly so its normal is neither an axis nor on a cell boundary
  // (even Gaea-N have a boundary through each cube face centre).
  triangle_mesh m;
  const int n = 100;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) m.vertices.push_back({i * 0.01, j * 0.01, 0.0013 * i * 0.01 + 0.0007 * j * 0.01});
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const auto a = static_cast<std::uint32_t>(i * (n + 1) + j), b = a + n + 1;
      m.faces.push_back({a, b, b + 1});
      m.faces.push_back({a, b + 1, a + 1});
    }
  for (const char* schema : {"gaea-1", "gaea-3", "gaea-64"}) {
    const auto p = run(m, schema);
    INFO(schema);
    CHECK(p.summary.fragments == 1);
    CHECK(p.density.highest == 100.0);
    CHECK(p.summary.orphans == 0);
  }
}

TEST_CASE("partition_mesh: normals on the cube's edges and corners classify like brute force", "[geometry]") {
  // The Gaea-N sphere's own vertices lie on the cube's edges and corners projected; faces of
  // gaea_sphere_mesh(2 N) have normals on code-vector boundaries of Gaea-N.
  for (int n : {1, 2, 3, 4, 7}) {
    const triangle_mesh sphere = gaea_sphere_mesh(2 * n);
    const code_book book(gaea_schema::uniform(n));
    const normal_classifier fast(book);
    const auto p = run(sphere, ("gaea-" + std::to_string(n)).c_str());
    for (std::size_t f = 0; f < sphere.faces.size(); ++f) {
      const auto& t = sphere.faces[f];
      const glm::dvec3 a = sphere.vertices[t[0]], b = sphere.vertices[t[1]], c = sphere.vertices[t[2]];
      for (const glm::dvec3 v : {a, b, c, a + b, b + c, a + c}) REQUIRE(fast(v) == classify_brute_force(v, book.vectors()));
      REQUIRE(p.codes.codes[f] < book.size());
    }
  }
}

TEST_CASE("partition_mesh: slivers and degenerate faces join their neighbours", "[geometry]") {
  // A strip of good triangles with zero-area faces inserted between them.
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0.5, 0, 0}, {2, 0, 0}, {2, 1, 0}};
  m.faces = {{0, 1, 2}, {1, 3, 2}, {0, 4, 1}, {1, 5, 6}, {1, 6, 3}};
  // Face 2 is degenerate (0, 0.5, 1 on a line) and shares edge 0-1 with face 0.
  const auto p = run(m, "gaea-3");
  CHECK(p.codes.degenerate == 1);
  CHECK(p.codes.degenerate_unresolved == 0);
  CHECK(p.codes.codes[2] == p.codes.codes[0]);
  CHECK(p.summary.fragments == 1);
  CHECK(p.summary.orphans == 0);

  // A mesh of nothing but degenerate faces: code 0 (+X), counted as unresolved.
  triangle_mesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  flat.faces = {{0, 1, 2}, {1, 2, 3}};
  const auto q = run(flat, "gaea-3");
  CHECK(q.codes.degenerate == 2);
  CHECK(q.codes.degenerate_unresolved == 2);
  CHECK(q.codes.codes == std::vector<std::uint32_t>{0, 0});
}

TEST_CASE("code_book: Gaea-256 builds with a stated size", "[geometry][slow]") {
  const auto p = run(gaea_sphere_mesh(32), "gaea-256");
  CHECK(p.code_book_size == 393'216);
  WARN("gaea-256: code-book + classifier built in " << p.timings_ms.code_book << " ms, classifier holds "
                                                     << p.classifier_bytes / (1024.0 * 1024.0) << " MiB");
}
