#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/matrix.hpp>

#include "geometry/build_clusters.hpp"
#include "geometry/complement_mask.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/mesh_closure.hpp"
#include "render/agent_scene.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/cull_clusters.hpp"
#include "render/encode_active_pixels.hpp"
#include "render/gl_renderer.hpp"
#include "egl_test_context.hpp"
#include "median_split.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::render;

namespace {

using tri = std::array<std::uint32_t, 3>;

std::vector<glm::vec3> centred_positions(const geometry::triangle_mesh& m, const bounding_sphere& b) {
  std::vector<glm::vec3> out;
  out.reserve(m.vertices.size());
  for (const auto& v : m.vertices) out.push_back(render_space_f(b, v));
  return out;
}

// A camera at `eye` looking at `at` (render space: radii from the centre), 60-degree field of
// view, near and far planes given in radii; reversed depth, as camera.hpp's cameras have it.
camera look_camera(const bounding_sphere&, glm::dvec3 eye, glm::dvec3 at, double aspect, double near_r, double far_r) {
  camera c;
  c.near_plane = near_r;
  c.far_plane = far_r;
  c.view = glm::mat4(glm::lookAt(eye, at, glm::dvec3(0, 1, 0)));
  c.projection = glm::mat4(glm::perspectiveRH_ZO(glm::radians(60.0), aspect, c.far_plane, c.near_plane));
  return c;
}

struct view {
  std::string name;
  camera cam;
  glm::dvec3 eye; // where it was put, to check eye_of against
};

// 20 orbit cameras (10 yaws x 2 pitches) and close ones: just outside the surface looking
// across it, one inside the bounding sphere, one with the mesh partly behind the eye.
std::vector<view> views_of(const bounding_sphere& b, double aspect) {
  std::vector<view> out;
  const double r = 1.0; // render space: the bounding sphere is the unit sphere
  for (int k = 0; k < 10; ++k)
    for (double pitch : {-30.0, 25.0}) {
      const double yaw = 36.0 * k + 7.0;
      const double y = glm::radians(yaw), p = glm::radians(pitch);
      const glm::dvec3 eye = 2.5 * r * glm::dvec3(std::sin(y) * std::cos(p), std::sin(p), std::cos(y) * std::cos(p));
      out.push_back({"orbit yaw " + std::to_string(yaw) + " pitch " + std::to_string(pitch), orbit_camera(b, yaw, pitch, aspect), eye});
    }
  const std::vector<std::pair<glm::dvec3, glm::dvec3>> close{
      {{1.15 * r, 0.1 * r, 0.2 * r}, {0.2 * r, -0.3 * r, 0.0}},
      {{-0.4 * r, 1.1 * r, 0.5 * r}, {0.3 * r, 0.0, -0.2 * r}},
      {{0.2 * r, 0.1 * r, 0.3 * r}, {-1.0 * r, 0.0, 0.0}},  // inside the bounding sphere
      {{0.0, 0.0, 0.9 * r}, {0.0, 0.0, 2.0 * r}},           // looking away: most of it behind the eye
  };
  for (std::size_t k = 0; k < close.size(); ++k)
    out.push_back({"close " + std::to_string(k), look_camera(b, close[k].first, close[k].second, aspect, 0.01, 4.0), close[k].first});
  return out;
}

std::set<std::uint32_t> kept_firsts(const std::vector<gl_renderer::triangle_range>& ranges) {
  std::set<std::uint32_t> s;
  for (const auto& r : ranges) s.insert(r.first);
  return s;
}

// (a) brute force: what visible_clusters skips really cannot draw a pixel.
void check_culling_brute_force(const geometry::triangle_mesh& mesh, const char* name, const geometry::cluster_options& co = {}) {
  const auto b = bounds_of(mesh);
  const auto pos = centred_positions(mesh, b);
  const auto cl = geometry::build_clusters(pos, mesh.faces, co);
  const int w = 320, h = 240;
  std::size_t back_culled = 0, frustum_culled = 0, rect_culled = 0, depth_culled = 0;
  std::size_t bad_back = 0, bad_frustum = 0, bad_rect = 0, bad_depth = 0;
  for (const auto& v : views_of(b, double(w) / h)) {
    INFO(name << ", " << v.name);
    // eye_of: the point the camera was put at (float matrices: 1e-5 of the radius).
    const glm::dvec3 eye = eye_of(v.cam);
    CHECK(glm::length(eye - v.eye) < 1e-5);
    const glm::dmat4 inv = glm::inverse(glm::dmat4(v.cam.view));
    CHECK(glm::length(eye - glm::dvec3(inv[3])) <= 1e-12);
    const glm::dmat4 mvp = glm::dmat4(v.cam.projection) * glm::dmat4(v.cam.view);

    // Back: every non-degenerate triangle of a skipped cluster faces away from the eye.
    cull_test back;
    back.back = true;
    back.frustum = false;
    const auto kb = kept_firsts(visible_clusters(cl.clusters, v.cam, w, h, back));
    for (const auto& c : cl.clusters) {
      if (kb.count(c.first)) continue;
      ++back_culled;
      for (std::uint32_t t = c.first; t < c.first + c.count; ++t) {
        const glm::dvec3 p0(pos[cl.triangles[t][0]]), p1(pos[cl.triangles[t][1]]), p2(pos[cl.triangles[t][2]]);
        const glm::dvec3 n = glm::cross(p1 - p0, p2 - p0);
        if (glm::dot(n, n) == 0.0) continue;
        bad_back += glm::dot(n, eye - p0) > 0.0;
      }
    }
    // Frustum alone: every vertex of a skipped cluster lies outside one and the same clip plane.
    cull_test fr;
    const auto kf = kept_firsts(visible_clusters(cl.clusters, v.cam, w, h, fr));
    for (const auto& c : cl.clusters) {
      if (kf.count(c.first)) continue;
      ++frustum_culled;
      std::array<bool, 6> all_out{true, true, true, true, true, true};
      for (std::uint32_t t = c.first; t < c.first + c.count; ++t)
        for (auto vi : cl.triangles[t]) {
          const glm::dvec4 q = mvp * glm::dvec4(glm::dvec3(pos[vi]), 1.0);
          // Margin 1e-6 of w for float matrices and positions.
          const double m = 1e-6 * std::abs(q.w);
          all_out[0] = all_out[0] && q.x < -q.w + m;
          all_out[1] = all_out[1] && q.x > q.w - m;
          all_out[2] = all_out[2] && q.y < -q.w + m;
          all_out[3] = all_out[3] && q.y > q.w - m;
          all_out[4] = all_out[4] && q.z < -q.w + m;
          all_out[5] = all_out[5] && q.z > q.w - m;
        }
      bad_frustum += std::none_of(all_out.begin(), all_out.end(), [](bool x) { return x; });
    }
    // Screen rectangle (masks): a skipped cluster's vertices project outside the own rectangle:
    // no pixel centre of the rectangle lies within their bounding box.
    const pixel_rect own{w / 4, h / 4, w / 2, h / 2};
    cull_test rc;
    rc.frustum = false;
    rc.own_rect = own;
    const auto kr = kept_firsts(visible_clusters(cl.clusters, v.cam, w, h, rc));
    // Depth tiles: own pixels in the left half of the image at the window depth of the centre
    // (as a frame's own surface would leave them); none in the right half.
    depth_tiles tiles;
    tiles.tile = 16;
    tiles.columns = (w + 15) / 16;
    tiles.rows = (h + 15) / 16;
    const glm::dvec4 centre_clip = mvp * glm::dvec4(0, 0, 0, 1);
    const float centre_depth = static_cast<float>(centre_clip.z / centre_clip.w); // zero-to-one clip: window depth
    tiles.far_depth.assign(static_cast<std::size_t>(tiles.columns) * tiles.rows, depth_tiles::none);
    for (int ty = 0; ty < tiles.rows; ++ty)
      for (int tx = 0; tx < tiles.columns / 2; ++tx) tiles.far_depth[static_cast<std::size_t>(ty) * tiles.columns + tx] = centre_depth;
    cull_test dc;
    dc.frustum = false;
    dc.own_rect = pixel_rect{0, 0, w, h};
    dc.tiles = &tiles;
    const auto kd = kept_firsts(visible_clusters(cl.clusters, v.cam, w, h, dc));
    for (const auto& c : cl.clusters) {
      const bool skip_rect = !kr.count(c.first), skip_depth = !kd.count(c.first);
      if (!skip_rect && !skip_depth) continue;
      rect_culled += skip_rect;
      depth_culled += skip_depth;
      double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300, nearest = -1e300; // reversed: nearest is largest
      bool behind = false;
      for (std::uint32_t t = c.first; t < c.first + c.count; ++t)
        for (auto vi : cl.triangles[t]) {
          const glm::dvec4 q = mvp * glm::dvec4(glm::dvec3(pos[vi]), 1.0);
          if (!(q.w > 0.0)) {
            behind = true;
            continue;
          }
          const double px = (q.x / q.w + 1.0) * 0.5 * w, py = (1.0 - q.y / q.w) * 0.5 * h; // rows from the top
          x0 = std::min(x0, px), x1 = std::max(x1, px), y0 = std::min(y0, py), y1 = std::max(y1, py);
          nearest = std::max(nearest, q.z / q.w);
        }
      // A pixel (x, y) can be touched when its centre lies in [x0, x1] x [y0, y1].
      const auto touches = [&](const pixel_rect& r) {
        return !(x1 < r.x0 + 0.5 || x0 > r.x1 - 0.5 || y1 < r.y0 + 0.5 || y0 > r.y1 - 0.5);
      };
      if (skip_rect) bad_rect += behind || touches(own);
      if (skip_depth) {
        bool hides = behind;
        for (int ty = 0; ty < tiles.rows && !hides; ++ty)
          for (int tx = 0; tx < tiles.columns && !hides; ++tx) {
            const float d = tiles.far_depth[static_cast<std::size_t>(ty) * tiles.columns + tx];
            const pixel_rect tr{tx * 16, ty * 16, std::min(w, tx * 16 + 16), std::min(h, ty * 16 + 16)};
            // A mask point nearer than an own pixel of the tile could hide it (GL_GREATER).
            hides = d != depth_tiles::none && touches(tr) && nearest > double(d);
          }
        bad_depth += hides;
      }
    }
  }
  WARN(name << ": " << cl.clusters.size() << " clusters, " << views_of(b, 1.0).size() << " views; skipped by the cone "
            << back_culled << ", by the frustum " << frustum_culled << ", by the own rectangle " << rect_culled
            << ", by depth tiles " << depth_culled);
  CHECK(bad_back == 0);
  CHECK(bad_frustum == 0);
  CHECK(bad_rect == 0);
  CHECK(bad_depth == 0);
  // Each test skips something somewhere, or the checks above prove nothing.
  CHECK(back_culled > 0);
  CHECK(frustum_culled > 0);
  CHECK(rect_culled > 0);
  CHECK(depth_culled > 0);
}

using split = testing::median_split;
using testing::split_at_median_x;

// The masks an agent owning sp.own draws: every other face exactly (over the mesh's vertices),
// or the meshopt complement mask (render.masks = complement, the default). The complement is a
// tenth the size: clusters of 64 triangles so that it has enough of them to cull.
struct mask_kind {
  std::string name;
  std::vector<glm::dvec3> vertices;
  std::vector<tri> triangles;
  std::size_t cluster_triangles;
};
std::vector<mask_kind> masks_for(const geometry::triangle_mesh& m, const split& sp) {
  const auto c = geometry::build_complement_mask(m, sp.owned, geometry::complement_options{});
  return {{"exact masks", m.vertices, sp.others, 512}, {"complement masks", c.vertices, c.triangles, 64}};
}

std::size_t count_alpha(const rgba_image& img, std::uint8_t alpha) {
  std::size_t n = 0;
  for (std::size_t i = 3; i < img.pixels.size(); i += 4) n += img.pixels[i] == alpha;
  return n;
}

std::size_t differing_pixels(const rgba_image& a, const rgba_image& b) { return compare_images(a, b).mismatched; }

} // namespace

