#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include <glm/geometric.hpp>
#include <glm/mat4x4.hpp>
#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>

#include "actors/cluster_config.hpp"
#include "actors/view_schedule.hpp"
#include "render/camera.hpp"
#include "render/gl_renderer.hpp"
#include "cad_shapes.hpp"
#include "egl_test_context.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::render;

namespace {

/// Where a render-space point lands, in normalized device coordinates (y up).
glm::dvec2 ndc_of(const camera& cam, const glm::dvec3& p) {
  const glm::dvec4 c = glm::dmat4(cam.projection) * glm::dmat4(cam.view) * glm::dvec4(p, 1.0);
  return {c.x / c.w, c.y / c.w};
}

/// The eye in render space: the view matrix's inverse applied to the origin.
glm::dvec3 eye_of(const camera& cam) { return glm::dvec3(glm::inverse(glm::dmat4(cam.view)) * glm::dvec4(0, 0, 0, 1)); }

} // namespace

TEST_CASE("fit_distance: the bounding sphere's outline ends at the margin, by brute force over the sphere", "[render]") {
  // 40,000 points spread over the unit sphere, projected: the largest |x| and |y| in NDC are what
  // the sphere takes of the image; the margin leaves 1 - 2 x 0.03 = 0.94 of each half.
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  std::vector<glm::dvec3> sphere(40000);
  for (auto& p : sphere) p = glm::normalize(glm::dvec3(g(rng), g(rng), g(rng)));
  for (const double fov : {20.0, 40.0, 90.0})
    for (const double aspect : {4.0 / 3.0, 1.0, 0.5, 16.0 / 9.0})
      for (const double pitch : {-60.0, 0.0, 20.0}) {
        INFO("fov " << fov << ", aspect " << aspect << ", pitch " << pitch);
        const double d = fit_distance(fov, aspect);
        const camera cam = orbit_camera({}, 30.0, pitch, aspect, d, {fov, up_axis::pos_y});
        double x = 0, y = 0;
        for (const auto& p : sphere) {
          const glm::dvec2 n = ndc_of(cam, p);
          x = std::max(x, std::abs(n.x));
          y = std::max(y, std::abs(n.y));
        }
        CHECK(std::max(x, y) <= 1.0 - 2 * fit_margin + 1e-6);
        // Tight: the limiting axis (the height unless the image is portrait) reaches the margin.
        CHECK((aspect >= 1.0 ? y : x) > 1.0 - 2 * fit_margin - 2e-3);
      }
  // At the defaults (40 degrees, 4:3) the eye is 3.09 radii away.
  CHECK(fit_distance(40.0, 4.0 / 3.0) == Approx(3.0892).epsilon(1e-4));
}

TEST_CASE("orbit_camera: the up axis points up in every frame, yaw turns about it, pitch rises towards it", "[render]") {
  const std::pair<up_axis, glm::dvec3> axes[] = {{up_axis::pos_y, {0, 1, 0}}, {up_axis::pos_z, {0, 0, 1}}, {up_axis::pos_x, {1, 0, 0}},
                                                 {up_axis::neg_y, {0, -1, 0}}, {up_axis::neg_z, {0, 0, -1}}, {up_axis::neg_x, {-1, 0, 0}}};
  for (const auto& [axis, up] : axes)
    for (const double yaw : {0.0, 45.0, 170.0, 300.0})
      for (const double pitch : {-50.0, 0.0, 35.0}) {
        INFO(name_of(axis) << ", yaw " << yaw << ", pitch " << pitch);
        const camera cam = orbit_camera({}, yaw, pitch, 4.0 / 3.0, 3.0, {40.0, axis});
        const glm::dvec3 eye = eye_of(cam);
        CHECK(glm::length(eye) == Approx(3.0));
        CHECK(glm::dot(eye, up) == Approx(3.0 * std::sin(glm::radians(pitch))).margin(1e-9)); // pitch towards up
        const glm::dvec2 top = ndc_of(cam, 0.5 * up);
        CHECK(top.y > 0.1);                  // up is up in the image
        CHECK(top.x == Approx(0.0).margin(1e-9)); // and straight above the centre
      }
  // Yaw turns about the axis: +z up, yaw 90 is a quarter turn of yaw 0's eye about z.
  const glm::dvec3 e0 = eye_of(orbit_camera({}, 0.0, 0.0, 1.0, 3.0, {40.0, up_axis::pos_z}));
  const glm::dvec3 e90 = eye_of(orbit_camera({}, 90.0, 0.0, 1.0, 3.0, {40.0, up_axis::pos_z}));
  CHECK(e0.z == Approx(0.0).margin(1e-12));
  CHECK(glm::dot(e0, e90) == Approx(0.0).margin(1e-9));
  CHECK(glm::cross(e0, e90).z > 0.0); // counter-clockwise seen from above, as +y up turns about +y
  CHECK(e0.y < -2.9);                 // +z up: yaw 0 is the CAD front view, from -y
  // +y up is the orbit it always was: yaw 0, pitch 0 looks from +z.
  CHECK(eye_of(orbit_camera({}, 0.0, 0.0, 1.0, 2.5)).z == Approx(2.5));
}

