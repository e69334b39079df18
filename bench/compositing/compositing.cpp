// Per frame, side by side: what the depth-free jigsaw and classical sort-last send, read back
// and composite, for P agents, against one frame's memcpy (the compositor's bandwidth floor),
// and whether LZ4 on top of the active-pixel runs pays for itself on a 1 Gbit/s LAN.
//
//   build/bench/compositing/ecove_bench_compositing [--meshes bunny.ply,dragon.ply] [--agents 2,4,8]
//       [--frames 5] [--width 1024 --height 768] [--json FILE]
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <lz4.h>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/slice_owners.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/egl_context.hpp"
#include "render/gl_renderer.hpp"

using namespace ecove;
using namespace ecove::render;
using clock_type = std::chrono::steady_clock;

namespace {

double ms_since(clock_type::time_point t0) {
  return std::chrono::duration<double, std::milli>(clock_type::now() - t0).count();
}

// Median over `reps` runs of f(), in ms.
template <class F> double time_ms(int reps, F&& f) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = clock_type::now();
    f();
    t.push_back(ms_since(t0));
  }
  return bench::median(t);
}

struct lz4_result {
  std::size_t bytes = 0;
  double compress_ms = 0, decompress_ms = 0;
};

lz4_result lz4_all(const std::vector<encoded_sub_image>& parts) {
  lz4_result r;
  for (const auto& p : parts) {
    std::vector<char> out(LZ4_compressBound(static_cast<int>(p.bytes.size())));
    int n = 0;
    r.compress_ms += time_ms(3, [&] {
      n = LZ4_compress_default(reinterpret_cast<const char*>(p.bytes.data()), out.data(), static_cast<int>(p.bytes.size()),
                               static_cast<int>(out.size()));
    });
    std::vector<char> back(p.bytes.size());
    r.decompress_ms += time_ms(3, [&] { LZ4_decompress_safe(out.data(), back.data(), n, static_cast<int>(back.size())); });
    r.bytes += static_cast<std::size_t>(n);
  }
  return r;
}

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"jigsaw vs classical sort-last: bytes, readback, composite, memcpy floor, LZ4"};
  std::string meshes = "bunny.ply,dragon.ply", agents_list = "2,4,8", json_file;
  int frames = 5, width = 1024, height = 768;
  app.add_option("--meshes", meshes)->capture_default_str();
  app.add_option("--agents", agents_list)->capture_default_str();
  app.add_option("--frames", frames)->capture_default_str();
  app.add_option("--width", width)->capture_default_str();
  app.add_option("--height", height)->capture_default_str();
  app.add_option("--json", json_file);
  CLI11_PARSE(app, argc, argv);

  egl_context context;
  gl_renderer r(width, height);
  const std::size_t frame_bytes = std::size_t(width) * height * 4;
  std::vector<std::uint8_t> src(frame_bytes, 7), dst(frame_bytes);
  const double memcpy_ms = time_ms(21, [&] {
    std::memcpy(dst.data(), src.data(), frame_bytes);
    asm volatile("" ::"r"(dst.data()) : "memory");
  });
  std::printf("%s, %dx%d; one frame's memcpy (%zu bytes): %.3f ms\n", context.renderer().c_str(), width, height,
              frame_bytes, memcpy_ms);
  std::printf("%-10s %2s %-8s %10s %8s %9s %9s %8s %8s %9s %9s %10s %9s\n", "mesh", "P", "mode", "bytes", "x classic",
              "readback", "encode", "CMP ms", "x memcpy", "lz4 bytes", "lz4 ms", "pays@1Gb?", "mismatch");
  nlohmann::json results = nlohmann::json::array();
  for (const auto& name : bench::split_list(meshes)) {
    const auto path = geometry::find_mesh(name);
    if (!path) {
      std::fprintf(stderr, "%s: not in the mesh folder\n", name.c_str());
      return 1;
    }
    const auto mesh = geometry::read_mesh(*path);
    const auto bounds = bounds_of(mesh);
    r.set_scene(mesh, bounds);
    geometry::partition_options o;
    o.schema = geometry::gaea_schema::uniform(3);
    o.weeding = geometry::weeding_options{};
    const auto p = geometry::partition_mesh(mesh, o);
    std::vector<glm::dvec3> centroid(p.fragments.count(), glm::dvec3(0.0));
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      const auto& t = mesh.faces[f];
      centroid[p.fragments.fragment_of_face[f]] +=
          (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / (3.0 * p.fragments.fragment_size[p.fragments.fragment_of_face[f]]);
    }
    for (const auto& ps : bench::split_list(agents_list)) {
      const auto agents = static_cast<std::uint32_t>(std::stoul(ps));
      const auto owner = geometry::slice_owners(centroid, p.fragments.fragment_size, agents, 0);
      std::vector<std::uint32_t> face_owner(mesh.faces.size());
      for (std::size_t f = 0; f < face_owner.size(); ++f) face_owner[f] = owner[p.fragments.fragment_of_face[f]];
      r.set_owners(face_owner);
      std::vector<std::vector<std::uint32_t>> random_sets(agents);
      std::mt19937 rng(1);
      for (std::uint32_t f = 0; f < mesh.faces.size(); ++f) random_sets[rng() % agents].push_back(f);
      std::vector<std::shared_ptr<gl_renderer::triangle_set>> sets;
      for (const auto& s : random_sets) sets.push_back(r.scene_faces(s));

      for (const char* mode : {"jigsaw", "classic"}) {
        std::vector<double> bytes, readback, encode, cmp, lz4b, lz4t, mism;
        for (int f = 0; f < frames; ++f) {
          const camera cam = orbit_camera(bounds, 360.0 * f / frames, 15.0, double(width) / height);
          std::vector<encoded_sub_image> parts;
          double rb = 0, enc = 0;
          for (std::uint32_t a = 0; a < agents; ++a) {
            depth_image depth;
            const rgba_image color = std::string(mode) == "jigsaw" ? r.render_agent_exact(cam, a)
                                                                   : r.render_with_depth(cam, *sets[a], depth);
            rb = std::max(rb, r.last_timing().readback);
            const auto t0 = clock_type::now();
            parts.push_back(std::string(mode) == "jigsaw" ? encode_active_pixels(color) : encode_color_depth(color, depth));
            enc += ms_since(t0);
          }
          std::size_t b = 0;
          for (const auto& part : parts) b += part.bytes.size();
          rgba_image frame;
          cmp.push_back(time_ms(5, [&] {
            frame = std::string(mode) == "jigsaw" ? composite_jigsaw(parts) : composite_depth(parts);
          }));
          mism.push_back(double(compare_images(r.render_reference(cam), frame).mismatched));
          const auto z = lz4_all(parts);
          bytes.push_back(double(b));
          readback.push_back(rb);
          encode.push_back(enc);
          lz4b.push_back(double(z.bytes));
          lz4t.push_back(z.compress_ms + z.decompress_ms);
        }
        const double B = bench::median(bytes), Z = bench::median(lz4b), T = bench::median(lz4t);
        // LZ4 pays when the transfer time it saves at 125 MB/s exceeds its own cost.
        const double saved_ms = (B - Z) / 125e6 * 1e3;
        results.push_back({{"mesh", name}, {"agents", agents}, {"mode", mode}, {"bytes", B}, {"readback_ms", bench::median(readback)},
                           {"encode_ms", bench::median(encode)}, {"composite_ms", bench::median(cmp)},
                           {"memcpy_ms", memcpy_ms}, {"lz4_bytes", Z}, {"lz4_ms", T}, {"lz4_saved_ms_at_1gbit", saved_ms},
                           {"mismatched_pixels", bench::median(mism)}});
      }
      const auto& j = results[results.size() - 2];
      const auto& c = results[results.size() - 1];
      for (const auto* row : {&j, &c}) {
        const auto& x = *row;
        std::printf("%-10s %2u %-8s %10.0f %8.3f %9.2f %9.2f %8.2f %8.2f %9.0f %9.2f %10s %9.0f\n", name.c_str(), agents,
                    x["mode"].get<std::string>().c_str(), x["bytes"].get<double>(),
                    x["bytes"].get<double>() / c["bytes"].get<double>(), x["readback_ms"].get<double>(),
                    x["encode_ms"].get<double>(), x["composite_ms"].get<double>(),
                    x["composite_ms"].get<double>() / memcpy_ms, x["lz4_bytes"].get<double>(), x["lz4_ms"].get<double>(),
                    x["lz4_saved_ms_at_1gbit"].get<double>() > x["lz4_ms"].get<double>() ? "yes" : "no",
                    x["mismatched_pixels"].get<double>());
      }
      std::printf("%-10s %2u target: jigsaw bytes <= 1.25/(2P) = %.3f of classic\n", name.c_str(), agents, 1.25 / (2.0 * agents));
      std::fflush(stdout);
    }
  }
  if (!json_file.empty() && !bench::write_json(json_file, results)) return 1;
  return 0;
}
