// CPU ray casting with Embree 3 against the GL renderer (issue 27's alternative to weigh): one
// primary ray per pixel, shaded as the GL renderer shades (smooth vertex normals, two-sided
// headlight), beside the GL full-detail reference drawn in the same process from the same orbit
// cameras. One thread each (run with LP_NUM_THREADS=1). Prints a row per mesh, writes JSON.
//
//   build/bench/raycast/ecove_bench_raycast --meshes dragon.ply,data/large/dragon-x16.ply --frames 8
#include <embree3/rtcore.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"
#include "render/camera.hpp"
#include "render/compare_images.hpp"
#include "render/egl_context.hpp"
#include "render/gl_renderer.hpp"

using namespace ecove;
namespace fs = std::filesystem;

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// One Embree scene of the mesh's triangles in render space.
struct ray_scene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  double build_ms = 0.0;
  ray_scene(const geometry::triangle_mesh& m, const render::bounding_sphere& b, const char* config, RTCBuildQuality quality) {
    device = rtcNewDevice(config);
    if (!device) throw std::runtime_error(std::string("rtcNewDevice(\"") + config + "\") failed");
    scene = rtcNewScene(device);
    rtcSetSceneBuildQuality(scene, quality);
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                          m.vertices.size()));
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
      const glm::vec3 p = render::render_space_f(b, m.vertices[i]);
      v[3 * i] = p.x, v[3 * i + 1] = p.y, v[3 * i + 2] = p.z;
    }
    auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                             m.faces.size()));
    for (std::size_t f = 0; f < m.faces.size(); ++f)
      for (int k = 0; k < 3; ++k) t[3 * f + k] = m.faces[f][k];
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    const auto t0 = std::chrono::steady_clock::now();
    rtcCommitScene(scene); // the BVH build
    build_ms = ms_since(t0);
    if (rtcGetDeviceError(device) != RTC_ERROR_NONE) throw std::runtime_error("Embree failed to build the scene");
  }
  ~ray_scene() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }
  ray_scene(const ray_scene&) = delete;
  ray_scene& operator=(const ray_scene&) = delete;
};

