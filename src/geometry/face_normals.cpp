#include "geometry/face_normals.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ecove::geometry {
namespace {

double length2(const glm::dvec3& v) { return v.x * v.x + v.y * v.y + v.z * v.z; }

double max_abs(const glm::dvec3& v) {
  return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
}

glm::dvec3 cross(const glm::dvec3& a, const glm::dvec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Cross product of the two edges meeting at the corner opposite the longest edge, each edge
// pre-scaled by `scale` (a power of two would be exact; any positive value keeps the direction).
// Orientation matches (b - a) x (c - a).
glm::dvec3 scaled_cross(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c,
                        double& sin_bound) {
  const glm::dvec3 ab = b - a, bc = c - b, ca = a - c;
  const double lab = length2(ab), lbc = length2(bc), lca = length2(ca);
  glm::dvec3 e0, e1; // edges leaving the chosen corner, in right-hand order
  if (lca >= lab && lca >= lbc) {        // longest edge c-a: corner b
    e0 = c - b; e1 = a - b;
  } else if (lab >= lbc) {               // longest edge a-b: corner c
    e0 = a - c; e1 = b - c;
  } else {                               // longest edge b-c: corner a
    e0 = b - a; e1 = c - a;
  }
  const double s = std::max(max_abs(e0), max_abs(e1));
  if (!(s > 0.0) || !std::isfinite(s)) {
    sin_bound = 0.0;
    return glm::dvec3(0.0);
  }
  e0 /= s;
  e1 /= s;
  const glm::dvec3 n = cross(e0, e1);
  // |n| = |e0||e1| sin(angle); the rounding error of n is a few ulps of |e0||e1|.
  sin_bound = std::sqrt(length2(e0) * length2(e1));
  return n;
}

} // namespace

glm::dvec3 triangle_normal(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  double edge_product = 0.0;
  const glm::dvec3 n = scaled_cross(a, b, c, edge_product);
  const double len = std::sqrt(length2(n));
  // Degenerate when the sine of the corner angle is within rounding of zero: such a normal is
  // noise, not geometry.
  constexpr double rounding = 8.0 * std::numeric_limits<double>::epsilon();
  if (!(len > rounding * edge_product) || !std::isfinite(len)) return glm::dvec3(0.0);
  return n / len;
}

double triangle_area(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  const glm::dvec3 ab = b - a, ac = c - a;
  const double s = std::max(max_abs(ab), max_abs(ac));
  if (!(s > 0.0) || !std::isfinite(s)) return 0.0;
  return 0.5 * std::sqrt(length2(cross(ab / s, ac / s))) * s * s;
}

face_normals compute_face_normals(const triangle_mesh& mesh) {
  face_normals out;
  out.normals.resize(mesh.faces.size());
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto& t = mesh.faces[f];
    const glm::dvec3 n = triangle_normal(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]);
    out.normals[f] = n;
    if (n.x == 0.0 && n.y == 0.0 && n.z == 0.0) ++out.degenerate;
  }
  return out;
}

} // namespace ecove::geometry
