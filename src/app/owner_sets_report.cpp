#include "app/owner_sets_report.hpp"

#include <cstdio>
#include <ostream>

#include "geometry/choose_owner_sets.hpp"
#include "geometry/write_colored_ply.hpp"
#include "render/egl_context.hpp"
#include "render/footprint.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::app {

using namespace ecove::geometry;
using namespace ecove::render;

void report_owner_sets(std::ostream& out, const triangle_mesh& mesh, const fragmentation& fragments,
                       const owner_sets_request& request) {
  const bounding_sphere bounds = bounds_of(mesh);
  // The view a cluster plans on: zoomed to fit at the default lens (render.distance 0).
  const double aspect = double(request.width) / request.height;
  const camera cam = orbit_camera(bounds, request.yaw, request.pitch, aspect, fit_distance(orbit_lens{}.fov_degrees, aspect));
  const footprint_grid grid{10, 8};
  const auto frags = camp_fragments_for_view(mesh, fragments, request.face_us * 1e-3, cam, bounds, grid);
  camp_options o;
  o.nodes = request.nodes;
  o.grid_cells = 80;
  o.cell_ms = double(request.width) / 10 * double(request.height) / 8 * 3.0 / (request.mbps * 1e6 / 8.0 / 1e3);
  const owner_sets km = kmeans_owner_sets(frags, o), camp = choose_owner_sets(frags, o);

  std::vector<std::size_t> count(o.nodes, 0), polygons(o.nodes, 0);
  for (std::size_t k = 0; k < frags.size(); ++k) {
    ++count[camp.set_of[k]];
    polygons[camp.set_of[k]] += fragments.fragment_size[k];
  }
  char line[200];
  std::snprintf(line, sizeof line, "\nowner sets (CAMP, %u nodes; view yaw %.0f pitch %.0f, %dx%d, grid 10x8, C_T %.4f ms/cell)\n",
                o.nodes, request.yaw, request.pitch, request.width, request.height, o.cell_ms);
  out << line;
  std::snprintf(line, sizeof line, "%6s %10s %10s %12s %10s %10s\n", "set", "fragments", "polygons", "render ms", "cells", "load ms");
  out << line;
  for (std::uint32_t s = 0; s < o.nodes; ++s) {
    std::snprintf(line, sizeof line, "%6u %10zu %10zu %12.3f %10zu %10.3f\n", s, count[s], polygons[s], camp.render_ms[s],
                  camp.footprint[s], camp.load_ms[s]);
    out << line;
  }
  const auto fps = [](const owner_sets& r) {
    std::size_t n = 0;
    for (auto c : r.footprint) n += c;
    return n;
  };
  std::snprintf(line, sizeof line, "k-means alone: max load %.3f ms, footprint %zu cells, cost %.3f ms\n", km.max_load_ms, fps(km), km.cost_ms);
  out << line;
  std::snprintf(line, sizeof line,
                "CAMP:          max load %.3f ms, footprint %zu cells, cost %.3f ms, expected frame (eq. 3.2) %.3f ms, "
                "%zu moves, %zu fragments off the locality criterion\n",
                camp.max_load_ms, fps(camp), camp.cost_ms, expected_frame_time(camp, camp), camp.moves, camp.locality_violations);
  out << line;

  if (request.png.empty()) return;
  // Each agent's exact sub-image, tinted with its set's color, pieced together.
  egl_context context;
  gl_renderer r(request.width, request.height);
  r.set_scene(mesh, bounds);
  std::vector<std::uint32_t> face_owner(mesh.faces.size());
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) face_owner[f] = camp.set_of[fragments.fragment_of_face[f]];
  r.set_owners(face_owner);
  rgba_image picture{request.width, request.height, std::vector<std::uint8_t>(std::size_t(request.width) * request.height * 4, 255)};
  for (std::uint32_t s = 0; s < o.nodes; ++s) {
    const rgba_image part = r.render_agent_exact(cam, s);
    const auto tint = label_color(s);
    for (std::size_t i = 0; i < part.pixels.size() / 4; ++i)
      if (part.pixels[4 * i + 3] == alpha_owned)
        for (int c = 0; c < 3; ++c) picture.pixels[4 * i + c] = static_cast<std::uint8_t>(part.pixels[4 * i + c] * tint[c] / 255);
  }
  write_png(request.png, picture);
  out << "wrote " << request.png << " (mesh colored by owner set)\n";
}

} // namespace ecove::app
