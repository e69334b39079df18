#include <catch2/catch.hpp>

#include <random>

#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/partition_mesh.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/egl_context.hpp"
#include "render/gl_renderer.hpp"
#include "egl_test_context.hpp"
#include "test_meshes.hpp"

using namespace ecove;
using namespace ecove::render;

namespace {

// One context per test process (contexts are cheap but shader compiles are not free), shared
// with the other render test files.
egl_context& context() { return testing::egl_test_context(); }

// Fragment owners: fragment k of a Gaea-3 edge partition goes to agent k mod P.
std::vector<std::uint32_t> owners_for(const geometry::triangle_mesh& m, std::uint32_t agents) {
  geometry::partition_options o;
  o.schema = geometry::gaea_schema::uniform(3);
  const auto p = geometry::partition_mesh(m, o);
  std::vector<std::uint32_t> owner(m.faces.size());
  for (std::size_t f = 0; f < owner.size(); ++f) owner[f] = p.fragments.fragment_of_face[f] % agents;
  return owner;
}

// The exact-mask jigsaw of P agents for one view, and the reference.
std::pair<rgba_image, rgba_image> jigsaw_and_reference(gl_renderer& r, const geometry::triangle_mesh& m,
                                                       std::uint32_t agents, const camera& cam, jigsaw_counts& counts) {
  r.set_owners(owners_for(m, agents));
  std::vector<encoded_sub_image> parts;
  for (std::uint32_t a = 0; a < agents; ++a) parts.push_back(encode_active_pixels(r.render_agent_exact(cam, a)));
  return {composite_jigsaw(parts, &counts), r.render_reference(cam)};
}

} // namespace

TEST_CASE("odd_image_sizes: reference and exact jigsaw at 1x1, 509x503, 997x1, 1024x768, 1920x1080", "[render]") {
  context();
  const auto sphere = geometry::gaea_sphere_mesh(8);
  const auto bounds = bounds_of(sphere);
  for (const auto& [w, h] : {std::pair{1, 1}, {509, 503}, {997, 1}, {1024, 768}, {1920, 1080}}) {
    INFO(w << "x" << h);
    gl_renderer r(w, h);
    r.set_scene(sphere, bounds);
    const camera cam = orbit_camera(bounds, 30.0, 20.0, double(w) / h);
    jigsaw_counts counts;
    const auto [jigsaw, reference] = jigsaw_and_reference(r, sphere, 3, cam, counts);
    REQUIRE(reference.width == w);
    REQUIRE(reference.height == h);
    // The sphere covers the image centre.
    CHECK(reference.at(w / 2, h / 2)[3] == alpha_owned);
    const auto d = compare_images(reference, jigsaw);
    CHECK(d.mismatched == 0);
    CHECK(counts.conflicts == 0);
    CHECK(counts.holes == 0);
  }
}

TEST_CASE("gl_renderer: sizes of 0 or beyond the driver's limit are refused", "[render]") {
  context();
  for (const auto& [w, h] : {std::pair{0, 10}, {10, 0}, {-1, 5}, {1 << 20, 4}}) {
    INFO(w << "x" << h);
    CHECK_THROWS_WITH(gl_renderer(w, h), Catch::Contains("image size") && Catch::Contains("limit"));
  }
}

