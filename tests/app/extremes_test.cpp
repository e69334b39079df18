// Issue 17: the same model far from the origin, tiny or huge, through written files, against
// the model at the origin and at unit scale (never against itself).
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <random>

#include <glm/geometric.hpp>

#include "app/extremes_check.hpp"
#include "egl_test_context.hpp"
#include "geometry/face_normals.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/partition_mesh.hpp"
#include "render/camera.hpp"
#include "render/gl_renderer.hpp"
#include "test_meshes.hpp"

using namespace ecove;
namespace fs = std::filesystem;

namespace {

class scratch_dir {
public:
  scratch_dir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("ecove-extremes-test-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~scratch_dir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

private:
  fs::path path_;
};

/// What every variant up to 1e6 must keep: the file read back bit for bit, the same codes,
/// fragments and owner sets, reference frames within 0.01% of the origin's pixels, jigsaw frames
/// within 0.02% (measured at worst 0.013%, bunny x y z + 1e6 at 640x480: the masks are simplified
/// from coordinates rounded differently, complement_mask.cpp says why that is kept) with the
/// jigsaw's own accuracy no worse than at the origin, and a close view that sees the model (so
/// that equal frames mean something).
void check_kept(const std::vector<app::extremes_row>& rows, std::size_t variants) {
  REQUIRE(rows.size() == variants);
  for (const auto& r : rows) {
    INFO(r.name << " (" << r.file_format << ")");
    CHECK(r.read_exact);
    CHECK(r.faces == rows[0].faces);
    CHECK(r.codes_changed == 0);
    CHECK(r.fragments_same);
    CHECK(r.owner_sets_same);
    CHECK(r.reference_wrong <= r.pixels / 10000);
    CHECK(r.jigsaw_wrong <= r.pixels / 5000);
    CHECK(r.jigsaw_vs_own_reference <= rows[0].jigsaw_vs_own_reference + r.pixels / 20000);
    CHECK(r.close_reference_wrong <= r.pixels / 10000);
    CHECK(r.close_jigsaw_wrong <= r.pixels / 5000);
    CHECK(r.close_view_covered > r.pixels / 2);
  }
}

/// Pixels the renderer marked as drawn surface.
std::size_t covered(const render::rgba_image& img) {
  std::size_t n = 0;
  for (std::size_t i = 3; i < img.pixels.size(); i += 4) n += img.pixels[i] == render::alpha_owned;
  return n;
}

} // namespace

TEST_CASE("extremes: the bunny 1e3 and 1e6 from the origin and scaled by 1e-6 and 1e6 partitions, plans and renders like the origin", "[app][render]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "the extremes are checked on the thesis's bunny");
  if (!bunny) return;
  testing::egl_test_context();
  const scratch_dir dir;
  app::extremes_options o;
  o.offsets = {1e3, 1e6};
  o.scales = {1e-6, 1e6};
  o.width = 640;
  o.height = 480;
  o.orbit_views = 3;
  o.work_dir = dir.path();
  const auto rows = app::check_extremes(*bunny, o);
  check_kept(rows, 1 + 2 * 2 + 2);
  // Render space (camera.hpp) makes scale invisible: x 1e-6 and x 1e6 draw the origin's frames
  // bit for bit; so does 1e3, where the file's doubles hold the bunny exactly.
  for (const auto& r : rows)
    if (r.scale != 1.0 || r.offset.x == 1e3) {
      INFO(r.name);
      CHECK(r.reference_wrong == 0);
      CHECK(r.jigsaw_wrong == 0);
      CHECK(r.close_reference_wrong == 0);
      CHECK(r.close_jigsaw_wrong == 0);
    }
  // The origin's own jigsaw-against-reference check sees the masks' approximation only.
  CHECK(rows[0].jigsaw_vs_own_reference <= rows[0].pixels / 1000);
}

TEST_CASE("extremes: at 1e9 from the origin the bunny keeps its codes to 1e-4 of its faces and its frames to 0.3%", "[app][render]") {
  // At 1e9 a double steps by 1.2e-7, 8e-7 of the bunny's extent: the file itself holds a
  // slightly different model. Stated in docs/numerics.md; this test keeps the statement true.
  const auto* bunny = testing::need_mesh("bunny.ply", "the extremes are checked on the thesis's bunny");
  if (!bunny) return;
  testing::egl_test_context();
  const scratch_dir dir;
  app::extremes_options o;
  o.offsets = {1e9};
  o.scales = {};
  o.orbit_views = 2;
  o.close_view = false;
  o.work_dir = dir.path();
  const auto rows = app::check_extremes(*bunny, o);
  REQUIRE(rows.size() == 3);
  for (const auto& r : rows) {
    INFO(r.name);
    CHECK(r.read_exact);
    CHECK(r.codes_changed <= r.faces / 10000);
    CHECK(r.fragments == rows[0].fragments);
    CHECK(r.reference_wrong <= 3 * r.pixels / 1000); // measured 0.17% (xyz + 1e9, 320x240)
    CHECK(r.jigsaw_wrong <= 3 * r.pixels / 1000);
  }
}

TEST_CASE("extremes: the dragon 1e6 from the origin and scaled by 1e-6 and 1e6", "[app][render][slow]") {
  const auto* dragon = testing::need_mesh("dragon.ply", "the extremes are checked on the thesis's large model");
  if (!dragon) return;
  testing::egl_test_context();
  const scratch_dir dir;
  app::extremes_options o;
  o.offsets = {1e6};
  o.scales = {1e-6, 1e6};
  o.width = 640;
  o.height = 480;
  o.orbit_views = 2;
  o.work_dir = dir.path();
  check_kept(app::check_extremes(*dragon, o), 1 + 2 + 2);
}

TEST_CASE("reversed depth: two planes 1e-4 apart seen from 1 unit with the near plane 1e-6 radii away", "[render]") {
  // With a conventional depth buffer (GL_LESS, [-1, 1] clip) and near = 1e-6 r, the depth step
  // at distance d is about d^2 / near * 2^-24 = 0.06 here: the planes would fight. Reversed float
  // depth keeps a step of about d * 2^-23.
  testing::egl_test_context();
  geometry::triangle_mesh m;
  const double gap = 1e-4;
  for (double z : {0.0, -gap}) {
    const auto base = static_cast<std::uint32_t>(m.vertices.size());
    m.vertices.insert(m.vertices.end(), {{-2, -2, z}, {2, -2, z}, {2, 2, z}, {-2, 2, z}});
    m.faces.push_back({base, base + 1, base + 2});
    m.faces.push_back({base, base + 2, base + 3});
  }
  const auto b = render::bounds_of(m);
  render::gl_renderer r(200, 150);
  r.set_scene(m, b);
  r.set_owners(std::vector<std::uint32_t>{0, 0, 1, 1}); // agent 0 the front plane, agent 1 the back
  const auto cam = render::look_at_camera(b, glm::dvec3(0, 0, 1) - b.center, glm::dvec3(0, 0, 0) - b.center,
                                          glm::dvec3(0, 1, 0), 60.0, 200.0 / 150.0);
  REQUIRE(cam.near_plane == Approx(1e-6)); // radii (render space): the eye is inside the bounding sphere
  CHECK(covered(r.render_agent_exact(cam, 0)) == 200u * 150u);
  CHECK(covered(r.render_agent_exact(cam, 1)) == 0u);
  // Seen from behind, the other plane is in front.
  const auto back = render::look_at_camera(b, glm::dvec3(0, 0, -1 - gap) - b.center, glm::dvec3(0, 0, -gap) - b.center,
                                           glm::dvec3(0, 1, 0), 60.0, 200.0 / 150.0);
  CHECK(covered(r.render_agent_exact(back, 1)) == 200u * 150u);
  CHECK(covered(r.render_agent_exact(back, 0)) == 0u);
}

TEST_CASE("extremes: a scene with a 1e-9 and a 1e9 triangle reads, classifies and renders", "[app][render]") {
  testing::egl_test_context();
  const scratch_dir dir;
  // The tiny triangle faces +z, the huge one +x; written as text with 17 digits.
  geometry::triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1e-9, 0, 0}, {0, 1e-9, 0}, {5e8, -1e9, -1e9}, {5e8, 1e9, -1e9}, {5e8, 0, 1e9}};
  m.faces = {{0, 1, 2}, {3, 4, 5}};
  const fs::path file = dir.path() / "tiny_and_huge.obj";
  app::write_mesh_exact(file, m);
  const auto back = geometry::read_mesh(file);
  CHECK(back.vertices == m.vertices);
  const auto n = geometry::compute_face_normals(back);
  REQUIRE(n.degenerate == 0);
  CHECK(glm::length(n.normals[0] - glm::dvec3(0, 0, 1)) < 1e-12);
  CHECK(glm::length(n.normals[1] - glm::dvec3(1, 0, 0)) < 1e-12);
  geometry::partition_options po;
  po.schema = geometry::gaea_schema::uniform(1);
  const auto p = geometry::partition_mesh(back, po);
  CHECK(p.codes.codes[0] == 4); // Gaea-1 order: +X, -X, +Y, -Y, +Z, -Z
  CHECK(p.codes.codes[1] == 0);
  // The huge triangle fills the view from +x; nothing is NaN, so something is drawn.
  const auto b = render::bounds_of(back);
  render::gl_renderer r(64, 48);
  r.set_scene(back, b);
  const auto cam = render::look_at_camera(b, glm::dvec3(2e9, 0, 0) - b.center, glm::dvec3(5e8, 0, 0) - b.center,
                                          glm::dvec3(0, 1, 0), 40.0, 64.0 / 48.0);
  const auto img = r.render_reference(cam);
  CHECK(covered(img) > img.pixels.size() / 4 / 4);
}

