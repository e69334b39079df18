// The default picture has no holes (issue 30): `ecove render MESH` with every default (complement
// masks, 4 agents, 640x480, zoomed to fit) against the single-node reference it draws beside it,
// on the suite meshes and on generated CAD-like shapes. A wrong pixel is any channel off; a hole
// is a pixel of the model that no agent shaded, counted by connected component and measured by
// width: one 2x2 block of hole pixels makes it wider than one pixel.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "render/compare_images.hpp"
#include "render/image.hpp"
#include "run_ecove.hpp"
#include "test_meshes.hpp"

namespace fs = std::filesystem;
using namespace ecove;

namespace {

struct holes {
  std::size_t pixels = 0, components = 0;
  bool wider_than_a_pixel = false;
};

/// Pixels of the model in `reference` that `frame` leaves empty, by 4-connected component.
holes holes_in(const render::rgba_image& reference, const render::rgba_image& frame) {
  const int w = reference.width, h = reference.height;
  std::vector<std::uint8_t> hole(std::size_t(w) * h, 0);
  holes out;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (reference.at(x, y)[3] != render::alpha_empty && frame.at(x, y)[3] == render::alpha_empty) {
        hole[std::size_t(y) * w + x] = 1;
        ++out.pixels;
      }
  for (int y = 0; y + 1 < h; ++y)
    for (int x = 0; x + 1 < w; ++x) {
      const std::size_t i = std::size_t(y) * w + x;
      if (hole[i] && hole[i + 1] && hole[i + w] && hole[i + w + 1]) out.wider_than_a_pixel = true;
    }
  std::vector<std::size_t> stack;
  for (std::size_t i = 0; i < hole.size(); ++i) {
    if (hole[i] != 1) continue;
    ++out.components;
    stack = {i};
    hole[i] = 2;
    while (!stack.empty()) {
      const std::size_t p = stack.back();
      stack.pop_back();
      const int x = int(p % w), y = int(p / w);
      for (const auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
        const std::size_t q = std::size_t(ny) * w + nx;
        if (hole[q] == 1) hole[q] = 2, stack.push_back(q);
      }
    }
  }
  return out;
}

/// Runs `ecove render FILE` with the defaults but `frames`, and checks every frame.
void check_defaults(const std::string& name, const std::string& file, unsigned frames) {
  INFO(name);
  const fs::path dir = testing::temp_dir();
  const auto r = testing::run_ecove("render \"" + file + "\" --frames " + std::to_string(frames) + " -o \"" + dir.string() + "\"");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  double worst_share = 0.0;
  std::size_t hole_pixels = 0, hole_components = 0;
  bool wide = false;
  for (unsigned f = 0; f < frames; ++f) {
    const auto frame = render::read_png(dir / render::frame_file_name("frame", f));
    const auto reference = render::read_png(dir / render::frame_file_name("reference", f));
    REQUIRE(render::covered_pixels(reference) > 1000); // the model is in the picture
    const auto d = render::compare_images(reference, frame);
    worst_share = std::max(worst_share, d.mismatched_share);
    const holes hs = holes_in(reference, frame);
    CHECK(d.holes == hs.pixels); // compare_images counts them too (ecove render's summary)
    CHECK((d.wide_hole_blocks > 0) == hs.wider_than_a_pixel);
    hole_pixels += hs.pixels;
    hole_components += hs.components;
    wide = wide || hs.wider_than_a_pixel;
  }
  std::printf("mask accuracy: %-22s worst frame %.4f%% of pixels wrong, %zu hole pixels in %zu holes over %u frames%s\n",
              name.c_str(), 100.0 * worst_share, hole_pixels, hole_components, frames, wide ? ", one wider than a pixel" : "");
  CHECK(worst_share <= 0.001);
  CHECK_FALSE(wide);
  fs::remove_all(dir);
}

} // namespace

TEST_CASE("hole counting: components by 4-connectivity, and a 2x2 block is wider than a pixel", "[app]") {
  render::rgba_image ref{8, 6, std::vector<std::uint8_t>(8 * 6 * 4, 255)}, frame = ref;
  const auto clear = [&](int x, int y) { frame.at(x, y)[3] = render::alpha_empty; };
  clear(1, 1), clear(2, 2), clear(3, 3); // a diagonal slit: three holes, each one pixel
  auto h = holes_in(ref, frame);
  CHECK(h.pixels == 3);
  CHECK(h.components == 3);
  CHECK_FALSE(h.wider_than_a_pixel);
  clear(5, 1), clear(5, 2), clear(5, 3), clear(5, 4); // a one-pixel-wide line: one hole
  h = holes_in(ref, frame);
  CHECK(h.components == 4);
  CHECK_FALSE(h.wider_than_a_pixel);
  clear(6, 3), clear(6, 4); // the line's end widened to 2x2
  h = holes_in(ref, frame);
  CHECK(h.components == 4);
  CHECK(h.wider_than_a_pixel);
  ref.at(0, 0)[3] = render::alpha_empty; // background in both is no hole
  frame.at(0, 0)[3] = render::alpha_empty;
  CHECK(holes_in(ref, frame).pixels == 9);
}

TEST_CASE("default picture: complement masks leave at most 0.1% of pixels wrong and no hole wider than a pixel, CAD-like shapes",
          "[app]") {
  // Each shape small (exact masks: too few faces to simplify) and large (simplified, within
  // scene.mask_error's pixel), built by name as a user would (geometry/cad_shapes.hpp).
  for (const char* shape : {"torus-knot:300", "torus-knot:1200", "pipe:256", "plate:512", "filleted-box:64", "pipe:64"})
    check_defaults(shape, shape, 6);
}

TEST_CASE("default picture: complement masks leave at most 0.1% of pixels wrong and no hole wider than a pixel, suite meshes",
          "[app]") {
  for (const char* name : {"bunny.ply", "horse.ply", "igea.ply", "armadillo.off", "fandisk.obj", "rocker_arm.obj", "blade.off",
                           "torus.stl", "bunny_low.obj"}) {
    const auto path = geometry::find_mesh(name);
    if (!path) {
      testing::mesh_missing(name, "the default picture of every suite mesh");
      return;
    }
    check_defaults(name, path->string(), 6);
  }
}

TEST_CASE("default picture: complement masks leave at most 0.1% of pixels wrong and no hole wider than a pixel, dragon",
          "[app][slow]") {
  const auto path = geometry::find_mesh("dragon.ply");
  if (!path) return testing::mesh_missing("dragon.ply", "the default picture of the dragon");
  check_defaults("dragon.ply", path->string(), 6);
}
