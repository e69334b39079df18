// Occlusion culling (issue 27): the depth pyramid and the clusters' depth bounds against brute
// force, and agent_scene's two-pass render against the one-pass render, pixel for pixel.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "geometry/build_clusters.hpp"
#include "geometry/complement_mask.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/mesh_closure.hpp"
#include "render/agent_scene.hpp"
#include "render/compare_images.hpp"
#include "render/cull_clusters.hpp"
#include "render/depth_pyramid.hpp"
#include "render/gl_renderer.hpp"
#include "egl_test_context.hpp"
#include "median_split.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::render;

namespace {

using tri = std::array<std::uint32_t, 3>;

/// Depth over a w x h image: a few planes and blobs, background (0) around them, as a region's
/// read-back (rows from the bottom).
std::vector<float> synthetic_depth(int w, int h, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.05f, 0.95f);
  std::vector<float> d(static_cast<std::size_t>(w) * h, 0.0f);
  for (int k = 0; k < 6; ++k) {
    const float cx = u(rng) * w, cy = u(rng) * h, r = u(rng) * 0.3f * w, base = u(rng), slope = (u(rng) - 0.5f) * 0.01f;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) < r * r) {
          float& p = d[static_cast<std::size_t>(y) * w + x];
          p = std::max(p, std::clamp(base + slope * (x - cx), 0.01f, 1.0f)); // nearer wins (reversed)
        }
  }
  return d;
}

} // namespace

TEST_CASE("depth_pyramid: never says hidden where a pixel of the rectangle is farther, brute force", "[render]") {
  std::mt19937 rng(27);
  const int w = 203, h = 117; // not multiples of any texel size
  const pixel_rect region{13, 9, 190, 110};
  const int rw = region.x1 - region.x0, rh = region.y1 - region.y0;
  const auto all = synthetic_depth(rw, rh, rng);
  const depth_pyramid z(w, h, region, all);
  CHECK(z.levels() > 3);
  // The depth of image pixel (x, y), rows from the top; outside the region nothing is drawn
  // there, and nothing will be (the scissor).
  const auto at = [&](int x, int y) { return all[static_cast<std::size_t>(region.y1 - 1 - y) * rw + (x - region.x0)]; };
  std::uniform_int_distribution<int> px(-10, w + 10), py(-10, h + 10), size(1, 90);
  std::uniform_real_distribution<float> depth(0.0f, 1.0f), slope(-0.004f, 0.004f);
  std::size_t hidden = 0, shown = 0;
  for (int k = 0; k < 20000; ++k) {
    const int x0 = px(rng), y0 = py(rng);
    const pixel_rect r{x0, y0, x0 + size(rng), y0 + size(rng)};
    const float nearest = depth(rng);
    depth_bound bound{slope(rng), slope(rng), nearest + 0.3 * (depth(rng) - 0.5)};
    bool brute = false, brute_bounded = false;
    for (int y = std::max(r.y0, region.y0); y < std::min(r.y1, region.y1); ++y)
      for (int x = std::max(r.x0, region.x0); x < std::min(r.x1, region.x1); ++x) {
        brute |= at(x, y) < nearest;
        // The surface's depth at the pixel is at most the bound anywhere inside the pixel.
        brute_bounded |= at(x, y) < std::min<double>(nearest, bound.max_over(x, y, x + 1, y + 1));
      }
    const bool says = z.may_show(r, nearest), says_bounded = z.may_show(r, nearest, bound);
    INFO("rect " << r.x0 << "," << r.y0 << " - " << r.x1 << "," << r.y1 << " nearest " << nearest);
    if (brute) CHECK(says);
    if (brute_bounded) CHECK(says_bounded);
    if (says_bounded) CHECK(says); // the bound only ever tightens
    hidden += !says;
    shown += says;
  }
  // Both answers come up, or the checks above prove nothing.
  CHECK(hidden > 1000);
  CHECK(shown > 1000);
  // Outside the region (scissored away) nothing shows; no texel read beyond the image.
  CHECK_FALSE(z.may_show({0, 0, region.x0 - 2, region.y0 - 2}, 1.0f)); // texels wholly outside it
  CHECK_FALSE(z.may_show({w, h, w + 50, h + 50}, 1.0f));
  // An empty pyramid (nothing read back) hides nothing.
  CHECK(depth_pyramid().may_show({0, 0, 4, 4}, 0.5f));
  CHECK_THROWS(depth_pyramid(w, h, region, std::span<const float>(all.data(), all.size() - 1)));
}

