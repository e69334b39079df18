#pragma once
/// A hierarchical-Z pyramid on the CPU (issue 27): the farthest depth drawn so far per tile, at
/// tiles of 2 px and up by halves, built from a depth read-back. It says whether a cluster could
/// still pass the depth test anywhere under its screen rectangle (occlusion culling).

#include <algorithm>
#include <span>
#include <vector>

#include "render/camera.hpp"

namespace ecove::render {

/// An affine bound on a planar surface's reversed depth over the image: at most
/// a x + b y + c at pixel position (x, y) (pixel edges, rows from the top). A plane's window
/// depth is affine in screen position, so the bound over a rectangle is at one of its corners.
struct depth_bound {
  double a = 0.0, b = 0.0, c = 0.0;
  double max_over(double x0, double y0, double x1, double y1) const {
    return c + std::max(a * x0, a * x1) + std::max(b * y0, b * y1);
  }
};

class depth_pyramid {
public:
  /// Pixels per side of a level-0 texel. Finer culls more near silhouettes, where a texel holds
  /// background: at 8, 4, 2 and 1 px the dragon drew 65%, 62%, 59% and 58% of its own
  /// triangles (docs/occlusion.md); building the pyramid costs about 1 ms at 1024 x 768.
  static constexpr int base_tile = 2;
  /// may_show reads the finest level at which a rectangle spans at most span x span texels.
  static constexpr int span = 16;

  depth_pyramid() = default;
  /// From the reversed window depth (camera.hpp: nearer is larger, 0 is the far plane and the
  /// clear value) of `region` of a width x height image, as glReadPixels gives it: rows from
  /// the bottom of the region. Pixels outside `region` hide everything: the caller draws only
  /// inside it (the scissor rectangle).
  depth_pyramid(int width, int height, const pixel_rect& region, std::span<const float> depth);

  /// Whether a surface whose nearest point has reversed depth `nearest` could pass the depth
  /// test (GL_GREATER) at some pixel of `r` (rows from the top; clipped to the image): some
  /// texel under it holds a farther (smaller) depth. Conservative: true unless every pixel of
  /// `r` has drawn depth >= nearest. An empty `r` is false.
  bool may_show(const pixel_rect& r, float nearest) const;
  /// The same for a surface whose depth is also at most `bound` (times 1 + 1e-6, for float
  /// rasterization) at every pixel: a texel is compared with the lesser of the two there.
  bool may_show(const pixel_rect& r, float nearest, const depth_bound& bound) const;

  int levels() const { return static_cast<int>(levels_.size()); }
  bool empty() const { return levels_.empty(); }

private:
  struct level {
    int columns = 0, rows = 0; ///< texels, rows from the top
    std::vector<float> far;    ///< the smallest reversed depth under each texel
  };
  int width_ = 0, height_ = 0;
  std::vector<level> levels_;
};

} // namespace ecove::render