TEST_CASE("visible_clusters: skipped clusters cannot draw a pixel, brute force, gaea sphere", "[render]") {
  check_culling_brute_force(geometry::gaea_sphere_mesh(24), "gaea-24");
  geometry::cluster_options small; // many small, nearly flat clusters: tight cones
  small.max_triangles = 64;
  check_culling_brute_force(geometry::gaea_sphere_mesh(24), "gaea-24, 64 triangles a cluster", small);
}

TEST_CASE("visible_clusters: skipped clusters cannot draw a pixel, brute force, bunny", "[render]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "cluster culling is checked on the thesis's bunny");
  REQUIRE(bunny != nullptr);
  check_culling_brute_force(*bunny, "bunny");
}

TEST_CASE("visible_clusters: no clusters give nothing, an orbit view keeps every cluster facing it", "[render]") {
  const auto sphere = geometry::gaea_sphere_mesh(8);
  const auto b = bounds_of(sphere);
  const camera cam = orbit_camera(b, 0.0, 0.0, 1.0);
  CHECK(visible_clusters({}, cam, 64, 64, cull_test{}).empty());
  const auto pos = centred_positions(sphere, b);
  geometry::cluster_options small;
  small.max_triangles = 32;
  const auto cl = geometry::build_clusters(pos, sphere.faces, small);
  // Everything in view of an orbit camera: the frustum alone keeps every cluster, in order.
  const auto all = visible_clusters(cl.clusters, cam, 64, 64, cull_test{});
  REQUIRE(all.size() == cl.clusters.size());
  for (std::size_t k = 0; k < all.size(); ++k) {
    CHECK(all[k].first == cl.clusters[k].first);
    CHECK(all[k].count == cl.clusters[k].count);
  }
  // The cone keeps every cluster with a triangle facing the eye (+z here).
  cull_test back;
  back.back = true;
  const auto kept = kept_firsts(visible_clusters(cl.clusters, cam, 64, 64, back));
  const glm::dvec3 eye = eye_of(cam);
  std::size_t missing = 0;
  for (const auto& c : cl.clusters) {
    bool faces_eye = false;
    for (std::uint32_t t = c.first; t < c.first + c.count; ++t) {
      const glm::dvec3 p0(pos[cl.triangles[t][0]]), p1(pos[cl.triangles[t][1]]), p2(pos[cl.triangles[t][2]]);
      faces_eye |= glm::dot(glm::cross(p1 - p0, p2 - p0), eye - p0) > 0.0;
    }
    missing += faces_eye && !kept.count(c.first);
  }
  CHECK(missing == 0);
  CHECK(kept.size() < cl.clusters.size());
}