TEST_CASE("cluster_view: no triangle of a cluster is nearer than its box or slab says, bunny and gaea sphere", "[render]") {
  std::vector<std::pair<std::string, geometry::triangle_mesh>> meshes;
  meshes.emplace_back("gaea-24", geometry::gaea_sphere_mesh(24));
  const auto* bunny = testing::need_mesh("bunny.ply", "cluster depth bounds are checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  meshes.emplace_back("bunny", *bunny);
  for (const auto& [name, mesh] : meshes) {
    const auto b = bounds_of(mesh);
    std::vector<glm::vec3> pos;
    for (const auto& v : mesh.vertices) pos.push_back(render_space_f(b, v));
    geometry::cluster_options co;
    co.max_triangles = 64;
    const auto cl = geometry::build_clusters(pos, mesh.faces, co);
    const int w = 320, h = 240;
    std::size_t points = 0, bad_box = 0, bad_slab = 0, bad_rect = 0, slabs = 0, eye_inside = 0;
    double slack = 0.0; // how much tighter the slab is than the box, summed at the points
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (double yaw : {0.0, 75.0, 160.0, 250.0})
      for (double dist : {1.6, 2.5}) {
        const camera cam = orbit_camera(b, yaw, 20.0, double(w) / h, dist);
        const cluster_view v(cam, w, h);
        const glm::dmat4 mvp = glm::dmat4(cam.projection) * glm::dmat4(cam.view);
        for (const auto& c : cl.clusters) {
          const auto nearest = v.nearest_depth(c);
          const auto bound = v.surface_bound(c);
          slabs += bound.has_value();
          eye_inside += c.has_slab() && !bound;
          const pixel_rect r = v.rect(c);
          for (std::uint32_t t = c.first; t < c.first + c.count; ++t)
            for (int k = 0; k < 4; ++k) { // the corners and a point inside
              double a = u(rng), bb = u(rng);
              if (a + bb > 1.0) a = 1.0 - a, bb = 1.0 - bb;
              const glm::dvec3 p0(pos[cl.triangles[t][0]]), p1(pos[cl.triangles[t][1]]), p2(pos[cl.triangles[t][2]]);
              const glm::dvec3 p = k == 0 ? p0 : k == 1 ? p1 : k == 2 ? p2 : p0 + a * (p1 - p0) + bb * (p2 - p0);
              const glm::dvec4 q = mvp * glm::dvec4(p, 1.0);
              if (q.w <= cam.near_plane) continue;
              const double x = (q.x / q.w + 1.0) * 0.5 * w, y = (1.0 - q.y / q.w) * 0.5 * h, d = q.z / q.w;
              ++points;
              if (nearest) bad_box += d > *nearest;
              if (bound) {
                const double most = bound->max_over(x, y, x, y) * (1.0 + 1e-6);
                bad_slab += d > most + 1e-7;
                if (nearest) slack += std::max(0.0, double(*nearest) - most);
              }
              if (x >= 0 && x < w && y >= 0 && y < h) bad_rect += x < r.x0 || x > r.x1 || y < r.y0 || y > r.y1;
            }
        }
      }
    INFO(name << ": " << points << " points, " << slabs << " slab bounds, eye inside a slab " << eye_inside);
    CHECK(points > 10000);
    CHECK(bad_box == 0);
    CHECK(bad_slab == 0);
    CHECK(bad_rect == 0);
    CHECK(slabs > cl.clusters.size()); // most clusters, from most views
    CHECK(slack > 0.0);                // the slab is tighter somewhere, or it need not exist
  }
}

namespace {

camera look_camera(glm::dvec3 eye, glm::dvec3 at, double aspect, double near_r, double far_r) {
  camera c;
  c.near_plane = near_r;
  c.far_plane = far_r;
  c.view = glm::mat4(glm::lookAt(eye, at, glm::dvec3(0, 1, 0)));
  c.projection = glm::mat4(glm::perspectiveRH_ZO(glm::radians(60.0), aspect, c.far_plane, c.near_plane));
  return c;
}

/// 24 cameras in the order rendered: an orbit in 10-degree steps (last frame's clusters are a
/// good first pass), then jumps (they are not): other pitches, the far side, close up, from
/// inside the bounding sphere and with most of the mesh behind the eye.
std::vector<camera> cameras(const bounding_sphere& b, double aspect) {
  std::vector<camera> out;
  for (int k = 0; k < 12; ++k) out.push_back(orbit_camera(b, 10.0 * k + 3.0, 15.0, aspect));
  for (const auto& [yaw, pitch] : std::vector<std::pair<double, double>>{{200, -30}, {20, 60}, {290, 5}, {110, -60}, {160, 30}, {330, -10}})
    out.push_back(orbit_camera(b, yaw, pitch, aspect));
  out.push_back(orbit_camera(b, 45.0, 10.0, aspect, 1.3)); // close: the mesh fills the frame
  out.push_back(orbit_camera(b, 225.0, -20.0, aspect, 1.3));
  out.push_back(look_camera({1.15, 0.1, 0.2}, {0.2, -0.3, 0.0}, aspect, 0.01, 4.0));
  out.push_back(look_camera({-0.4, 1.1, 0.5}, {0.3, 0.0, -0.2}, aspect, 0.01, 4.0));
  out.push_back(look_camera({0.2, 0.1, 0.3}, {-1.0, 0.0, 0.0}, aspect, 0.01, 4.0)); // inside the bounding sphere
  out.push_back(look_camera({0.0, 0.0, 0.9}, {0.0, 0.0, 2.0}, aspect, 0.01, 4.0));  // most of it behind the eye
  return out;
}

std::size_t differing(const rgba_image& a, const rgba_image& b) { return compare_images(a, b).mismatched; }

struct totals {
  std::size_t frames = 0, own_on = 0, own_off = 0, culled = 0, differ = 0, owned_pixels = 0;
};

/// Renders the cameras with occlusion culling and without, one agent per half, and adds up.
/// Meshes above 200,000 faces (the dragon) take one half, with the scissor, to keep the suite quick.
void compare_on_off(const std::string& name, const geometry::triangle_mesh& mesh, bool cull, bool ccw, totals& t) {
  const bool large = mesh.faces.size() > 200000;
  const int w = 256, h = 192;
  const auto b = bounds_of(mesh);
  std::vector<glm::vec3> pos;
  for (const auto& v : mesh.vertices) pos.push_back(render_space_f(b, v));
  const auto cams = cameras(b, double(w) / h);
  gl_renderer r(w, h);
  r.set_scene(mesh, b);
  r.set_cull(cull, ccw);
  for (int half : {0, 1}) {
    if (large && half == 1) break;
    const auto sp = testing::split_at_median_x(mesh, half);
    if (sp.own.empty()) continue;
    struct kind {
      std::string name;
      std::vector<glm::dvec3> vertices;
      std::vector<tri> triangles;
    };
    std::vector<kind> kinds{{"exact masks", mesh.vertices, sp.others}};
    if (!sp.others.empty()) {
      const auto c = geometry::build_complement_mask(mesh, sp.owned, geometry::complement_options{});
      kinds.push_back({"complement masks", c.vertices, c.triangles});
    }
    for (const auto& k : kinds)
      for (bool scissor : {true, false}) {
        if (large && !scissor) continue;
        agent_scene_options o;
        o.cull_back = cull;
        o.front_ccw = ccw;
        o.scissor = scissor;
        o.clusters.max_triangles = 64;
        agent_scene_options on = o;
        on.occlusion = true;
        agent_scene with(r, pos, sp.own, k.vertices, k.triangles, b, on);
        agent_scene without(r, pos, sp.own, k.vertices, k.triangles, b, o);
        for (std::size_t c = 0; c < cams.size(); ++c) {
          INFO(name << ", half " << half << ", " << k.name << ", cull " << (cull ? "back" : "none") << ", scissor " << scissor
                    << ", camera " << c);
          const auto a = with.render(cams[c]);
          const auto p = without.render(cams[c]);
          const std::size_t d = differing(a, p);
          CHECK(d == 0);
          t.differ += d;
          t.own_on += with.last_counts().own;
          t.own_off += without.last_counts().own;
          t.culled += with.last_counts().culled_occlusion;
          ++t.frames;
          for (std::size_t i = 3; i < p.pixels.size(); i += 4) t.owned_pixels += p.pixels[i] == alpha_owned;
        }
        // Classical sort-last: the own half only, color and depth.
        if (!scissor || k.name != "exact masks" || large) continue;
        agent_scene with_c(r, pos, sp.own, {}, {}, b, on);
        agent_scene without_c(r, pos, sp.own, {}, {}, b, o);
        for (std::size_t c = 0; c < cams.size(); ++c) {
          INFO(name << ", half " << half << ", classic, cull " << (cull ? "back" : "none") << ", camera " << c);
          depth_image da, dp;
          const auto a = with_c.render_with_depth(cams[c], da);
          const auto p = without_c.render_with_depth(cams[c], dp);
          CHECK(differing(a, p) == 0);
          CHECK(da.depth == dp.depth);
          t.culled += with_c.last_counts().culled_occlusion;
        }
      }
  }
}

} // namespace

TEST_CASE("agent_scene: occlusion culling changes no pixel, every suite mesh from 24 cameras", "[render]") {
  testing::egl_test_context();
  std::vector<std::pair<std::string, geometry::triangle_mesh>> meshes;
  meshes.emplace_back("gaea-24", geometry::gaea_sphere_mesh(24));
  for (const char* name : {"bunny.ply", "bunny_low.obj", "dragon.ply", "armadillo.off", "horse.ply", "igea.ply", "blade.off",
                           "fandisk.obj", "rocker_arm.obj", "torus.stl", "cube_quads.off", "cube_shuffled.off",
                           "corner_with_hole.off", "two_triangles.off"}) {
    const auto* m = testing::need_mesh(name, "occlusion culling is checked on every suite mesh");
    REQUIRE(m != nullptr);
    meshes.emplace_back(name, *m);
  }
  totals all;
  for (const auto& [name, mesh] : meshes) {
    const auto closure = geometry::measure_closure(mesh);
    const bool ccw = closure.signed_volume >= 0.0;
    totals t;
    compare_on_off(name, mesh, false, ccw, t); // cull = none: back faces show through any hole
    if (closure.closed()) compare_on_off(name, mesh, true, ccw, t);
    WARN(name << ": " << t.frames << " frames, own triangles drawn " << t.own_on << " of " << t.own_off << " ("
              << (t.own_off ? 100.0 * double(t.own_on) / double(t.own_off) : 0.0) << "%), clusters culled by occlusion "
              << t.culled);
    all.frames += t.frames;
    all.own_on += t.own_on;
    all.own_off += t.own_off;
    all.culled += t.culled;
    all.owned_pixels += t.owned_pixels;
    all.differ += t.differ;
  }
  CHECK(all.differ == 0);
  // Culling must have skipped a good share, or the comparison proves little.
  CHECK(all.culled > 1000);
  CHECK(double(all.own_on) < 0.9 * double(all.own_off));
  CHECK(all.owned_pixels > 100000);
}
