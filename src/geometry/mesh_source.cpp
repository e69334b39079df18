#include "geometry/mesh_source.hpp"

#include <charconv>

#include "geometry/cad_shapes.hpp"
#include "geometry/gaea_sphere_mesh.hpp"

namespace ecove::geometry {

namespace {

constexpr std::string_view sphere = "gaea-sphere";

/// The name before the colon of a generated model's spec, or "" for a file.
std::string_view built_name(std::string_view spec) {
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos) return {};
  const std::string_view name = spec.substr(0, colon);
  return name == sphere || is_cad_shape(name) ? name : std::string_view{};
}

} // namespace

bool is_built_mesh(std::string_view spec) { return !built_name(spec).empty(); }

triangle_mesh load_mesh_source(std::string_view spec, mesh_load_report* report, const std::function<void(double)>& progress) {
  const std::string_view name = built_name(spec);
  if (name.empty()) return read_mesh(std::string(spec), report, progress);
  const std::string_view digits = spec.substr(name.size() + 1);
  const int lo = name == sphere ? 1 : 4, hi = name == sphere ? 2048 : 4096;
  int n = 0;
  const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), n);
  if (ec != std::errc() || ptr != digits.data() + digits.size() || n < lo || n > hi)
    throw mesh_error(std::string(spec) + ": expected " + std::string(name) + ":N with N from " + std::to_string(lo) + " to " +
                     std::to_string(hi));
  triangle_mesh mesh = name == sphere ? gaea_sphere_mesh(n) : cad_shape(name, std::uint32_t(n));
  if (report) {
    *report = {};
    report->format = "generated";
    report->file_vertices = mesh.vertices.size();
    report->file_polygons = mesh.faces.size();
  }
  return mesh;
}

} // namespace ecove::geometry
