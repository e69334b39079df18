// Level of detail in agent_scene (issue 27): occlusion culling stays exact over the cut chosen,
// the cut follows the view, and no cut opens a crack in a closed surface.

#include <catch2/catch.hpp>

#include <memory>
#include <string>
#include <vector>

#include "geometry/mesh_closure.hpp"
#include "render/agent_scene.hpp"
#include "render/compare_images.hpp"
#include "render/gl_renderer.hpp"
#include "egl_test_context.hpp"
#include "median_split.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::render;

namespace {

std::vector<glm::vec3> render_positions(const geometry::triangle_mesh& mesh, const bounding_sphere& b) {
  std::vector<glm::vec3> pos;
  for (const auto& v : mesh.vertices) pos.push_back(render_space_f(b, v));
  return pos;
}

/// A mesh drawn by one agent that owns the half below its median x (median_split.hpp).
struct half_scene {
  bounding_sphere b;
  std::vector<glm::vec3> pos;
  testing::median_split sp;
  gl_renderer r;
  half_scene(const geometry::triangle_mesh& mesh, int w, int h)
      : b(bounds_of(mesh)), pos(render_positions(mesh, b)), sp(testing::split_at_median_x(mesh, 0)), r(w, h) {
    r.set_scene(mesh, b);
  }
};

/// An orbit, then closer and farther views: the cut must change with the distance.
std::vector<camera> views(const bounding_sphere& b, double aspect) {
  std::vector<camera> out;
  for (int k = 0; k < 8; ++k) out.push_back(orbit_camera(b, 45.0 * k + 10.0, 20.0, aspect));
  for (double d : {1.2, 1.6, 4.0, 8.0}) out.push_back(orbit_camera(b, 30.0, -15.0, aspect, d));
  return out;
}

} // namespace

TEST_CASE("agent_scene: over a level of detail, occlusion culling still changes no pixel, and the cut follows the distance",
          "[render][lod]") {
  testing::egl_test_context();
  const int w = 256, h = 192;
  std::size_t frames = 0, coarser = 0;
  for (const char* name : {"bunny.ply", "horse.ply", "dragon.ply"}) {
    const auto* mesh = testing::need_mesh(name, "the level of detail is checked on the bunny, horse and dragon");
    REQUIRE(mesh != nullptr);
    half_scene hs(*mesh, w, h);
    auto& [b, pos, sp, r] = hs;
    agent_scene_options o;
    o.clusters.max_triangles = 64;
    o.lod_error = 1.0;
    o.lod.group_triangles = 1024;
    agent_scene_options on = o;
    on.occlusion = true;
    agent_scene with(r, pos, sp.own, mesh->vertices, sp.others, b, on);
    agent_scene without(r, pos, sp.own, mesh->vertices, sp.others, b, o);
    REQUIRE(with.lod_groups() >= sp.own.size() / 1024);
    std::vector<std::size_t> cut;
    for (const auto& cam : views(b, double(w) / h)) {
      INFO(name << ", view " << frames);
      const auto a = with.render(cam);
      const auto p = without.render(cam);
      CHECK(compare_images(a, p).mismatched == 0);
      CHECK(with.last_counts().own_cut == without.last_counts().own_cut); // the same cut
      CHECK(with.last_counts().own <= with.last_counts().own_cut);
      coarser += with.last_counts().lod_level > 0.0;
      cut.push_back(with.last_counts().own_cut);
      ++frames;
    }
    // Farther (views 8 to 11: 1.2 to 8 radii), coarser: never more triangles.
    for (std::size_t k = 9; k < cut.size(); ++k) CHECK(cut[k] <= cut[k - 1]);
    CHECK(cut.back() < sp.own.size() / 2);
  }
  CHECK(coarser == frames); // at 256x192 every view takes coarser levels somewhere
}

