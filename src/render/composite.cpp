#include "render/composite.hpp"

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "geometry/byte_io.hpp"

namespace ecove::render {
namespace {

void check_sizes(std::span<const encoded_sub_image> parts) {
  if (parts.empty()) throw render_error("composite: no sub-images");
  for (const auto& p : parts)
    if (p.width != parts[0].width || p.height != parts[0].height)
      throw render_error("composite: sub-image " + std::to_string(p.width) + "x" + std::to_string(p.height) +
                         " in a " + std::to_string(parts[0].width) + "x" + std::to_string(parts[0].height) + " frame");
}

std::uint32_t get_u32(const std::uint8_t* p) { return bytes::load<std::uint32_t>(p); }

void corrupt() { throw render_error("composite: sub-image stream is malformed"); }

// Walks the runs of one encoded part: on_run(header, first pixel, length, payload) for each,
// where the payload holds `bytes_per_active` bytes per pixel of an active run (is_active(header)).
// Checks that runs and payloads stay inside the stream and the frame and cover it exactly.
template <class Active, class OnRun>
void for_each_run(const encoded_sub_image& part, std::size_t n, std::uint32_t length_mask,
                  std::size_t bytes_per_active, Active&& is_active, OnRun&& on_run) {
  const std::uint8_t* p = part.bytes.data();
  const std::uint8_t* end = p + part.bytes.size();
  std::size_t pixel = 0;
  while (p < end) {
    if (end - p < 4) corrupt();
    const std::uint32_t header = get_u32(p);
    p += 4;
    const std::uint32_t length = header & length_mask;
    if (pixel + length > n) corrupt();
    const std::size_t payload = is_active(header) ? bytes_per_active * length : 0;
    if (static_cast<std::size_t>(end - p) < payload) corrupt();
    on_run(header, pixel, length, p);
    p += payload;
    pixel += length;
  }
  if (pixel != n) corrupt();
}

} // namespace

rgba_image composite_jigsaw(std::span<const encoded_sub_image> parts, jigsaw_counts* counts,
                            std::vector<std::uint8_t>* owners) {
  check_sizes(parts);
  const std::size_t n = static_cast<std::size_t>(parts[0].width) * parts[0].height;
  rgba_image frame{parts[0].width, parts[0].height, std::vector<std::uint8_t>(4 * n, 0)};
  std::vector<std::uint8_t> covered(counts ? n : 0, 0);
  if (owners) owners->assign(n, 255);
  jigsaw_counts c;
  for (std::size_t index = 0; index < parts.size(); ++index) {
    const auto& part = parts[index];
    for_each_run(part, n, 0x3fffffffu, 3, [](std::uint32_t h) { return (h >> 30) == 2; },
                 [&](std::uint32_t header, std::size_t pixel, std::uint32_t length, const std::uint8_t* p) {
                   const std::uint32_t type = header >> 30;
                   if (type > 2) corrupt();
                   if (type == 2) {
                     std::uint8_t* d = frame.pixels.data() + 4 * pixel;
                     for (std::uint32_t k = 0; k < length; ++k, d += 4, p += 3) {
                       if (d[3] == alpha_owned) { // claimed by an earlier part
                         ++c.conflicts;
                         continue;
                       }
                       std::memcpy(d, p, 3);
                       d[3] = alpha_owned;
                       if (owners) (*owners)[pixel + k] = static_cast<std::uint8_t>(std::min<std::size_t>(index, 254));
                     }
                   } else if (type == 1 && counts) {
                     std::memset(covered.data() + pixel, 1, length);
                   }
                 });
  }
  if (counts) {
    for (std::size_t i = 0; i < n; ++i) {
      const bool owned = frame.pixels[4 * i + 3] == alpha_owned;
      c.claimed += owned;
      c.holes += covered[i] && !owned;
    }
    *counts = c;
  }
  return frame;
}

rgba_image composite_depth(std::span<const encoded_sub_image> parts, std::vector<std::uint8_t>* owners) {
  check_sizes(parts);
  const std::size_t n = static_cast<std::size_t>(parts[0].width) * parts[0].height;
  rgba_image frame{parts[0].width, parts[0].height, std::vector<std::uint8_t>(4 * n, 0)};
  std::vector<float> z(n, 0.0f); // reversed depth: larger is nearer, 0 the far plane
  if (owners) owners->assign(n, 255);
  for (std::size_t index = 0; index < parts.size(); ++index) {
    const auto& part = parts[index];
    for_each_run(part, n, 0x7fffffffu, 7, [](std::uint32_t h) { return (h & 0x80000000u) != 0; },
                 [&](std::uint32_t header, std::size_t pixel, std::uint32_t length, const std::uint8_t* p) {
                   if (!(header & 0x80000000u)) return;
                   for (std::uint32_t k = 0; k < length; ++k, p += 7) {
                     const float d = bytes::load<float>(p + 3);
                     const std::size_t i = pixel + k;
                     if (d > z[i]) { // strict: ties keep the earlier part
                       z[i] = d;
                       std::memcpy(frame.pixels.data() + 4 * i, p, 3);
                       frame.pixels[4 * i + 3] = alpha_owned;
                       if (owners) (*owners)[i] = static_cast<std::uint8_t>(std::min<std::size_t>(index, 254));
                     }
                   }
                 });
  }
  return frame;
}

} // namespace ecove::render
