#pragma once
/// What one rendering agent draws, uploaded once (issue 12): its own triangles and its masks,
/// each regrouped into clusters that a view skips whole (back-facing, outside the frustum, or,
/// for masks, unable to hide any own pixel). Used by the agent actor and by `ecove render`.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/build_clusters.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::render {

struct agent_scene_options {
  bool cull_back = false;  ///< back faces and back-facing clusters are not drawn (render.cull)
  bool front_ccw = true;   ///< false: the mesh winds inward; clusters are then never culled by cone
  bool scissor = true;     ///< draw only inside the own triangles' screen rectangle (render.scissor)
  bool depth_cull = false; ///< skip mask clusters behind the own surface (render.depth_cull)
  int depth_tile = 16;     ///< pixels per side of a coarse depth tile
  bool cull_clusters = true; ///< false: every cluster drawn (GL still culls back faces with cull_back)
  geometry::cluster_options clusters;
};

/// Triangles drawn in the last frame, by kind, and the CPU time spent choosing them before the
/// draw began (the renderer's own timing covers the rest, the masks' choice included).
struct agent_draw_counts {
  std::size_t own = 0, masks = 0;
  double cull_ms = 0.0;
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
};

} // namespace ecove::render
