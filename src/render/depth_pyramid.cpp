#include "render/depth_pyramid.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace ecove::render {

depth_pyramid::depth_pyramid(int width, int height, const pixel_rect& region, std::span<const float> depth)
    : width_(width), height_(height) {
  const pixel_rect r = intersect(region, {0, 0, width, height});
  const int w = r.empty() ? 0 : r.x1 - r.x0, h = r.empty() ? 0 : r.y1 - r.y0;
  if (depth.size() != static_cast<std::size_t>(w) * h) throw std::invalid_argument("depth_pyramid: depth does not match the region");
  level l0;
  l0.columns = (width + base_tile - 1) / base_tile;
  l0.rows = (height + base_tile - 1) / base_tile;
  // Pixels outside the region are never drawn (the scissor), so they hide everything.
  l0.far.assign(static_cast<std::size_t>(l0.columns) * l0.rows, 2.0f);
  for (int j = 0; j < h; ++j) {
    const int y = r.y1 - 1 - j; // image row, from the top
    float* row = l0.far.data() + static_cast<std::size_t>(y / base_tile) * l0.columns;
    const float* in = depth.data() + static_cast<std::size_t>(j) * w;
    for (int i = 0; i < w; ++i) {
      float& t = row[(r.x0 + i) / base_tile];
      t = std::min(t, in[i]);
    }
  }
  levels_.push_back(std::move(l0));
  while (levels_.back().columns > 1 || levels_.back().rows > 1) {
    const level& a = levels_.back();
    level b;
    b.columns = (a.columns + 1) / 2;
    b.rows = (a.rows + 1) / 2;
    b.far.assign(static_cast<std::size_t>(b.columns) * b.rows, 2.0f);
    for (int y = 0; y < a.rows; ++y)
      for (int x = 0; x < a.columns; ++x) {
        float& t = b.far[static_cast<std::size_t>(y / 2) * b.columns + x / 2];
        t = std::min(t, a.far[static_cast<std::size_t>(y) * a.columns + x]);
      }
    levels_.push_back(std::move(b));
  }
}

namespace {
/// The level may_show reads for `r` (clipped, non-empty): the finest at which it spans at most
/// span x span texels.
int level_for(const pixel_rect& r, int levels, int base, int span) {
  int l = 0;
  while (l + 1 < levels && ((r.x1 - 1) >> l) / base - (r.x0 >> l) / base >= span) ++l;
  while (l + 1 < levels && ((r.y1 - 1) >> l) / base - (r.y0 >> l) / base >= span) ++l;
  return l;
}
} // namespace

bool depth_pyramid::may_show(const pixel_rect& rect, float nearest) const {
  return may_show(rect, nearest, depth_bound{0.0, 0.0, std::numeric_limits<double>::infinity()});
}

bool depth_pyramid::may_show(const pixel_rect& rect, float nearest, const depth_bound& bound) const {
  if (levels_.empty()) return !rect.empty(); // nothing read back: nothing hides
  const pixel_rect r = intersect(rect, {0, 0, width_, height_});
  if (r.empty()) return false;
  const int l = level_for(r, levels(), base_tile, span);
  const level& v = levels_[static_cast<std::size_t>(l)];
  const int size = base_tile << l;
  for (int ty = r.y0 / size; ty <= (r.y1 - 1) / size; ++ty)
    for (int tx = r.x0 / size; tx <= (r.x1 - 1) / size; ++tx) {
      const float far = v.far[static_cast<std::size_t>(ty) * v.columns + tx];
      if (!(far < nearest)) continue;
      // The texel's part of the rectangle, in pixel edges.
      const double x0 = std::max(tx * size, r.x0), x1 = std::min((tx + 1) * size, r.x1);
      const double y0 = std::max(ty * size, r.y0), y1 = std::min((ty + 1) * size, r.y1);
      const double most = bound.max_over(x0, y0, x1, y1);
      if (far < most * (1.0 + 1e-6)) return true;
    }
  return false;
}

} // namespace ecove::render
