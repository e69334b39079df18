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
  double r2 = 0.0;
  for (const auto& v : mesh.vertices) r2 = std::max(r2, glm::dot(v - b.center, v - b.center));
  b.radius = r2 > 0.0 ? std::sqrt(r2) : 1.0;
  return b;
}

camera orbit_camera(const bounding_sphere& bounds, double yaw_degrees, double pitch_degrees, double aspect) {
  const double r = bounds.radius, distance = 2.5 * r;
  const double yaw = glm::radians(yaw_degrees), pitch = glm::radians(pitch_degrees);
  const glm::dvec3 eye = distance * glm::dvec3(std::sin(yaw) * std::cos(pitch), std::sin(pitch), std::cos(yaw) * std::cos(pitch));
  camera c;
  // Positions are uploaded relative to the centre, so the camera looks at the origin.
  c.view = glm::mat4(glm::lookAt(eye, glm::dvec3(0.0), std::abs(std::sin(pitch)) > 0.999 ? glm::dvec3(0, 0, -1) : glm::dvec3(0, 1, 0)));
  const double near_plane = std::max(distance - 1.01 * r, 0.01 * r), far_plane = distance + 1.01 * r;
  c.projection = glm::mat4(glm::perspective(glm::radians(40.0), aspect, near_plane, far_plane));
  return c;
}

} // namespace ecove::render