/// The image GL's fragment_plain would give: per pixel, the nearest hit's interpolated normal,
/// lit by a two-sided headlight; background (0, 0, 0, 0). Rays in packets of 8 (2 x 4 pixels).
render::rgba_image cast(const ray_scene& s, const geometry::triangle_mesh& m, const std::vector<glm::vec3>& normals,
                        const render::camera& cam, int width, int height) {
  render::rgba_image out{width, height, std::vector<std::uint8_t>(std::size_t(width) * height * 4, 0)};
  const glm::mat4 inv = glm::inverse(cam.projection * cam.view);
  const glm::vec3 eye = glm::vec3(glm::inverse(cam.view)[3]);
  const glm::mat3 to_view(cam.view);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  alignas(32) RTCRayHit8 rh;
  alignas(32) int valid[8];
  for (int y0 = 0; y0 < height; y0 += 2)
    for (int x0 = 0; x0 < width; x0 += 4) {
      for (int k = 0; k < 8; ++k) {
        const int x = x0 + (k & 3), y = y0 + (k >> 2);
        valid[k] = x < width && y < height ? -1 : 0;
        // Pixel centre on the plane of window depth 0.5, then the ray from the eye through it.
        const glm::vec4 ndc(2.0f * (float(x) + 0.5f) / float(width) - 1.0f, 1.0f - 2.0f * (float(y) + 0.5f) / float(height), 0.5f, 1.0f);
        glm::vec4 p = inv * ndc;
        const glm::vec3 d = glm::normalize(glm::vec3(p) / p.w - eye);
        rh.ray.org_x[k] = eye.x, rh.ray.org_y[k] = eye.y, rh.ray.org_z[k] = eye.z;
        rh.ray.dir_x[k] = d.x, rh.ray.dir_y[k] = d.y, rh.ray.dir_z[k] = d.z;
        rh.ray.tnear[k] = 0.0f;
        rh.ray.tfar[k] = INFINITY;
        rh.ray.mask[k] = 0xffffffffu;
        rh.ray.flags[k] = 0;
        rh.ray.time[k] = 0.0f;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect8(valid, s.scene, &context, &rh);
      for (int k = 0; k < 8; ++k) {
        if (!valid[k] || rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
        const auto& f = m.faces[rh.hit.primID[k]];
        const float u = rh.hit.u[k], v = rh.hit.v[k];
        const glm::vec3 n = to_view * ((1.0f - u - v) * normals[f[0]] + u * normals[f[1]] + v * normals[f[2]]);
        const float light = std::abs(glm::normalize(n).z);
        const glm::vec3 c = glm::vec3(0.86f, 0.80f, 0.70f) * (0.18f + 0.82f * light);
        std::uint8_t* px = out.at(x0 + (k & 3), y0 + (k >> 2));
        for (int i = 0; i < 3; ++i) px[i] = static_cast<std::uint8_t>(std::lround(std::clamp(c[i], 0.0f, 1.0f) * 255.0f));
        px[3] = 255;
      }
    }
  return out;
}

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"Embree 3 ray casting against the GL renderer's full-detail reference, one thread each"};
  std::string meshes = "dragon.ply", json_file, png_dir, quality = "high", cull = "back";
  int frames = 8, width = 1024, height = 768;
  double pitch = 15.0;
  app.add_option("--meshes", meshes, "Comma-separated meshes: paths, or names in the mesh folder")->capture_default_str();
  app.add_option("--frames", frames, "Orbit frames; frame f from yaw 360 f / N")->capture_default_str()->check(CLI::Range(1, 3600));
  app.add_option("--width", width)->capture_default_str()->check(CLI::Range(8, 8192));
  app.add_option("--height", height)->capture_default_str()->check(CLI::Range(8, 8192));
  app.add_option("--pitch", pitch, "Degrees, as ecove render's --pitch")->capture_default_str();
  app.add_option("--quality", quality, "Embree's BVH build quality")->check(CLI::IsMember({"low", "medium", "high"}))->capture_default_str();
  app.add_option("--cull", cull, "GL's back-face culling (a ray finds the nearest face either way: the same image on a closed mesh)")
      ->check(CLI::IsMember({"none", "back"}))
      ->capture_default_str();
  app.add_option("--json", json_file, "Write the rows here");
  app.add_option("--png", png_dir, "Write each mesh's first ray-cast frame, its GL reference and their difference here");
  CLI11_PARSE(app, argc, argv);
  const RTCBuildQuality q = quality == "low" ? RTC_BUILD_QUALITY_LOW : quality == "medium" ? RTC_BUILD_QUALITY_MEDIUM : RTC_BUILD_QUALITY_HIGH;

  render::egl_context context; // current on this thread for every gl_renderer below
  nlohmann::json rows = nlohmann::json::array();
  std::printf("%-28s %10s %9s %9s %9s %9s %8s %8s %8s\n", "mesh", "faces", "BVH ms", "rays ms", "GL ms", "rays/GL", "differ%",
              ">16 %", "PSNR dB");
  for (const auto& name : bench::split_list(meshes)) {
    fs::path path = name;
    if (!fs::exists(path)) {
      const auto found = geometry::find_mesh(name);
      if (!found) {
        std::fprintf(stderr, "raycast: no mesh %s here or in the mesh folder (ECOVE_MESH_DIR)\n", name.c_str());
        return 1;
      }
      path = *found;
    }
    std::fprintf(stderr, "raycast: %s: reading\n", name.c_str());
    const auto mesh = geometry::read_mesh(path);
    const auto bounds = render::bounds_of(mesh);
    const auto normals = render::smooth_vertex_normals(mesh);
    std::fprintf(stderr, "raycast: %s: building the BVH (%zu faces)\n", name.c_str(), mesh.faces.size());
    ray_scene rays(mesh, bounds, "threads=1", q);
    render::gl_renderer gl(width, height);
    gl.set_scene(mesh, normals, bounds);
    gl.set_cull(cull == "back");
    std::vector<double> ray_ms, gl_ms, differ, wrong, psnr;
    for (int f = 0; f < frames; ++f) {
      const auto cam = render::orbit_camera(bounds, 360.0 * f / frames, pitch, double(width) / height);
      const auto t0 = std::chrono::steady_clock::now();
      const auto reference = gl.render_reference(cam); // draw, finish and read back
      gl_ms.push_back(ms_since(t0));
      const auto t1 = std::chrono::steady_clock::now();
      const auto image = cast(rays, mesh, normals, cam, width, height);
      ray_ms.push_back(ms_since(t1));
      const auto d = render::compare_images(reference, image);
      differ.push_back(d.mismatched_share);
      wrong.push_back(double(d.visibly_wrong) / double(d.pixels));
      psnr.push_back(d.psnr_db);
      if (f == 0 && !png_dir.empty()) {
        fs::create_directories(png_dir);
        const std::string stem = fs::path(name).stem().string();
        render::write_png(fs::path(png_dir) / (stem + "_rays.png"), image);
        render::write_png(fs::path(png_dir) / (stem + "_gl.png"), reference);
        render::write_png(fs::path(png_dir) / (stem + "_diff.png"), render::difference_image(reference, image));
      }
      std::fprintf(stderr, "raycast: %s: frame %d/%d: rays %.1f ms, GL %.1f ms\n", name.c_str(), f + 1, frames, ray_ms.back(),
                   gl_ms.back());
    }
    const double r = bench::median(ray_ms), g = bench::median(gl_ms);
    std::printf("%-28s %10zu %9.0f %9.1f %9.1f %9.2f %8.3f %8.3f %8.1f\n", name.c_str(), mesh.faces.size(), rays.build_ms, r, g, r / g,
                100 * bench::median(differ), 100 * bench::median(wrong), bench::median(psnr));
    rows.push_back({{"mesh", name}, {"faces", mesh.faces.size()}, {"frames", frames}, {"size", std::to_string(width) + "x" + std::to_string(height)},
                    {"quality", quality}, {"cull", cull}, {"renderer", context.renderer()}, {"bvh_build_ms", rays.build_ms}, {"rays_ms", ray_ms}, {"gl_ms", gl_ms},
                    {"rays_ms_median", r}, {"gl_ms_median", g}, {"mismatched_share", differ}, {"visibly_wrong_share", wrong}});
  }
  std::printf("(%s; one thread each: Embree threads=1, llvmpipe LP_NUM_THREADS as set; medians over the frames; GL: draw, "
              "finish and read back; pixels of the rays' image against GL's)\n", context.renderer().c_str());
  if (!json_file.empty() && !bench::write_json(json_file, rows)) return 1;
  return 0;
}