namespace {

struct closed_case {
  std::string name;
  geometry::triangle_mesh mesh;
};

std::vector<closed_case> closed_meshes() {
  std::vector<closed_case> out;
  out.push_back({"gaea-24", geometry::gaea_sphere_mesh(24)});
  for (const char* name : {"armadillo.off", "horse.ply"}) {
    const auto* m = testing::need_mesh(name, "culled renders on closed meshes");
    REQUIRE(m != nullptr);
    out.push_back({name, *m});
  }
  return out;
}

} // namespace

TEST_CASE("agent_scene: cluster culling changes no pixel with back faces culled, closed meshes", "[render]") {
  testing::egl_test_context();
  const int w = 320, h = 240;
  for (const auto& [name, mesh] : closed_meshes()) {
    const auto closure = geometry::measure_closure(mesh);
    REQUIRE(closure.closed());
    const bool ccw = closure.signed_volume >= 0.0; // horse.ply winds inward
    const auto b = bounds_of(mesh);
    const auto pos = centred_positions(mesh, b);
    const auto sp = split_at_median_x(mesh);
    gl_renderer r(w, h);
    r.set_scene(mesh, b);
    r.set_cull(true, ccw);
    std::vector<view> views;
    for (double yaw : {0.0, 80.0, 190.0, 290.0}) views.push_back({"yaw " + std::to_string(yaw), orbit_camera(b, yaw, 15.0, double(w) / h), {}});
    views.push_back({"close", look_camera(b, {1.2, 0.2, 0.3}, {0.0, 0.0, 0.0}, double(w) / h, 0.01, 4.0), {}});
    for (const auto& mk : masks_for(mesh, sp))
    for (bool scissor : {true, false}) {
      agent_scene_options o;
      o.cull_back = true;
      o.front_ccw = ccw;
      o.scissor = scissor;
      o.depth_cull = false;
      o.clusters.max_triangles = mk.cluster_triangles;
      agent_scene_options all = o;
      all.cull_clusters = false;
      agent_scene culled(r, pos, sp.own, mk.vertices, mk.triangles, b, o);
      agent_scene plain(r, pos, sp.own, mk.vertices, mk.triangles, b, all);
      std::size_t own_submitted = 0, own_all = 0, masks_submitted = 0, masks_all = 0, owned_pixels = 0, masked_pixels = 0;
      for (const auto& v : views) {
        INFO(name << ", " << mk.name << ", " << v.name << ", scissor " << scissor);
        const auto a = culled.render(v.cam);
        own_submitted += culled.last_counts().own;
        masks_submitted += culled.last_counts().masks;
        const auto p = plain.render(v.cam);
        own_all += plain.last_counts().own;
        masks_all += plain.last_counts().masks;
        owned_pixels += count_alpha(p, alpha_owned);
        masked_pixels += count_alpha(p, alpha_masked);
        CHECK(a.pixels == p.pixels);
        if (a.pixels != p.pixels) WARN(differing_pixels(p, a) << " pixels differ");
      }
      INFO(name << ", " << mk.name << ", scissor " << scissor);
      WARN(name << ", " << mk.name << ", scissor " << scissor << ": own triangles submitted " << own_submitted << " of " << own_all << ", masks "
                << masks_submitted << " of " << masks_all);
      // Culling must have skipped something, or the comparison proves nothing (horse.ply winds
      // inward: agent_scene never culls its clusters by cone, and the views keep it in frame).
      if (ccw) CHECK(own_submitted < own_all);
      if (ccw) CHECK(masks_submitted < masks_all);
      // Both kinds of pixel appear over the views (one half of the mesh can hide the other).
      CHECK(owned_pixels > 5000);
      CHECK(masked_pixels > 5000);
    }
  }
}

