#pragma once
/// Offscreen OpenGL 4.5 rendering of a triangle mesh: the reference image, an agent's
/// sub-image (own fragments shaded, everyone else's masks in depth only), and the classical
/// sort-last node's color and depth. Needs a current context (egl_context); includes no EGL.

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/triangle_mesh.hpp"
#include "render/camera.hpp"
#include "render/depth_pyramid.hpp"
#include "render/image.hpp"

namespace ecove::render {

/// Wall-clock milliseconds of the last render: drawing (until glFinish) and reading back.
struct render_timing {
  double draw = 0.0;
  double readback = 0.0;
  std::size_t triangles = 0; ///< triangles submitted (after cluster culling; GL may still cull back faces)
  double pyramid = 0.0; ///< two-pass renders: reading pass 1's depth back and building the pyramid (part of draw)
};

/// Coarse depth of what an agent drew itself: per tile of `tile` x `tile` pixels (rows counted
/// from the top of the image), the reversed window depth of its farthest own pixel (the
/// smallest value), or `none` (above every depth) where it has none.
struct depth_tiles {
  static constexpr float none = 2.0f;
  int tile = 0, columns = 0, rows = 0;
  std::vector<float> far_depth;
};

/// Unit area-weighted vertex normals, as set_scene computes them; (0, 0, 1) for a vertex no
/// face with area touches.
std::vector<glm::vec3> smooth_vertex_normals(const geometry::triangle_mesh& mesh);

class gl_renderer {
public:
  /// An RGBA8 + 32-bit float depth framebuffer of width x height. Throws render_error for a
  /// size of 0 or beyond the driver's limit (named in the message).
  gl_renderer(int width, int height);
  ~gl_renderer();
  gl_renderer(const gl_renderer&) = delete;
  gl_renderer& operator=(const gl_renderer&) = delete;

  int width() const { return width_; }
  int height() const { return height_; }

  /// Uploads the scene: positions in render space (relative to `bounds.center`, in radii: float
  /// keeps its precision far from the origin and at any scale), smooth vertex normals
  /// (area-weighted), one triangle per face. Mask triangles use the same bounds.
  void set_scene(const geometry::triangle_mesh& mesh, const bounding_sphere& bounds);

  /// The same with the vertex normals given (one per vertex): a node that holds part of a mesh
  /// shades it exactly as the whole mesh would be shaded when it gets the whole mesh's normals.
  void set_scene(const geometry::triangle_mesh& mesh, std::span<const glm::vec3> normals, const bounding_sphere& bounds);

  /// The scene's vertices only (x, y, z per vertex; normals the same, or empty: (0, 0, 1)), for
  /// a node that draws only sets it makes with scene_triangles: no triangle per face is
  /// uploaded or kept (at dragon x16, 84 MB an agent neither wrote nor drew). render,
  /// render_agent_exact, scene_faces and time_face_groups need set_scene.
  /// `colours`: RGB bytes, three a vertex (drawn in them), or none (the default material).
  void set_vertices(std::span<const double> positions, std::span<const float> normals, const bounding_sphere& bounds,
                    std::span<const std::uint8_t> colours = {});

  /// Back-face culling for every draw, the reference's included: back faces are not drawn when
  /// `back`; front faces wind counter-clockwise on screen when front_ccw. Off by default.
  void set_cull(bool back, bool front_ccw = true);

  /// Agent of each face, for render_agent_exact.
  void set_owners(std::span<const std::uint32_t> owner_of_face);

  /// A set of triangles uploaded once and drawn many times: faces of the scene, or mask
  /// triangles with their own vertices.
  class triangle_set;
  std::shared_ptr<triangle_set> scene_faces(std::span<const std::uint32_t> faces);
  /// Triangles over the scene's vertices, in the order given.
  std::shared_ptr<triangle_set> scene_triangles(std::span<const std::array<std::uint32_t, 3>> triangles);
  std::shared_ptr<triangle_set> mask_triangles(const std::vector<glm::dvec3>& vertices,
                                               std::span<const std::array<std::uint32_t, 3>> triangles);

  /// Every face shaded, alpha 255; background alpha 0.
  rgba_image render_reference(const camera& cam);

  /// Exact masks: every face drawn in mesh order; faces owned by `agent` shaded (alpha 255),
  /// all others write depth and color (0, 0, 0, 1) (alpha_masked): they hide what is behind
  /// them and show nothing. Rasterization is the reference's, so the sub-images of all agents
  /// piece together into the reference pixel for pixel.
  rgba_image render_agent_exact(const camera& cam, std::uint32_t agent);

