#pragma once
/// Where the scene is seen from: an orbit around the scene's bounding sphere.

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "geometry/triangle_mesh.hpp"

namespace ecove::render {

struct bounding_sphere {
  glm::dvec3 center{0.0};
  double radius = 1.0;
};

/// Centre of the bounding box and the radius that holds every vertex.
bounding_sphere bounds_of(const geometry::triangle_mesh& mesh);

/// View and projection for rendering positions given relative to `bounds.center`.
struct camera {
  glm::mat4 view{1.0f};
  glm::mat4 projection{1.0f};
};

/// Orbit camera: yaw about +Y and pitch (degrees) looking at the sphere's centre from 2.5
/// radii away, 40-degree vertical field of view; near and far planes hug the sphere so depth
/// precision is spent on the scene. The thesis sends one rotation angle per frame: that is yaw.
camera orbit_camera(const bounding_sphere& bounds, double yaw_degrees, double pitch_degrees, double aspect);

} // namespace ecove::render