TEST_CASE("agent_scene: the coarse depth test keeps every owned pixel, closed meshes", "[render]") {
  testing::egl_test_context();
  const int w = 320, h = 240;
  for (const auto& [name, mesh] : closed_meshes()) {
    const auto closure = geometry::measure_closure(mesh);
    const bool ccw = closure.signed_volume >= 0.0;
    const auto b = bounds_of(mesh);
    const auto pos = centred_positions(mesh, b);
    const auto sp = split_at_median_x(mesh);
    const auto kinds = masks_for(mesh, sp);
    for (bool cull : {true, false}) {
      gl_renderer r(w, h);
      r.set_scene(mesh, b);
      r.set_cull(cull, ccw);
      agent_scene_options o;
      o.cull_back = cull;
      o.front_ccw = ccw;
      o.depth_cull = true; // off by default
      agent_scene_options no_depth = o;
      no_depth.depth_cull = false;
      for (const auto& mk : kinds) {
      o.clusters.max_triangles = no_depth.clusters.max_triangles = mk.cluster_triangles;
      agent_scene with(r, pos, sp.own, mk.vertices, mk.triangles, b, o);
      agent_scene without(r, pos, sp.own, mk.vertices, mk.triangles, b, no_depth);
      std::size_t masks_with = 0, masks_without = 0, owned_total = 0;
      for (double yaw : {0.0, 80.0, 190.0, 290.0}) {
        INFO(name << ", " << mk.name << ", yaw " << yaw << ", cull " << cull);
        const camera cam = orbit_camera(b, yaw, 15.0, double(w) / h);
        const auto a = with.render(cam);
        masks_with += with.last_counts().masks;
        const auto p = without.render(cam);
        masks_without += without.last_counts().masks;
        std::size_t owned_differ = 0, masked_extra = 0, owned = 0;
        for (std::size_t i = 0; i < a.pixels.size(); i += 4) {
          const bool oa = a.pixels[i + 3] == alpha_owned, op = p.pixels[i + 3] == alpha_owned;
          owned += op;
          if (oa != op || (oa && !std::equal(a.pixels.begin() + i, a.pixels.begin() + i + 3, p.pixels.begin() + i))) ++owned_differ;
          // Fewer masks drawn can only mean fewer masked pixels, never other ones.
          masked_extra += a.pixels[i + 3] == alpha_masked && p.pixels[i + 3] != alpha_masked;
        }
        owned_total += owned;
        CHECK(owned_differ == 0);
        CHECK(masked_extra == 0);
      }
      WARN(name << ", " << mk.name << ", cull " << cull << ": mask triangles submitted with the depth test " << masks_with
                << ", without " << masks_without);
      CHECK(masks_with < masks_without);
      CHECK(owned_total > 5000);
      }
    }
  }
}

