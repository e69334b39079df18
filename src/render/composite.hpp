#pragma once
/// Compositing sub-images into the frame: the depth-free jigsaw, and classical z-compositing.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "render/encode_active_pixels.hpp"
#include "render/image.hpp"

namespace ecove::render {

struct jigsaw_counts {
  std::size_t claimed = 0;   ///< pixels some agent shaded
  std::size_t conflicts = 0; ///< pixels two or more agents shaded (the lowest agent index wins)
  std::size_t holes = 0;     ///< pixels covered by some agent's mask that no agent shaded (left empty)
};

/// Pieces encoded jigsaw sub-images together with no depth: each pixel takes the color of the
/// first sub-image (in the given order) that owns it. With exact masks every covered pixel
/// has exactly one owner, so conflicts and holes are 0. Deterministic. All sub-images must
/// have the frame's size (else render_error).
/// `owners` (may be null) gets, per pixel, the index of the part whose colour it took, 255 for
/// none: the live view's colouring by owner.
rgba_image composite_jigsaw(std::span<const encoded_sub_image> parts, jigsaw_counts* counts = nullptr,
                            std::vector<std::uint8_t>* owners = nullptr);

/// Classical sort-last: each pixel takes the color of the nearest active pixel over all parts
/// (encode_color_depth), ties to the lower part index.
rgba_image composite_depth(std::span<const encoded_sub_image> parts, std::vector<std::uint8_t>* owners = nullptr);

} // namespace ecove::render
