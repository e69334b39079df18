#include "geometry/mesh_source.hpp"

#include <charconv>

#include "geometry/gaea_sphere_mesh.hpp"

namespace ecove::geometry {

triangle_mesh load_mesh_source(std::string_view spec, mesh_load_report* report, const std::function<void(double)>& progress) {
  constexpr std::string_view prefix = "gaea-sphere:";
  if (spec.substr(0, prefix.size()) != prefix) return read_mesh(std::string(spec), report, progress);
  const std::string_view digits = spec.substr(prefix.size());
  int n = 0;
  const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), n);
  if (ec != std::errc() || ptr != digits.data() + digits.size() || n < 1 || n > 2048)
    throw mesh_error(std::string(spec) + ": expected gaea-sphere:N with N from 1 to 2048");
  triangle_mesh mesh = gaea_sphere_mesh(n);
  if (report) {
    *report = {};
    report->format = "generated";
    report->file_vertices = mesh.vertices.size();
    report->file_polygons = mesh.faces.size();
  }
  return mesh;
}

} // namespace ecove::geometry