TEST_CASE("agent_scene: two agents with exact complement masks piece together the culled reference", "[render]") {
  testing::egl_test_context();
  const int w = 320, h = 240;
  for (const auto& [name, mesh] : closed_meshes()) {
    const auto closure = geometry::measure_closure(mesh);
    const bool ccw = closure.signed_volume >= 0.0;
    const auto b = bounds_of(mesh);
    const auto pos = centred_positions(mesh, b);
    const auto sp = split_at_median_x(mesh);
    gl_renderer r(w, h);
    r.set_scene(mesh, b);
    r.set_cull(true, ccw);
    agent_scene_options o;
    o.cull_back = true;
    o.front_ccw = ccw;
    agent_scene a0(r, pos, sp.own, mesh.vertices, sp.others, b, o);
    agent_scene a1(r, pos, sp.others, mesh.vertices, sp.own, b, o);
    for (double yaw : {0.0, 80.0, 190.0, 290.0}) {
      INFO(name << ", yaw " << yaw);
      const camera cam = orbit_camera(b, yaw, 15.0, double(w) / h);
      const std::vector<encoded_sub_image> parts{encode_active_pixels(a0.render(cam)), encode_active_pixels(a1.render(cam))};
      jigsaw_counts counts;
      const auto frame = composite_jigsaw(parts, &counts);
      const auto ref = r.render_reference(cam);
      const auto d = compare_images(ref, frame);
      if (d.mismatched) WARN(name << ", yaw " << yaw << ": " << d.mismatched << " pixels differ, conflicts " << counts.conflicts
                                  << ", holes " << counts.holes);
      CHECK(d.mismatched == 0);
      CHECK(counts.conflicts == 0);
      CHECK(counts.holes == 0);
      CHECK(counts.claimed > 1000);
    }
  }
}

