#include "render/compare_images.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

namespace ecove::render {
namespace {
void check(const rgba_image& a, const rgba_image& b) {
  if (a.width != b.width || a.height != b.height)
    throw render_error("compare_images: " + std::to_string(a.width) + "x" + std::to_string(a.height) + " against " +
                       std::to_string(b.width) + "x" + std::to_string(b.height));
}
} // namespace

image_difference compare_images(const rgba_image& reference, const rgba_image& image) {
  check(reference, image);
  image_difference d;
  d.pixels = static_cast<std::size_t>(reference.width) * reference.height;
  double sq = 0.0;
  for (std::size_t i = 0; i < d.pixels; ++i) {
    bool differs = false, visible = false;
    for (int k = 0; k < 4; ++k) {
      const int e = std::abs(int(reference.pixels[4 * i + k]) - int(image.pixels[4 * i + k]));
      differs |= e != 0;
      visible |= e > image_difference::visible_error;
      d.max_channel_error = std::max(d.max_channel_error, e);
      sq += double(e) * e;
    }
    d.mismatched += differs;
    d.visibly_wrong += visible;
  }
  const int w = reference.width, h = reference.height;
  const auto hole = [&](int x, int y) { return reference.at(x, y)[3] != alpha_empty && image.at(x, y)[3] == alpha_empty; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (hole(x, y)) {
        ++d.holes;
        d.wide_hole_blocks += x + 1 < w && y + 1 < h && hole(x + 1, y) && hole(x, y + 1) && hole(x + 1, y + 1);
      }
  d.mismatched_share = d.pixels ? double(d.mismatched) / double(d.pixels) : 0.0;
  const double mse = d.pixels ? sq / (4.0 * double(d.pixels)) : 0.0;
  d.psnr_db = mse > 0.0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : std::numeric_limits<double>::infinity();
  return d;
}

rgba_image difference_image(const rgba_image& reference, const rgba_image& image) {
  check(reference, image);
  rgba_image out{reference.width, reference.height, std::vector<std::uint8_t>(reference.pixels.size())};
  for (std::size_t i = 0; i < out.pixels.size() / 4; ++i) {
    int e = 0;
    for (int k = 0; k < 4; ++k) e = std::max(e, std::abs(int(reference.pixels[4 * i + k]) - int(image.pixels[4 * i + k])));
    std::uint8_t* o = out.pixels.data() + 4 * i;
    if (e == 0) {
      const std::uint8_t g = static_cast<std::uint8_t>(40 + (reference.pixels[4 * i] * 60) / 255);
      o[0] = o[1] = o[2] = g;
    } else {
      o[0] = static_cast<std::uint8_t>(std::min(255, 128 + e));
      o[1] = o[2] = 0;
    }
    o[3] = 255;
  }
  return out;
}

} // namespace ecove::render
