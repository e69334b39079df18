#pragma once
/// What one rendering agent draws, uploaded once (issue 12): its own triangles and its masks,
/// each regrouped into clusters that a view skips whole (back-facing, outside the frustum, or,
/// for masks, unable to hide any own pixel). Used by the agent actor and by `ecove render`.

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/build_clusters.hpp"
#include "render/cull_clusters.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::render {

struct agent_scene_options {
  bool cull_back = false;  ///< back faces and back-facing clusters are not drawn (render.cull)
  bool front_ccw = true;   ///< false: the mesh winds inward; clusters are then never culled by cone
  bool scissor = true;     ///< draw only inside the own triangles' screen rectangle (render.scissor)
  bool depth_cull = false; ///< skip mask clusters behind the own surface (render.depth_cull)
  int depth_tile = 16;     ///< pixels per side of a coarse depth tile
  bool cull_clusters = true; ///< false: every cluster drawn (GL still culls back faces with cull_back)
  /// Occlusion culling (render.occlusion, issue 27): two passes, the clusters seen last frame
  /// first, then those a depth pyramid of that pass says may show. No pixel changes. Needs
  /// cull_clusters; replaces depth_cull.
  bool occlusion = false;
  geometry::cluster_options clusters;
};

/// Triangles drawn in the last frame, by kind, and the CPU time spent choosing them before the
/// draw began (the renderer's own timing covers the rest, the masks' choice included).
struct agent_draw_counts {
  std::size_t own = 0, masks = 0;
  double cull_ms = 0.0;
  /// Own clusters tested, and those skipped, by the first test each failed: frustum, normal
  /// cone, occlusion (the depth pyramid).
  std::size_t clusters = 0, culled_frustum = 0, culled_cone = 0, culled_occlusion = 0;
  std::size_t own_first = 0;   ///< of `own`, triangles drawn in the first pass (seen last frame)
  double pyramid_ms = 0.0;     ///< reading the first pass's depth back and building the pyramid
};

class agent_scene {
public:
  /// `renderer` holds the scene (set_scene) whose vertices `own` indexes; `centred` are those
  /// vertices in render space (camera.hpp), as uploaded. Masks have vertices of their own in
  /// scene units (converted with the same bounds). Either set may be empty.
  agent_scene(gl_renderer& renderer, std::span<const glm::vec3> centred, std::span<const std::array<std::uint32_t, 3>> own,
              const std::vector<glm::dvec3>& mask_vertices, std::span<const std::array<std::uint32_t, 3>> mask_triangles,
              const bounding_sphere& bounds, const agent_scene_options& o);

  /// Jigsaw: own clusters shaded, then the mask clusters that can hide an own pixel.
  rgba_image render(const camera& cam);
  /// Classical sort-last: own clusters shaded; color and depth read back.
  rgba_image render_with_depth(const camera& cam, depth_image& depth);

  const agent_draw_counts& last_counts() const { return counts_; }
  std::size_t own_clusters() const { return own_clusters_.size(); }
  /// Right after render or render_with_depth: the own triangles of clusters with a pixel on
  /// the visible surface (gl_renderer::ranges_showing), the least any culling of whole clusters
  /// can draw.
  std::size_t own_triangles_showing();
  std::size_t mask_clusters() const { return mask_clusters_.size(); }
  /// The screen rectangle of the own triangles from `cam`.
  pixel_rect own_rect(const camera& cam) const;

private:
  gl_renderer& r_;
  agent_scene_options o_;
  std::vector<glm::vec3> own_points_; ///< own vertices, centred: the scissor rectangle
  std::vector<geometry::cluster> own_clusters_, mask_clusters_;
  std::shared_ptr<gl_renderer::triangle_set> own_, masks_;
  std::uint32_t own_tris_ = 0, mask_tris_ = 0;
  agent_draw_counts counts_;
  /// Occlusion: per cluster, whether it showed (or may have) in the last frame drawn.
  std::vector<std::uint8_t> own_seen_, mask_seen_;
  /// Occlusion: the own triangles in cluster order and their vertices (render space), for the
  /// test of a cluster's triangles one by one once its bounds may show.
  std::vector<std::array<std::uint32_t, 3>> own_triangles_;
  std::vector<glm::vec3> own_vertices_;
  bool own_may_show(std::uint32_t cluster, const cluster_view& v, const depth_pyramid& z, const pixel_rect& region,
                    const glm::dmat4& mvp) const;
  rgba_image render_occluded(const camera& cam, const pixel_rect& rect, std::chrono::steady_clock::time_point t0);
};

} // namespace ecove::render