TEST_CASE("composite_jigsaw: exact masks stay exact with back faces culled, closed meshes, 4 agents", "[render]") {
  testing::egl_test_context();
  const int w = 320, h = 240;
  for (const auto& [name, mesh] : closed_meshes()) {
    const auto closure = geometry::measure_closure(mesh);
    const bool ccw = closure.signed_volume >= 0.0;
    const auto b = bounds_of(mesh);
    // Owners: 4 slabs along x (agent = quartile of the centroid's x).
    std::vector<double> cx(mesh.faces.size());
    for (std::size_t f = 0; f < cx.size(); ++f)
      cx[f] = mesh.vertices[mesh.faces[f][0]].x + mesh.vertices[mesh.faces[f][1]].x + mesh.vertices[mesh.faces[f][2]].x;
    auto sorted = cx;
    std::sort(sorted.begin(), sorted.end());
    std::vector<std::uint32_t> owner(mesh.faces.size());
    for (std::size_t f = 0; f < cx.size(); ++f)
      owner[f] = static_cast<std::uint32_t>(std::upper_bound(sorted.begin(), sorted.end(), cx[f]) - sorted.begin()) * 4 /
                 static_cast<std::uint32_t>(sorted.size() + 1);
    gl_renderer r(w, h);
    r.set_scene(mesh, b);
    r.set_owners(owner);
    std::size_t culled_vs_unculled = 0, covered = 0, wrong_winding = 0;
    for (double yaw : {0.0, 80.0, 190.0, 290.0}) {
      INFO(name << ", yaw " << yaw);
      const camera cam = orbit_camera(b, yaw, 15.0, double(w) / h);
      r.set_cull(false);
      const auto unculled = r.render_reference(cam);
      // The winding the mesh has, and (for the record) the opposite one.
      for (bool front_ccw : {ccw, !ccw}) {
        INFO("front_ccw " << front_ccw);
        r.set_cull(true, front_ccw);
        std::vector<encoded_sub_image> parts;
        for (std::uint32_t a = 0; a < 4; ++a) parts.push_back(encode_active_pixels(r.render_agent_exact(cam, a)));
        jigsaw_counts counts;
        const auto frame = composite_jigsaw(parts, &counts);
        const auto ref = r.render_reference(cam);
        CHECK(compare_images(ref, frame).mismatched == 0);
        CHECK(counts.conflicts == 0);
        CHECK(counts.holes == 0);
        if (front_ccw == ccw) {
          culled_vs_unculled += differing_pixels(unculled, ref);
          covered += count_alpha(unculled, alpha_owned);
        } else {
          wrong_winding += differing_pixels(unculled, ref);
        }
      }
    }
    r.set_cull(false);
    WARN(name << ": culled reference against unculled, 4 views: " << culled_vs_unculled << " of " << covered
              << " covered pixels differ (" << wrong_winding << " with the opposite winding culled)");
    // A closed, consistently wound mesh seen from outside shows no back face: only depth
    // near-ties at silhouettes may resolve otherwise. Margin 0.1% of the covered pixels.
    CHECK(culled_vs_unculled <= covered / 1000);
    CHECK(wrong_winding > covered / 10); // culling the wrong side shows the inside
  }
}