TEST_CASE("extremes: slivers 1e6 from the origin, through an OBJ file, keep NaN-free normals", "[app]") {
  const scratch_dir dir;
  geometry::triangle_mesh m;
  // Slivers of width 1e-9 .. 1e-3 and length 1, normal +z, at 1e6 on every axis.
  const glm::dvec3 o(1e6);
  for (double w : {1e-9, 1e-7, 1e-5, 1e-3}) {
    const auto base = static_cast<std::uint32_t>(m.vertices.size());
    m.vertices.insert(m.vertices.end(), {o + glm::dvec3(0, 0, 0), o + glm::dvec3(1, 0, 0), o + glm::dvec3(0.5, w, 0)});
    m.faces.push_back({base, base + 1, base + 2});
    m.vertices.back().y = o.y + w; // the apex exactly w above the base, as a double holds it
  }
  const fs::path file = dir.path() / "slivers.obj";
  app::write_mesh_exact(file, m);
  const auto back = geometry::read_mesh(file);
  REQUIRE(back.vertices == m.vertices);
  const auto n = geometry::compute_face_normals(back);
  for (std::size_t f = 0; f < back.faces.size(); ++f) {
    INFO("sliver " << f);
    const glm::dvec3 v = n.normals[f];
    CHECK(std::isfinite(v.x));
    CHECK(std::isfinite(v.y));
    CHECK(std::isfinite(v.z));
    // 1e6 + w holds w to 1.2e-10: the apex moves up to 1.2e-10 along y, tilting the normal
    // by no more than that over the unit base; along z nothing moves.
    CHECK(glm::length(v - glm::dvec3(0, 0, 1)) < 1e-6);
  }
}