TEST_CASE("agent_scene: no cut opens a crack: closed meshes with back faces culled show no background inside the surface",
          "[render][lod]") {
  testing::egl_test_context();
  const int w = 320, h = 240;
  for (const char* name : {"horse.ply", "igea.ply", "fandisk.obj"}) {
    const auto* mesh = testing::need_mesh(name, "cracks are looked for on the horse, igea and fandisk");
    REQUIRE(mesh != nullptr);
    const auto closure = geometry::measure_closure(*mesh);
    REQUIRE(closure.closed());
    const auto b = bounds_of(*mesh);
    const auto pos = render_positions(*mesh, b);
    gl_renderer r(w, h);
    r.set_scene(*mesh, b);
    r.set_cull(true, closure.signed_volume >= 0.0);
    agent_scene_options o;
    o.cull_back = true;
    o.front_ccw = closure.signed_volume >= 0.0;
    o.lod.group_triangles = 512; // many group borders
    agent_scene full(r, pos, mesh->faces, {}, {}, b, o);
    o.lod_error = 3.0; // coarse: most groups at their last level
    agent_scene coarse(r, pos, mesh->faces, {}, {}, b, o);
    std::size_t cracks = 0, frames = 0;
    double share = 0.0;
    for (const auto& cam : views(b, double(w) / h)) {
      const auto f = full.render(cam);
      const auto c = coarse.render(cam);
      share += double(coarse.last_counts().own_cut) / double(mesh->faces.size());
      ++frames;
      // Background in the coarse frame where the full frame is covered 3 pixels all round: a
      // hole through the surface (a moved silhouette moves by less than the error budget).
      const auto covered = [&](const rgba_image& img, int x, int y) { return img.pixels[4 * (std::size_t(y) * w + x) + 3] != 0; };
      for (int y = 3; y < h - 3; ++y)
        for (int x = 3; x < w - 3; ++x) {
          if (covered(c, x, y)) continue;
          bool inside = true;
          for (int dy = -3; dy <= 3 && inside; ++dy)
            for (int dx = -3; dx <= 3 && inside; ++dx) inside = covered(f, x + dx, y + dy);
          cracks += inside;
        }
    }
    INFO(name << ": mean cut " << share / frames << " of the faces");
    CHECK(cracks == 0);
    CHECK(share / frames < 0.6); // the cut is coarse, or the check proves little
  }
}

TEST_CASE("agent_scene: levels built in the background: full detail until they are in, then the same frames as levels built at once",
          "[render][lod]") {
  testing::egl_test_context();
  const auto* mesh = testing::need_mesh("horse.ply", "background levels are checked on the horse");
  REQUIRE(mesh != nullptr);
  const int w = 256, h = 192;
  half_scene hs(*mesh, w, h);
  auto& [b, pos, sp, r] = hs;
  agent_scene_options o;
  o.occlusion = true;
  o.clusters.max_triangles = 64;
  agent_scene full(r, pos, sp.own, mesh->vertices, sp.others, b, o);
  o.lod_error = 1.0;
  o.lod.group_triangles = 1024;
  agent_scene at_once(r, pos, sp.own, mesh->vertices, sp.others, b, o);
  o.lod_background = true;
  auto later = std::make_unique<agent_scene>(r, pos, sp.own, mesh->vertices, sp.others, b, o);
  const auto cams = views(b, double(w) / h);
  // Before the levels are in (the build may finish at any time: a frame is one or the other).
  std::size_t early_full = 0;
  for (const auto& cam : cams) {
    // render() itself takes the levels in when they are ready (before it draws): whether this
    // frame had them is known after it, not from a poll before it (the build may end between).
    const auto img = later->render(cam);
    const bool in = later->lod_groups() > 0;
    const auto& reference = in ? at_once.render(cam) : full.render(cam);
    CHECK(compare_images(img, reference).mismatched == 0);
    early_full += !in;
  }
  REQUIRE(later->poll_lod(true));
  for (const auto& cam : cams) {
    CHECK(compare_images(later->render(cam), at_once.render(cam)).mismatched == 0);
    CHECK(later->last_counts().own_cut == at_once.last_counts().own_cut);
  }
  CHECK(later->lod_groups() == at_once.lod_groups());
  // Destroyed while building: waits for its worker, which read only its own copies.
  o.lod.group_triangles = 256;
  later = std::make_unique<agent_scene>(r, pos, sp.own, mesh->vertices, sp.others, b, o);
  later.reset();
  WARN("frames drawn at full detail before the levels came in: " << early_full);
}