TEST_CASE("default view: every suite mesh and CAD-like shape stays inside the image's outer 2%, over the whole orbit",
          "[render]") {
  // The defaults of both `ecove render` and `ecove cluster` (one set: cluster_config's).
  const actors::cluster_config c;
  const actors::view_spec home = actors::home_view(c);
  REQUIRE(c.distance == 0.0); // zoom to fit
  auto& egl = testing::egl_test_context();
  (void)egl;
  std::vector<testing::named_shape> meshes = testing::cad_shapes();
  for (const char* name : {"bunny.ply", "dragon.ply", "horse.ply", "igea.ply", "armadillo.off", "fandisk.obj", "rocker_arm.obj",
                           "blade.off", "torus.stl", "bunny_low.obj", "cube_shuffled.off", "corner_with_hole.off",
                           "two_triangles.off"}) {
    const auto* m = testing::need_mesh(name, "the framing of every suite mesh");
    if (!m) return;
    meshes.push_back({name, *m});
  }
  for (const bool portrait : {false, true}) {
    const int w = portrait ? c.height : c.width, h = portrait ? c.width : c.height;
    const double distance = portrait ? fit_distance(c.fov, double(w) / h) : home.distance;
    gl_renderer gl(w, h);
    const int bx = int(std::ceil(0.02 * w)), by = int(std::ceil(0.02 * h)); // the outer 2%
    for (const auto& [name, mesh] : meshes) {
      if (portrait && mesh.faces.size() > 100000) continue; // the tall image once, on the small ones
      INFO(name << (portrait ? ", portrait" : ""));
      const bounding_sphere b = bounds_of(mesh);
      gl.set_scene(mesh, b);
      gl.set_cull(false); // what is covered does not depend on it
      int widest = 0, tallest = 0, border_pixels = 0;
      for (std::uint64_t f = 0; f < c.frames; ++f) {
        const double yaw = home.yaw + 360.0 * double(f) / double(c.frames);
        const rgba_image img = gl.render_reference(orbit_camera(b, yaw, home.pitch, double(w) / h, distance, c.lens()));
        int x0 = w, x1 = -1, y0 = h, y1 = -1;
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x)
            if (img.at(x, y)[3] != alpha_empty) {
              x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
              if (x < bx || x >= w - bx || y < by || y >= h - by) ++border_pixels;
            }
        widest = std::max(widest, x1 - x0 + 1);
        tallest = std::max(tallest, y1 - y0 + 1);
      }
      CHECK(border_pixels == 0);
      // Fitted, not lost in the distance: in some frame the model spans at least half of what its
      // bounding sphere's outline does (94% of the image's shorter side).
      CHECK(double(std::max(widest, tallest)) > 0.5 * (1.0 - 2 * fit_margin) * std::min(w, h));
    }
  }
}