TEST_CASE("precision_warning: said from about 1e9 extents away, not at 1e6", "[geometry]") {
  geometry::triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}};
  CHECK(geometry::precision_warning(m).empty());
  CHECK(geometry::precision_warning(app::transformed(m, glm::dvec3(1e6), 1.0)).empty());
  CHECK(geometry::precision_warning(app::transformed(m, glm::dvec3(1e8), 1.0)).empty());
  CHECK_THAT(geometry::precision_warning(app::transformed(m, glm::dvec3(-2e9, 0, 0), 1.0)),
             Catch::Contains("lies 2e+09 from the origin") && Catch::Contains("of its extent"));
  CHECK_THAT(geometry::precision_warning(app::transformed(m, glm::dvec3(1e3), 1e-7)), Catch::Contains("warning"));
}

TEST_CASE("bounds_of: models 1e-200 and 1e200 across keep their radius, and the tiny one draws", "[render]") {
  testing::egl_test_context();
  for (double size : {1e-200, 1e-170, 1e200}) {
    INFO("size " << size);
    geometry::triangle_mesh m;
    m.vertices = {{0, 0, 0}, {size, 0, 0}, {0, size, 0}};
    m.faces = {{0, 1, 2}};
    const auto b = render::bounds_of(m);
    CHECK(b.radius == Approx(size * std::sqrt(0.5)).epsilon(1e-12)); // half the hypotenuse
    render::gl_renderer r(64, 48);
    r.set_scene(m, b);
    const auto img = r.render_reference(render::look_at_camera(b, glm::dvec3(0, 0, 3 * size), glm::dvec3(0.0),
                                                               glm::dvec3(0, 1, 0), 40.0, 64.0 / 48.0));
    CHECK(covered(img) > 100u);
  }
}
