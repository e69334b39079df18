// Owner sets side by side: random polygons (the thesis's sort-last baseline), contiguous equal
// slices of the polygon list (ParaView), k-means alone (Algorithm 3.1) and CAMP (3.1 + 3.2), for
// P nodes, with eq. 3.1's loads and footprints, eq. 3.2's expected frame time, and the frame time
// measured through the renderer (slowest node's render + readback + its bytes at --mbps, or the
// serialized sends, whichever is larger, as eq. 3.2 models it).
//
//   build/bench/camp_baselines/ecove_bench_camp [--meshes bunny.ply,dragon.ply] [--agents 2,4,8]
//       [--width 640 --height 512] [--mbps 1000] [--json FILE]
#include <chrono>
#include <cstdio>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "geometry/choose_owner_sets.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/partition_mesh.hpp"
#include "render/composite.hpp"
#include "render/egl_context.hpp"
#include "render/footprint.hpp"
#include "render/gl_renderer.hpp"

using namespace ecove;
using namespace ecove::geometry;
using namespace ecove::render;

int main(int argc, char** argv) {
  CLI::App app{"CAMP against polygon-distribution baselines and k-means alone"};
  std::string meshes = "bunny.ply,dragon.ply", agents_list = "2,4,8", json_file;
  int width = 640, height = 512;
  double mbps = 1000.0, yaw = 30.0;
  app.add_option("--meshes", meshes)->capture_default_str();
  app.add_option("--agents", agents_list)->capture_default_str();
  app.add_option("--width", width)->capture_default_str();
  app.add_option("--height", height)->capture_default_str();
  app.add_option("--mbps", mbps, "Network to the compositor, Mbit/s")->capture_default_str();
  app.add_option("--yaw", yaw)->capture_default_str();
  bool mask_model = true;
  app.add_option("--mask-model", mask_model, "Charge agents for drawing the others' masks (false: the thesis's model)")
      ->capture_default_str();
  app.add_option("--json", json_file);
  CLI11_PARSE(app, argc, argv);

  egl_context context;
  gl_renderer r(width, height);
  const footprint_grid grid{10, 8};
  const double bytes_per_ms = mbps * 1e6 / 8.0 / 1e3;
  // C_T: one cell's pixels, 3 bytes each (the jigsaw's color), over the link.
  const double cell_ms = double(width) / grid.width * double(height) / grid.height * 3.0 / bytes_per_ms;
  std::printf("%s, %dx%d, grid %dx%d, C_T %.4f ms per cell at %.0f Mbit/s\n", context.renderer().c_str(), width, height,
              grid.width, grid.height, cell_ms, mbps);
  std::printf("%-10s %2s %-9s %9s %9s %6s %10s %10s %9s %11s\n", "mesh", "P", "method", "max load", "mean load", "FPS",
              "expected", "measured", "bytes", "loc. viol.");
  nlohmann::json results = nlohmann::json::array();
  for (const auto& name : bench::split_list(meshes)) {
    const auto path = find_mesh(name);
    if (!path) {
      std::fprintf(stderr, "%s: not in the mesh folder\n", name.c_str());
      return 1;
    }
    const auto mesh = read_mesh(*path);
    const auto bounds = bounds_of(mesh);
    r.set_scene(mesh, bounds);
    const camera cam = orbit_camera(bounds, yaw, 15.0, double(width) / height);
    // Render time per polygon before the first frame: the whole mesh's draw time / faces.
    std::vector<double> t;
    for (int k = 0; k < 3; ++k) {
      r.render_reference(cam);
      t.push_back(r.last_timing().draw);
    }
    const double face_ms = bench::median(t) / double(mesh.faces.size());

    partition_options o;
    o.schema = gaea_schema::uniform(3);
    o.weeding = weeding_options{};
    const auto p = partition_mesh(mesh, o);
    mask_options mo;
    mo.tolerance = 0.005;
    const auto masks = flatten_fragments(mesh, p.fragments, mo);
    // Per fragment: centroid, time, footprint of its tight bounding box.
    auto frags = camp_fragments_for_view(mesh, p.fragments, face_ms, cam, bounds, grid);
    for (std::size_t k = 0; k < frags.size(); ++k) {
      // Every other agent draws this fragment's mask: charged at the same time per triangle.
      if (mask_model) frags[k].mask_ms = face_ms * double(masks.masks[k].triangles.size());
    }
    // Per polygon, for the polygon baselines.
    std::vector<camp_fragment> polys(mesh.faces.size());
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      glm::dvec3 a(1e300), b(-1e300);
      for (auto v : mesh.faces[f]) {
        a = glm::min(a, mesh.vertices[v]);
        b = glm::max(b, mesh.vertices[v]);
      }
      polys[f].render_ms = face_ms;
      polys[f].cells = footprint_cells(a, b, cam, bounds, grid);
    }
    for (const auto& ps : bench::split_list(agents_list)) {
      camp_options co;
      co.nodes = static_cast<std::uint32_t>(std::stoul(ps));
      co.grid_cells = static_cast<std::size_t>(grid.width * grid.height);
      co.cell_ms = cell_ms;
      std::vector<std::uint32_t> random(polys.size()), slices(polys.size());
      std::mt19937 rng(1);
      for (std::size_t f = 0; f < polys.size(); ++f) {
        random[f] = rng() % co.nodes;
        slices[f] = static_cast<std::uint32_t>(std::uint64_t(f) * co.nodes / polys.size());
      }
      const auto km = kmeans_owner_sets(frags, co);
      const auto camp = choose_owner_sets(frags, co);
      struct method {
        const char* name;
        owner_sets sets;
        bool polygons;
      };
      const method methods[] = {{"random", evaluate_owner_sets(polys, random, co), true},
                                {"slices", evaluate_owner_sets(polys, slices, co), true},
                                {"k-means", km, false},
                                {"CAMP", camp, false}};
      for (const auto& m : methods) {
        // Measured: render each node's set (polygon baselines with depth, sets with masks).
        double slowest = 0.0, sent_ms = 0.0;
        std::size_t bytes = 0;
        for (std::uint32_t node = 0; node < co.nodes; ++node) {
          std::vector<std::uint32_t> own;
          std::vector<std::array<std::uint32_t, 3>> others;
          if (m.polygons) {
            for (std::uint32_t f = 0; f < mesh.faces.size(); ++f)
              if (m.sets.set_of[f] == node) own.push_back(f);
          } else {
            for (std::uint32_t f = 0; f < mesh.faces.size(); ++f)
              if (m.sets.set_of[p.fragments.fragment_of_face[f]] == node) own.push_back(f);
            for (std::size_t k = 0; k < masks.masks.size(); ++k)
              if (m.sets.set_of[k] != node) others.insert(others.end(), masks.masks[k].triangles.begin(), masks.masks[k].triangles.end());
          }
          const auto own_set = r.scene_faces(own);
          std::size_t b = 0;
          if (m.polygons) {
            depth_image depth;
            const auto color = r.render_with_depth(cam, *own_set, depth);
            b = encode_color_depth(color, depth).bytes.size();
          } else {
            const auto mask_set = r.mask_triangles(mesh.vertices, others);
            b = encode_active_pixels(r.render_agent(cam, *own_set, mask_set.get())).bytes.size();
          }
          const double rt = r.last_timing().draw + r.last_timing().readback;
          slowest = std::max(slowest, rt + double(b) / bytes_per_ms);
          sent_ms += double(b) / bytes_per_ms;
          bytes += b;
        }
        const double measured = std::max(slowest, sent_ms);
        const double expected = expected_frame_time(m.sets, m.sets); // steady view: frame f-1 = frame f
        const double mean_load = std::accumulate(m.sets.load_ms.begin(), m.sets.load_ms.end(), 0.0) / co.nodes;
        const std::size_t fps = std::accumulate(m.sets.footprint.begin(), m.sets.footprint.end(), std::size_t{0});
        std::printf("%-10s %2u %-9s %9.2f %9.2f %6zu %10.2f %10.2f %9zu %11s\n", name.c_str(), co.nodes, m.name,
                    m.sets.max_load_ms, mean_load, fps, expected, measured, bytes,
                    m.polygons ? "-" : std::to_string(m.sets.locality_violations).c_str());
        std::fflush(stdout);
        results.push_back({{"mesh", name}, {"agents", co.nodes}, {"method", m.name}, {"max_load_ms", m.sets.max_load_ms},
                           {"mean_load_ms", mean_load}, {"footprint_cells", fps}, {"expected_frame_ms", expected},
                           {"measured_frame_ms", measured}, {"bytes", bytes}, {"moves", m.sets.moves},
                           {"locality_violations", m.sets.locality_violations}, {"face_ms", face_ms}, {"cell_ms", cell_ms}});
      }
    }
  }
  if (!json_file.empty() && !bench::write_json(json_file, results)) return 1;
  return 0;
}
