#pragma once
/// Where the scene is seen from: an orbit around the scene's bounding sphere.

#include <cstdint>
#include <span>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "geometry/enum_names.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::render {

struct bounding_sphere {
  glm::dvec3 center{0.0};
  double radius = 1.0;
};

/// Centre of the bounding box and the radius that holds every vertex.
bounding_sphere bounds_of(const geometry::triangle_mesh& mesh);

/// Render space: a position relative to the bounds' centre, in units of its radius, computed in
/// double before it becomes float. Every uploaded vertex, cluster and camera lives in it, so a
/// model moved anywhere or scaled by any factor gets the same floats (to double rounding) and
/// draws the same image.
inline glm::dvec3 render_space(const bounding_sphere& b, const glm::dvec3& p) { return (p - b.center) / b.radius; }
inline glm::vec3 render_space_f(const bounding_sphere& b, const glm::dvec3& p) { return glm::vec3(render_space(b, p)); }

/// View and projection for rendering positions in render space (above).
/// Depth is reversed: the projection maps the near plane to window depth 1 and the far plane
/// to 0 (with glClipControl's zero-to-one clip range), so a float depth buffer keeps about
/// 2^-24 of the distance as its step at every distance, whatever far/near is. Nearer is larger.
struct camera {
  glm::mat4 view{1.0f};
  glm::mat4 projection{1.0f};
  double near_plane = 1.0, far_plane = 2.0; ///< view distances, in render-space units (radii)
};

/// Reversed window depth of a point `distance` ahead of the eye along the view axis:
/// 1 at the near plane, 0 at the far plane.
double window_depth(const camera& cam, double distance);

/// Camera at `eye` looking at `target`, both in scene units relative to the bounds' centre,
/// vertical field of view in degrees. Near and far planes enclose the bounding sphere; from
/// inside it (or just outside) the near plane is 1e-6 radii away, which reversed depth affords.
camera look_at_camera(const bounding_sphere& bounds, const glm::dvec3& eye, const glm::dvec3& target,
                      const glm::dvec3& up, double fov_degrees, double aspect);

/// The axis an orbit turns about (render.up, --up): yaw turns about it and positive pitch rises
/// towards it, so it points up in every frame. +y suits most scanned models, +z most CAD parts.
enum class up_axis : std::uint8_t { pos_y, pos_z, pos_x, neg_y, neg_z, neg_x };

/// What an orbit keeps for a whole run: the lens and the up axis.
struct orbit_lens {
  double fov_degrees = 40.0; ///< vertical field of view, in (0, 180)
  up_axis up = up_axis::pos_y;
};

/// The field of view's range that ecove renders (render.fov, --fov), in degrees.
inline constexpr double min_fov = 5.0, max_fov = 120.0;

/// Zoom to fit: the least eye distance, in radii, from which the whole bounding sphere lies
/// inside the frustum on both axes with `margin` of the image's width and height free at each
/// edge (0.03: 3%). At 40 degrees and 4:3 that is 3.09 radii; a portrait image needs more.
inline constexpr double fit_margin = 0.03;
double fit_distance(double fov_degrees, double aspect, double margin = fit_margin);

/// Orbit camera: yaw about the lens's up axis and pitch (degrees) towards it, looking at the
/// sphere's centre from `distance` radii away (2.5 by default, closer than the fit: the unit
/// tests' view; the commands use fit_distance); near and far planes hug the sphere. At yaw 0 and
/// pitch 0 with +y up the eye is on +z. The thesis sends one rotation angle per frame: that is yaw.
camera orbit_camera(const bounding_sphere& bounds, double yaw_degrees, double pitch_degrees, double aspect,
                    double distance = 2.5, const orbit_lens& lens = {});

/// Pixels [x0, x1) x [y0, y1), rows counted from the top of the image.
struct pixel_rect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const { return x1 <= x0 || y1 <= y0; }
};

/// The pixels in both (empty when they do not meet).
inline pixel_rect intersect(const pixel_rect& a, const pixel_rect& b) {
  return {a.x0 > b.x0 ? a.x0 : b.x0, a.y0 > b.y0 ? a.y0 : b.y0, a.x1 < b.x1 ? a.x1 : b.x1, a.y1 < b.y1 ? a.y1 : b.y1};
}

/// The pixels that points (in render space, as uploaded) can touch from `cam`:
/// the bounding rectangle of their projections widened by one pixel for rounding, clipped to
/// the image; the whole image if any point lies behind the eye. Empty for no points.
pixel_rect screen_rect(std::span<const glm::vec3> centred_points, const camera& cam, int width, int height);

} // namespace ecove::render

template <> struct ecove::enum_table<ecove::render::up_axis> {
  static constexpr std::string_view what = "up axis";
  static constexpr enum_names_of<render::up_axis, 9> names{
      {{render::up_axis::pos_y, "+y"}, {render::up_axis::pos_z, "+z"}, {render::up_axis::pos_x, "+x"},
       {render::up_axis::neg_y, "-y"}, {render::up_axis::neg_z, "-z"}, {render::up_axis::neg_x, "-x"},
       {render::up_axis::pos_y, "y"}, {render::up_axis::pos_z, "z"}, {render::up_axis::pos_x, "x"}}};
};