TEST_CASE("composite_jigsaw: equals the single-node reference with exact masks, bunny, P = 2 to 8", "[render]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "the exactness test renders the thesis's bunny");
  if (!bunny) return;
  context();
  const auto bounds = bounds_of(*bunny);
  gl_renderer r(512, 384);
  r.set_scene(*bunny, bounds);
  for (double yaw : {0.0, 97.0, 221.0})
    for (std::uint32_t p = 2; p <= 8; ++p) {
      INFO("yaw " << yaw << " P " << p);
      jigsaw_counts counts;
      const auto [jigsaw, reference] = jigsaw_and_reference(r, *bunny, p, orbit_camera(bounds, yaw, 15.0, 512.0 / 384.0), counts);
      const auto d = compare_images(reference, jigsaw);
      CHECK(d.mismatched == 0);
      CHECK(counts.conflicts == 0);
      CHECK(counts.holes == 0);
      CHECK(counts.claimed > 10'000);
    }
}

TEST_CASE("composite_jigsaw: equals the single-node reference with exact masks, dragon, P = 2 to 8", "[render][slow]") {
  const auto* dragon = testing::need_mesh("dragon.ply", "the exactness test renders the thesis's dragon");
  if (!dragon) return;
  context();
  const auto bounds = bounds_of(*dragon);
  gl_renderer r(512, 384);
  r.set_scene(*dragon, bounds);
  for (double yaw : {0.0, 140.0})
    for (std::uint32_t p = 2; p <= 8; ++p) {
      INFO("yaw " << yaw << " P " << p);
      jigsaw_counts counts;
      const auto [jigsaw, reference] = jigsaw_and_reference(r, *dragon, p, orbit_camera(bounds, yaw, -10.0, 512.0 / 384.0), counts);
      CHECK(compare_images(reference, jigsaw).mismatched == 0);
      CHECK(counts.conflicts == 0);
      CHECK(counts.holes == 0);
    }
}

TEST_CASE("composite_jigsaw: counts conflicts and holes deterministically", "[render]") {
  rgba_image a{2, 2, std::vector<std::uint8_t>(16, 0)}, b = a;
  // Pixel 0: both own it (conflict: a wins). Pixel 1: b masks it, nobody owns it (hole).
  a.pixels[0] = 10, a.pixels[3] = alpha_owned;
  b.pixels[0] = 20, b.pixels[3] = alpha_owned;
  b.pixels[7] = alpha_masked;
  b.pixels[8] = 30, b.pixels[11] = alpha_owned;
  const std::vector<encoded_sub_image> parts{encode_active_pixels(a), encode_active_pixels(b)};
  jigsaw_counts c;
  const auto frame = composite_jigsaw(parts, &c);
  CHECK(c.conflicts == 1);
  CHECK(c.holes == 1);
  CHECK(c.claimed == 2);
  CHECK(frame.pixels[0] == 10);
  CHECK(frame.pixels[8] == 30);
  CHECK(frame.pixels[7] == 0);
  encoded_sub_image bad = parts[0];
  bad.bytes.resize(bad.bytes.size() - 1);
  CHECK_THROWS_AS(composite_jigsaw(std::vector<encoded_sub_image>{bad}), render_error);
  encoded_sub_image wrong = parts[0];
  wrong.width = 3;
  CHECK_THROWS_WITH(composite_jigsaw(std::vector<encoded_sub_image>{parts[0], wrong}), Catch::Contains("frame"));
}

TEST_CASE("composite_depth: classical sort-last of random polygon sets matches the reference", "[render]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "the baseline renders the thesis's bunny");
  if (!bunny) return;
  context();
  const auto bounds = bounds_of(*bunny);
  gl_renderer r(512, 384);
  r.set_scene(*bunny, bounds);
  const camera cam = orbit_camera(bounds, 45.0, 10.0, 512.0 / 384.0);
  std::mt19937 rng(5);
  std::vector<std::vector<std::uint32_t>> sets(4);
  for (std::uint32_t f = 0; f < bunny->faces.size(); ++f) sets[rng() % 4].push_back(f);
  std::vector<encoded_sub_image> parts;
  for (const auto& s : sets) {
    depth_image depth;
    const auto set = r.scene_faces(s);
    const auto color = r.render_with_depth(cam, *set, depth);
    parts.push_back(encode_color_depth(color, depth));
  }
  const auto d = compare_images(r.render_reference(cam), composite_depth(parts));
  WARN("classic sort-last, 4 random sets: " << d.mismatched << " of " << d.pixels << " pixels differ");
  // Only exact depth ties between different nodes can resolve otherwise than in one pass:
  // measured 0 (llvmpipe); 20 pixels (1e-4) allowed for another driver's rasterizer.
  CHECK(d.mismatched <= 20);
}

TEST_CASE("composite_jigsaw: flattened masks stay close to the reference on the bunny", "[render]") {
  const auto* bunny = testing::need_mesh("bunny.ply", "mask error is measured on the thesis's bunny");
  if (!bunny) return;
  context();
  geometry::partition_options o;
  o.schema = geometry::gaea_schema::uniform(3);
  o.weeding = geometry::weeding_options{};
  const auto p = geometry::partition_mesh(*bunny, o);
  geometry::mask_options mo;
  mo.tolerance = 0.005;
  const auto masks = geometry::flatten_fragments(*bunny, p.fragments, mo);
  const auto bounds = bounds_of(*bunny);
  gl_renderer r(512, 384);
  r.set_scene(*bunny, bounds);
  const std::uint32_t agents = 4;
  std::vector<encoded_sub_image> parts;
  const camera cam = orbit_camera(bounds, 60.0, 15.0, 512.0 / 384.0);
  for (std::uint32_t a = 0; a < agents; ++a) {
    std::vector<std::uint32_t> own;
    std::vector<glm::dvec3> vertices = bunny->vertices;
    std::vector<std::array<std::uint32_t, 3>> others;
    for (std::uint32_t f = 0; f < bunny->faces.size(); ++f)
      if (p.fragments.fragment_of_face[f] % agents == a) own.push_back(f);
    for (std::size_t k = 0; k < masks.masks.size(); ++k)
      if (k % agents != a) others.insert(others.end(), masks.masks[k].triangles.begin(), masks.masks[k].triangles.end());
    const auto own_set = r.scene_faces(own);
    const auto mask_set = r.mask_triangles(vertices, others);
    parts.push_back(encode_active_pixels(r.render_agent(cam, *own_set, mask_set.get())));
  }
  jigsaw_counts counts;
  const auto frame = composite_jigsaw(parts, &counts);
  const auto d = compare_images(r.render_reference(cam), frame);
  WARN("flattened masks (tolerance 0.005), 4 agents: " << d.mismatched << " of " << counts.claimed
                                                       << " covered pixels differ, conflicts " << counts.conflicts
                                                       << ", holes " << counts.holes << ", PSNR " << d.psnr_db << " dB");
  // Measured 51 of 196,608 pixels and 41.5 dB (llvmpipe): held to twice the pixels, 3 dB less.
  CHECK(d.mismatched <= 102);
  CHECK(d.psnr_db > 38.5);
}

TEST_CASE("gl_renderer: time_face_groups gives every group a time", "[render]") {
  context();
  const auto sphere = geometry::gaea_sphere_mesh(16);
  const auto bounds = bounds_of(sphere);
  gl_renderer r(320, 240);
  r.set_scene(sphere, bounds);
  std::vector<std::uint32_t> group(sphere.faces.size());
  for (std::size_t f = 0; f < group.size(); ++f) group[f] = static_cast<std::uint32_t>(f % 7);
  double wall = 0.0;
  const auto ms = r.time_face_groups(orbit_camera(bounds, 0, 0, 320.0 / 240), group, 7, &wall);
  REQUIRE(ms.size() == 7);
  for (double t : ms) CHECK(t > 0.0);
  CHECK(wall > 0.0);
  CHECK_THROWS_AS(r.time_face_groups(orbit_camera(bounds, 0, 0, 1.0), std::vector<std::uint32_t>(3, 0), 1), render_error);
}
