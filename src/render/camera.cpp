#include "render/camera.hpp"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

namespace ecove::render {

bounding_sphere bounds_of(const geometry::triangle_mesh& mesh) {
  bounding_sphere b;
  if (mesh.vertices.empty()) return b;
  glm::dvec3 lo = mesh.vertices[0], hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  b.center = 0.5 * (lo + hi);
  // Squared after scaling by the largest offset: a model 1e-170 across would underflow.
  double largest = 0.0;
  for (const auto& v : mesh.vertices)
    for (int k = 0; k < 3; ++k) largest = std::max(largest, std::abs(v[k] - b.center[k]));
  if (!(largest > 0.0)) return b; // one point: radius 1
  double r2 = 0.0;
  for (const auto& v : mesh.vertices) {
    const glm::dvec3 d = (v - b.center) / largest;
    r2 = std::max(r2, glm::dot(d, d));
  }
  b.radius = largest * std::sqrt(r2);
  return b;
}

double window_depth(const camera& cam, double distance) {
  const double n = cam.near_plane, f = cam.far_plane;
  return n * (f - distance) / (distance * (f - n)); // what perspectiveRH_ZO(far, near) gives
}

namespace {

/// The camera for an eye and target already in render space (the sphere is the unit sphere).
camera render_space_camera(const glm::dvec3& eye, const glm::dvec3& target, const glm::dvec3& up, double fov_degrees,
                           double aspect) {
  const double d = glm::length(eye);
  camera c;
  c.near_plane = std::max(d - 1.01, 1e-6);
  c.far_plane = std::max(d + 1.01, 2.0 * c.near_plane);
  c.view = glm::mat4(glm::lookAt(eye, target, up));
  // Near and far swapped: reversed depth, zero-to-one clip range.
  c.projection = glm::mat4(glm::perspectiveRH_ZO(glm::radians(fov_degrees), aspect, c.far_plane, c.near_plane));
  return c;
}

} // namespace

camera look_at_camera(const bounding_sphere& bounds, const glm::dvec3& eye, const glm::dvec3& target,
                      const glm::dvec3& up, double fov_degrees, double aspect) {
  return render_space_camera(eye / bounds.radius, target / bounds.radius, up, fov_degrees, aspect);
}

double fit_distance(double fov_degrees, double aspect, double margin) {
  // The unit sphere seen from d subtends a cone of half-angle asin(1/d); its outline's extent on
  // the image, as a tangent, must fit (1 - 2 margin) of the half-height and the half-width.
  const double half = std::tan(glm::radians(fov_degrees) / 2.0);
  const double t = (1.0 - 2.0 * margin) * half * std::min(1.0, aspect); // tan of the widest the sphere may be
  return std::sqrt(1.0 + t * t) / t;                                      // 1 / sin(atan(t))
}

camera orbit_camera(const bounding_sphere&, double yaw_degrees, double pitch_degrees, double aspect, double distance,
                    const orbit_lens& lens) {
  // In render space the sphere is the unit sphere at the origin: the orbit is the same for
  // every model, wherever it sits and whatever its size. `front` is where yaw 0 looks from,
  // right = up x front (a right-handed frame, as +x, +y, +z are for +y up).
  glm::dvec3 up{0, 1, 0}, front{0, 0, 1};
  switch (lens.up) {
  case up_axis::pos_y: break;
  case up_axis::pos_z: up = {0, 0, 1}, front = {0, -1, 0}; break; // the CAD front view: from -y
  case up_axis::pos_x: up = {1, 0, 0}, front = {0, 1, 0}; break;
  case up_axis::neg_y: up = {0, -1, 0}, front = {0, 0, 1}; break;
  case up_axis::neg_z: up = {0, 0, -1}, front = {0, 1, 0}; break;
  case up_axis::neg_x: up = {-1, 0, 0}, front = {0, 1, 0}; break;
  }
  const glm::dvec3 right = glm::cross(up, front);
  const double yaw = glm::radians(yaw_degrees), pitch = glm::radians(pitch_degrees);
  const glm::dvec3 eye = distance * (std::cos(pitch) * (std::sin(yaw) * right + std::cos(yaw) * front) + std::sin(pitch) * up);
  return render_space_camera(eye, glm::dvec3(0.0), std::abs(std::sin(pitch)) > 0.999 ? -front : up, lens.fov_degrees, aspect);
}

pixel_rect screen_rect(std::span<const glm::vec3> points, const camera& cam, int width, int height) {
  if (points.empty()) return {};
  const glm::mat4 mvp = cam.projection * cam.view;
  float lo_x = 1e30f, lo_y = 1e30f, hi_x = -1e30f, hi_y = -1e30f;
  const float w_min = static_cast<float>(1e-3 * cam.near_plane); // w is the view distance: relative to the scene
  for (const auto& p : points) {
    const glm::vec4 c = mvp * glm::vec4(p, 1.0f);
    if (!(c.w > w_min)) return {0, 0, width, height};
    const float x = c.x / c.w, y = c.y / c.w; // NDC, y up
    lo_x = std::min(lo_x, x);
    hi_x = std::max(hi_x, x);
    lo_y = std::min(lo_y, y);
    hi_y = std::max(hi_y, y);
  }
  const auto px = [&](float ndc) { return (ndc + 1.0f) * 0.5f * float(width); };
  const auto py = [&](float ndc) { return (1.0f - ndc) * 0.5f * float(height); }; // from the top
  const auto clamp = [](double v, int hi) { return static_cast<int>(std::min<double>(std::max<double>(v, 0.0), hi)); };
  return {clamp(std::floor(px(lo_x)) - 1, width), clamp(std::floor(py(hi_y)) - 1, height), clamp(std::ceil(px(hi_x)) + 2, width),
          clamp(std::ceil(py(lo_y)) + 2, height)};
}

} // namespace ecove::render
