#pragma once
/// How far an image is from the reference.

#include <cstddef>

#include "render/image.hpp"

namespace ecove::render {

struct image_difference {
  std::size_t pixels = 0;     ///< in the image
  std::size_t mismatched = 0; ///< pixels with any channel different
  double mismatched_share = 0.0;
  /// Pixels with a channel off by more than `visible_error` of 255: a shading change a level of
  /// detail makes (its normals interpolated over larger triangles) stays mostly below it.
  std::size_t visibly_wrong = 0;
  static constexpr int visible_error = 16;
  int max_channel_error = 0;  ///< 0..255
  double psnr_db = 0.0;       ///< over RGBA; infinity when identical
  /// Pixels of the model in the reference (not background) that the image leaves empty: holes.
  std::size_t holes = 0;
  /// 2x2 blocks of hole pixels: 0 when no hole is wider than one pixel (a slit one pixel wide,
  /// even a diagonal one, has none).
  std::size_t wide_hole_blocks = 0;
};

/// Throws render_error when the sizes differ.
image_difference compare_images(const rgba_image& reference, const rgba_image& image);

/// A picture of the difference (like the thesis's Figure 4.8): matching pixels as a faint gray
/// copy of the reference, mismatches in red, brighter for larger errors.
rgba_image difference_image(const rgba_image& reference, const rgba_image& image);

} // namespace ecove::render
