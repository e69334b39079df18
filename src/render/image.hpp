#pragma once
/// Images as they leave the GPU: RGBA8 color and float depth, row 0 at the top.

#include <cstdint>
#include <filesystem>
#include <string>
#include <stdexcept>
#include <vector>

namespace ecove::render {

/// Thrown for sizes of 0 or beyond the GL limit, and for GL failures.
class render_error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct rgba_image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels; ///< width * height * 4, RGBA, row 0 at the top
  std::uint8_t* at(int x, int y) { return pixels.data() + 4 * (static_cast<std::size_t>(y) * width + x); }
  const std::uint8_t* at(int x, int y) const { return pixels.data() + 4 * (static_cast<std::size_t>(y) * width + x); }
};

struct depth_image {
  int width = 0, height = 0;
  std::vector<float> depth; ///< reversed window depth in [0, 1] (camera.hpp): 1 near, 0 far and where nothing was drawn
};

/// Alpha of a sub-image pixel says who it belongs to (see gl_renderer::render_agent).
inline constexpr std::uint8_t alpha_empty = 0;  ///< nothing drawn: background
inline constexpr std::uint8_t alpha_masked = 1; ///< another agent's mask is in front: no color
inline constexpr std::uint8_t alpha_owned = 255;///< this agent's shaded surface

/// Writes an 8-bit RGBA PNG atomically; throws std::runtime_error naming the file.
void write_png(const std::filesystem::path& file, const rgba_image& image);

/// Reads any PNG as 8-bit RGBA (libpng's simplified API); throws std::runtime_error naming the
/// file and libpng's message.
rgba_image read_png(const std::filesystem::path& file);

/// Pixels of a shaded surface (alpha_owned): in a composited frame, the model's pixels.
std::size_t covered_pixels(const rgba_image& image);

/// "frame_0007.png" for ("frame", 7): the names of a run's per-frame images.
std::string frame_file_name(const char* what, std::uint64_t frame);

/// Removes the per-frame images an earlier run left in `dir` (frame_, reference_ and diff_
/// followed by digits and ".png"; nothing else), so that a shorter run does not leave frames of
/// a longer one beside its own. Returns how many; throws std::runtime_error naming a file it
/// cannot remove. A missing folder has none.
std::size_t remove_frame_files(const std::filesystem::path& dir);

} // namespace ecove::render
