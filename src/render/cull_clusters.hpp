#pragma once
/// Per-view culling of clusters (issue 12): which clusters of triangles can change a pixel.

#include <optional>
#include <span>
#include <vector>

#include "geometry/build_clusters.hpp"
#include "render/camera.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::render {

struct cull_test {
  bool back = false;      ///< skip clusters whose normal cone faces away (triangles wound counter-clockwise in front)
  bool frustum = true;    ///< skip clusters whose bounding sphere is outside the view frustum
  /// Masks only: a cluster is kept only where it can hide an own pixel: its screen rectangle
  /// meets `own_rect` and, with `tiles`, some tile under it holds an own pixel deeper than the
  /// cluster's nearest point.
  std::optional<pixel_rect> own_rect;
  const depth_tiles* tiles = nullptr;
};

/// Ranges of the clusters that pass every test from `cam`, in cluster order (positions relative
/// to the scene's centre, as uploaded). Conservative: a skipped cluster draws no pixel that a
/// drawn one would not (back), none in view (frustum), or none in front of an own pixel (masks).
std::vector<gl_renderer::triangle_range> visible_clusters(std::span<const geometry::cluster> clusters, const camera& cam,
                                                          int width, int height, const cull_test& test);

/// The eye of a camera, in the frame of the positions (relative to the scene's centre).
glm::dvec3 eye_of(const camera& cam);

} // namespace ecove::render
