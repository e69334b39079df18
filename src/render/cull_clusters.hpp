#pragma once
/// Per-view culling of clusters (issue 12): which clusters of triangles can change a pixel.

#include <array>
#include <optional>
#include <span>
#include <vector>

#include <glm/mat4x4.hpp>

#include "geometry/build_clusters.hpp"
#include "render/camera.hpp"
#include "render/depth_pyramid.hpp"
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

/// The per-view tests of one cluster at a time (visible_clusters's, and the occlusion test's
/// inputs): positions relative to the scene's centre, as uploaded.
class cluster_view {
public:
  cluster_view(const camera& cam, int width, int height);
  /// The bounding sphere lies wholly outside one of the six frustum planes.
  bool outside_frustum(const geometry::cluster& c) const;
  /// Every triangle faces away from the eye (meshoptimizer's perspective cone test, with a
  /// margin that keeps edge-on triangles); never for a cluster without a cone.
  bool faces_away(const geometry::cluster& c) const;
  /// The screen rectangle of the sphere's bounding box (rows from the top), unclipped.
  pixel_rect rect(const geometry::cluster& c) const;
  /// The reversed window depth of the sphere's nearest point along the view axis, widened by
  /// the float margin of rasterized depth (1e-6 relative); nullopt when the sphere reaches the
  /// near plane (then nothing can be said).
  std::optional<float> nearest_depth(const geometry::cluster& c) const;
  /// The reversed depth of the cluster's slab face toward the eye, affine over the image: no
  /// triangle of the cluster is nearer than it along any ray. nullopt without a slab, or with
  /// the eye inside it.
  std::optional<depth_bound> surface_bound(const geometry::cluster& c) const;

private:
  const camera& cam_;
  int width_, height_;
  glm::dmat4 view_, inverse_projection_;
  glm::dvec3 eye_;
  std::array<glm::dvec4, 6> planes_;
};

/// Ranges of the clusters that pass every test from `cam`, in cluster order (positions relative
/// to the scene's centre, as uploaded). Conservative: a skipped cluster draws no pixel that a
/// drawn one would not (back), none in view (frustum), or none in front of an own pixel (masks).
std::vector<gl_renderer::triangle_range> visible_clusters(std::span<const geometry::cluster> clusters, const camera& cam,
                                                          int width, int height, const cull_test& test);

/// The eye of a camera, in the frame of the positions (relative to the scene's centre).
glm::dvec3 eye_of(const camera& cam);

} // namespace ecove::render