  /// Approximate masks: `own` shaded, then `masks` (everyone else's masks) as alpha_masked.
  rgba_image render_agent(const camera& cam, const triangle_set& own, const triangle_set* masks);

  /// Triangles [first, first + count) of a triangle set.
  struct triangle_range {
    std::uint32_t first = 0, count = 0;
  };

  /// Culled rendering: the given ranges of `own` shaded, then the ranges of `masks` that
  /// `choose_masks` picks as alpha_masked. With tile > 0 the chooser sees the own pixels' depth
  /// tiles (read back after the own pass), else nullptr. Scissored like render_agent.
  using mask_chooser = std::function<std::vector<triangle_range>(const depth_tiles*)>;
  rgba_image render_agent(const camera& cam, const triangle_set& own, std::span<const triangle_range> own_ranges,
                          const triangle_set* masks, const mask_chooser& choose_masks, int tile);

  /// Occlusion-culled rendering (issue 27) in two passes. Pass 1 draws the `own_first` ranges
  /// of `own` shaded, then `masks_first` of `masks` as alpha_masked (what was seen last frame).
  /// The depth inside the scissor rectangle is read back into a depth_pyramid, and `second`
  /// names what else to draw, own ranges shaded, then mask ranges masked. The image equals
  /// drawing all of them in one pass as long as `second` keeps every cluster the pyramid says
  /// may show. Scissored like render_agent.
  struct second_pass {
    std::vector<triangle_range> own, masks;
  };
  using second_chooser = std::function<second_pass(const depth_pyramid&)>;
  rgba_image render_agent_two_pass(const camera& cam, const triangle_set& own, std::span<const triangle_range> own_first,
                                   const triangle_set* masks, std::span<const triangle_range> masks_first,
                                   const second_chooser& second);
  /// Classical sort-last in the same two passes (own faces only, `second`'s masks ignored), the
  /// whole frame; color and window depth read back.
  rgba_image render_with_depth_two_pass(const camera& cam, const triangle_set& faces, std::span<const triangle_range> first,
                                        const second_chooser& second, depth_image& depth);

  /// After a render, with its framebuffer and camera: for each range of `s`, whether any of its
  /// fragments lies on the visible surface (passes GL_GEQUAL against the depth drawn), by one
  /// GL_ANY_SAMPLES_PASSED query each; writes nothing. The exact visibility of clusters, to
  /// measure culling against (and the occlusion-query way of culling, to time).
  std::vector<std::uint8_t> ranges_showing(const triangle_set& s, std::span<const triangle_range> ranges);
  /// The depth drawn so far inside the scissor rectangle (the whole frame without one, or with
  /// `scissor` false) as a pyramid.
  depth_pyramid read_pyramid(bool scissor);

  /// Classical sort-last node: `faces` shaded; color and window depth read back.
  rgba_image render_with_depth(const camera& cam, const triangle_set& faces, depth_image& depth);
  /// The same, drawing only the given ranges of `faces`.
  rgba_image render_with_depth(const camera& cam, const triangle_set& faces, std::span<const triangle_range> ranges,
                               depth_image& depth);

  /// Render time of each group of faces from `cam` (thesis 3.2.1: last frame's time predicts
  /// the next), one draw per group timed by a GL_TIME_ELAPSED query, or on llvmpipe (whose
  /// queries overlap its threads) by the CPU around a finished draw; in ms. `wall_ms` gets what
  /// the measurement itself cost (all draws, queries and their read-back).
  std::vector<double> time_face_groups(const camera& cam, std::span<const std::uint32_t> group_of_face,
                                       std::size_t groups, double* wall_ms = nullptr);

  const render_timing& last_timing() const { return timing_; }

  /// Agent renders (render_agent, render_agent_exact) draw only inside `r` (the rest of the
  /// image stays empty): an agent passes the screen rectangle of its own faces, since a mask
  /// beyond it cannot hide any pixel of its own. The owned pixels do not change. nullopt: the
  /// whole frame.
  void set_agent_scissor(std::optional<pixel_rect> r) { scissor_ = r; }

private:
  struct gl_state;
  void begin(const camera& cam, int mode, int agent, bool scissor = false);
  rgba_image read_color();
  void read_depth(depth_image& depth);
  /// Ends a sort-last render begun at t0: waits for it, then reads color and depth back.
  rgba_image finish_with_depth(std::chrono::steady_clock::time_point t0, depth_image& depth);
  int width_, height_;
  std::unique_ptr<gl_state> gl_;
  std::vector<std::uint32_t> scene_index_; // three per face
  bounding_sphere bounds_; ///< of the scene: render space (camera.hpp)
  render_timing timing_;
  std::optional<pixel_rect> scissor_;
};

} // namespace ecove::render
