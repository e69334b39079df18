/// read_mesh on arbitrary bytes written to a file of one extension (ECOVE_FUZZ_EXT: ".ply",
/// ".obj", ".off", ".stl", ".ply.gz"; one target per format, so each keeps a corpus of its own).
/// mesh_error is read_mesh's error channel; anything else it throws crashes the fuzzer. On
/// success, triangle_mesh's documented invariants are checked.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "fuzz_common.hpp"
#include "geometry/mesh_io.hpp"

#ifndef ECOVE_FUZZ_EXT
#error "define ECOVE_FUZZ_EXT, e.g. \".ply\""
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path file = ecove::fuzz::temp_path(ECOVE_FUZZ_EXT);
  ecove::fuzz::write_bytes(file, data, size);
  ecove::geometry::mesh_load_report report;
  ecove::geometry::triangle_mesh mesh;
  try {
    mesh = ecove::geometry::read_mesh(file, &report);
  } catch (const ecove::geometry::mesh_error&) {
    return 0;
  }
  // triangle_mesh.hpp: every index < vertices.size(), every vertex referenced, every
  // coordinate finite, the extent along each axis at most 1e30; read_mesh: no faces is an error.
  FUZZ_CHECK(!mesh.faces.empty());
  std::vector<char> used(mesh.vertices.size(), 0);
  for (const auto& f : mesh.faces) {
    FUZZ_CHECK(f[0] != f[1] && f[1] != f[2] && f[0] != f[2]); // polygons repeating a corner are dropped
    for (std::uint32_t i : f) {
      FUZZ_CHECK(i < mesh.vertices.size());
      used[i] = 1;
    }
  }
  for (char u : used) FUZZ_CHECK(u);
  glm::dvec3 lo(INFINITY), hi(-INFINITY);
  for (const auto& v : mesh.vertices)
    for (int a = 0; a < 3; ++a) {
      FUZZ_CHECK(std::isfinite(v[a]));
      lo[a] = std::min(lo[a], v[a]);
      hi[a] = std::max(hi[a], v[a]);
    }
  for (int a = 0; a < 3; ++a) FUZZ_CHECK(hi[a] - lo[a] <= 1e30);
  // Face colours repeat a vertex once a colour of its faces; colours are one a vertex, or none.
  FUZZ_CHECK(report.file_vertices - report.unreferenced_vertices + report.colour_split_vertices == mesh.vertices.size());
  FUZZ_CHECK(mesh.colors.empty() || mesh.colors.size() == mesh.vertices.size());
  if (report.colour_split_vertices > 0)
    for (const auto& f : mesh.faces) FUZZ_CHECK(mesh.colors[f[0]] == mesh.colors[f[1]] && mesh.colors[f[1]] == mesh.colors[f[2]]);
  FUZZ_CHECK(report.dropped_polygons + report.triangulated_polygons <= report.file_polygons);
  (void)ecove::geometry::precision_warning(mesh);
  return 0;
}
