#pragma once
/// What one rendering agent draws, uploaded once (issue 12): its own triangles and its masks,
/// each regrouped into clusters that a view skips whole (back-facing, outside the frustum, or,
/// for masks, unable to hide any own pixel). Used by the agent actor and by `ecove render`.

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/build_clusters.hpp"
#include "geometry/build_lod.hpp"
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
  /// Level of detail (render.lod_error, issue 27): the own triangles in groups simplified with
  /// their borders locked (geometry/build_lod.hpp); each frame a group is drawn at the coarsest
  /// level whose error projects to at most this many pixels. 0: full detail, no hierarchy built.
  /// Needs cull_clusters.
  double lod_error = 0.0;
  geometry::lod_options lod;
  /// The levels built on one worker thread, begun with the second frame, while frames are drawn
  /// at full detail (an agent: its first frame neither waits for them nor shares the cores
  /// with their build); false: built before the constructor returns.
  bool lod_background = false;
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
  /// With a level of detail: the triangles of the levels chosen (before any culling; the owned
  /// triangles without one), and the cut's mean rank (simplifications from full detail).
  std::size_t own_cut = 0;
  double lod_level = 0.0;
};

class agent_scene {
public:
  /// `renderer` holds the scene (set_scene) whose vertices `own` indexes; `centred` are those
  /// vertices in render space (camera.hpp), as uploaded. Masks have vertices of their own in
  /// scene units (converted with the same bounds). Either set may be empty.
  agent_scene(gl_renderer& renderer, std::span<const glm::vec3> centred, std::span<const std::array<std::uint32_t, 3>> own,
              const std::vector<glm::dvec3>& mask_vertices, std::span<const std::array<std::uint32_t, 3>> mask_triangles,
              const bounding_sphere& bounds, const agent_scene_options& o);
  ~agent_scene();
  agent_scene(const agent_scene&) = delete;
  agent_scene& operator=(const agent_scene&) = delete;

  /// With levels built in the background: takes them once built (wait: waits for them), on
  /// the renderer's thread; true once the scene draws by levels. Rendering polls it too.
  bool poll_lod(bool wait);

  struct lod_built {
    geometry::lod_hierarchy own, masks;
  };

  /// Jigsaw: own clusters shaded, then the mask clusters that can hide an own pixel.
  rgba_image render(const camera& cam);
  /// Classical sort-last: own clusters shaded; color and depth read back.
  rgba_image render_with_depth(const camera& cam, depth_image& depth);

  const agent_draw_counts& last_counts() const { return counts_; }
  /// Clusters of own triangles: every level's with a level of detail.
  std::size_t own_clusters() const { return own_clusters_.size(); }
  /// Own triangles at full detail.
  std::size_t own_triangles() const { return own_full_; }
  /// Nodes of the level of detail's tree (leaves and inner) and their levels; none without one.
  std::size_t lod_groups() const { return lod_.groups.size(); }
  std::size_t lod_levels() const { return lod_.levels.size(); }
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
  std::size_t own_full_ = 0;
  /// Level of detail: groups and levels (its triangles and clusters are own_*'s), and the own
  /// clusters of the levels chosen for the frame being drawn.
  geometry::lod_hierarchy lod_, mask_lod_;
  std::vector<std::uint32_t> active_, mask_active_;
  /// The own clusters to test for `cam`: those of the levels chosen, or null (all of them); the
  /// masks' cut is chosen too (mask_cut).
  const std::vector<std::uint32_t>* choose_cut(const camera& cam);
  const std::vector<std::uint32_t>* mask_cut() const;
  std::function<lod_built()> pending_build_; ///< the background build, until the second frame starts it
  std::future<lod_built> lod_building_;
  std::uint64_t frames_begun_ = 0;
  std::vector<glm::dvec3> mask_vertices_; ///< kept for the masks' upload by levels, while they are built
  void adopt_own(geometry::lod_hierarchy h);
  void adopt_masks(geometry::lod_hierarchy h, const std::vector<glm::dvec3>& vertices);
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
