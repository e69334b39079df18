#pragma once
/// Frames for the live view, encoded in memory: JPEG (libturbojpeg) or PNG (libpng), both RGB
/// (the background's alpha is dropped: it is black either way).

#include <cstdint>
#include <vector>

#include "render/image.hpp"

namespace ecove::web {

/// Encodes JPEG with one reusable libturbojpeg handle (not thread-safe: one per thread).
class jpeg_encoder {
public:
  jpeg_encoder();
  ~jpeg_encoder();
  jpeg_encoder(const jpeg_encoder&) = delete;
  jpeg_encoder& operator=(const jpeg_encoder&) = delete;
  /// quality 1..100, 4:2:0 chroma; std::runtime_error with libturbojpeg's message on failure.
  std::vector<std::uint8_t> encode(const render::rgba_image& image, int quality);

private:
  void* handle_;
};

/// PNG, zlib level 1 (a frame is sent once: speed over size); std::runtime_error on failure.
std::vector<std::uint8_t> encode_png(const render::rgba_image& image);

/// The image tinted by owner: each pixel `owners` names (a sub-image's index, 255: nobody)
/// takes that owner's colour from a fixed palette, scaled by the pixel's brightness so the
/// shape still reads. Pixels of nobody stay as they are.
render::rgba_image tint_by_owner(const render::rgba_image& image, const std::vector<std::uint8_t>& owners);

/// The palette tint_by_owner uses (RGB), for the page's legend: owner i has colour i % size.
const std::vector<std::uint32_t>& owner_palette();

} // namespace ecove::web
