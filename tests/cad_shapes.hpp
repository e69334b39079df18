#pragma once
// CAD-like test shapes, generated: what a scanned model lacks and a machined part has. Thin
// walls, through holes, fillets and a tube that passes close to itself. Each is closed, its
// faces wound counter-clockwise seen from outside, and sized about 1 (any size draws the same:
// render space is in radii).

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <glm/geometric.hpp>

#include "geometry/triangle_mesh.hpp"

namespace ecove::testing {

namespace cad_detail {

constexpr double pi = 3.14159265358979323846;

/// A closed tube: `rings` x `sides` vertices; ring r of the grid is the centre curve's point at
/// t = r / rings with its frame (normal, binormal); the grid wraps in both directions.
inline geometry::triangle_mesh wrapped_grid(std::uint32_t rings, std::uint32_t sides,
                                            const std::function<glm::dvec3(std::uint32_t, std::uint32_t)>& at) {
  geometry::triangle_mesh m;
  for (std::uint32_t r = 0; r < rings; ++r)
    for (std::uint32_t s = 0; s < sides; ++s) m.vertices.push_back(at(r, s));
  const auto id = [&](std::uint32_t r, std::uint32_t s) { return (r % rings) * sides + s % sides; };
  for (std::uint32_t r = 0; r < rings; ++r)
    for (std::uint32_t s = 0; s < sides; ++s) {
      m.faces.push_back({id(r, s), id(r + 1, s), id(r + 1, s + 1)});
      m.faces.push_back({id(r, s), id(r + 1, s + 1), id(r, s + 1)});
    }
  return m;
}

/// Faces wound so that the signed volume is positive (outward normals, counter-clockwise).
inline void orient_outward(geometry::triangle_mesh& m) {
  double volume = 0.0;
  for (const auto& f : m.faces) volume += glm::dot(m.vertices[f[0]], glm::cross(m.vertices[f[1]], m.vertices[f[2]]));
  if (volume < 0.0)
    for (auto& f : m.faces) std::swap(f[1], f[2]);
}

} // namespace cad_detail

/// A (2, 3) torus knot tube: `rings` x `sides` x 2 triangles (300 x 8: 4,800). Its tube passes
/// within 0.1 of itself where it crosses: slits there show a mask that is too coarse.
inline geometry::triangle_mesh torus_knot(std::uint32_t rings = 300, std::uint32_t sides = 8, double tube = 0.12) {
  using namespace cad_detail;
  const auto curve = [](double t) {
    const double a = 2.0 * pi * t, r = 2.0 + std::cos(3.0 * a);
    return glm::dvec3(r * std::cos(2.0 * a), r * std::sin(2.0 * a), -std::sin(3.0 * a)) / 3.0;
  };
  auto m = wrapped_grid(rings, sides, [&](std::uint32_t r, std::uint32_t s) {
    const double t = double(r) / rings, dt = 1e-4;
    const glm::dvec3 p = curve(t), tangent = glm::normalize(curve(t + dt) - curve(t - dt));
    const glm::dvec3 n = glm::normalize(glm::cross(tangent, glm::dvec3(0, 0, 1)));
    const glm::dvec3 b = glm::cross(tangent, n);
    const double a = 2.0 * pi * s / sides;
    return p + tube * (std::cos(a) * n + std::sin(a) * b);
  });
  orient_outward(m);
  return m;
}

/// A pipe: a tube of outer radius 0.5, wall `wall` thick, `length` long along z, its ends closed
/// by flat annuli. Thin walls: a mask that sinks or swells by the wall's thickness shows.
inline geometry::triangle_mesh pipe(double wall = 0.02, double length = 2.0, std::uint32_t sides = 96,
                                    std::uint32_t segments = 24) {
  using namespace cad_detail;
  // The profile, a closed loop in (radius, z): up the outside, across the top, down the inside,
  // across the bottom; revolved about z.
  std::vector<std::array<double, 2>> profile;
  const double ro = 0.5, ri = 0.5 - wall, h = length / 2;
  for (std::uint32_t k = 0; k < segments; ++k) profile.push_back({ro, -h + length * k / segments});
  profile.push_back({ro, h});
  profile.push_back({ri, h});
  for (std::uint32_t k = 0; k < segments; ++k) profile.push_back({ri, h - length * k / segments});
  profile.push_back({ri, -h});
  profile.push_back({ro, -h});
  profile.pop_back(); // the loop closes on its first point
  auto m = wrapped_grid(sides, std::uint32_t(profile.size()), [&](std::uint32_t r, std::uint32_t s) {
    const double a = 2.0 * pi * r / sides;
    return glm::dvec3(profile[s][0] * std::cos(a), profile[s][0] * std::sin(a), profile[s][1]);
  });
  orient_outward(m);
  return m;
}

/// A square plate 2 x 2 x `thickness` with a round through hole of radius `hole` at its centre:
/// rays from the hole's edge to the square's edge, revolved around the hole (a polar grid whose
/// outer ring follows the square), top, bottom, outer and hole walls.
inline geometry::triangle_mesh plate_with_hole(double hole = 0.45, double thickness = 0.08, std::uint32_t rays = 128,
                                               std::uint32_t steps = 12) {
  using namespace cad_detail;
  // The cross-section along each ray, a closed loop in (s, z), s from 0 (hole) to 1 (square):
  // across the top, down the outer wall, back along the bottom, up the hole's wall.
  const double h = thickness / 2;
  std::vector<std::array<double, 2>> closed;
  for (std::uint32_t k = 0; k <= steps; ++k) closed.push_back({double(k) / steps, h});
  closed.push_back({1.0, -h});
  for (std::uint32_t k = steps; k-- > 0;) closed.push_back({double(k) / steps, -h});
  auto m = wrapped_grid(rays, std::uint32_t(closed.size()), [&](std::uint32_t r, std::uint32_t s) {
    const double a = 2.0 * pi * r / rays;
    const glm::dvec3 dir(std::cos(a), std::sin(a), 0.0);
    const double edge = 1.0 / std::max(std::abs(dir.x), std::abs(dir.y)); // ray meets the square
    const double radius = hole + (edge - hole) * closed[s][0];
    return glm::dvec3(radius * dir.x, radius * dir.y, closed[s][1]);
  });
  orient_outward(m);
  return m;
}

/// A box 2 x 1.2 x 0.6 with every edge filleted at `fillet`: a subdivided cube, each point moved
/// to the inner box and out by the fillet along its direction from it.
inline geometry::triangle_mesh filleted_box(double fillet = 0.15, std::uint32_t n = 24) {
  using namespace cad_detail;
  const glm::dvec3 half(1.0, 0.6, 0.3), inner = half - glm::dvec3(fillet);
  geometry::triangle_mesh m;
  // Six faces of an n x n grid each; shared edge points are merged by position key.
  std::vector<std::uint32_t> ids;
  const auto vertex = [&](glm::ivec3 g) {
    // g in [0, n]^3 on the cube's surface; one vertex per grid point.
    const std::uint64_t key = (std::uint64_t(g.x) * (n + 1) + g.y) * (n + 1) + g.z;
    if (ids.empty()) ids.assign(std::size_t(n + 1) * (n + 1) * (n + 1), UINT32_MAX);
    if (ids[key] == UINT32_MAX) {
      const glm::dvec3 c = (glm::dvec3(g) / double(n) * 2.0 - 1.0) * half;
      const glm::dvec3 core = glm::clamp(c, -inner, inner);
      const glm::dvec3 out = c - core;
      ids[key] = std::uint32_t(m.vertices.size());
      m.vertices.push_back(glm::length(out) > 0 ? core + fillet * glm::normalize(out) : c);
    }
    return ids[key];
  };
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side)
      for (std::uint32_t i = 0; i < n; ++i)
        for (std::uint32_t j = 0; j < n; ++j) {
          const auto at = [&](std::uint32_t a, std::uint32_t b) {
            glm::ivec3 g;
            g[axis] = side ? int(n) : 0;
            g[(axis + 1) % 3] = int(a);
            g[(axis + 2) % 3] = int(b);
            return vertex(g);
          };
          std::array<std::uint32_t, 3> f1{at(i, j), at(i + 1, j), at(i + 1, j + 1)}, f2{at(i, j), at(i + 1, j + 1), at(i, j + 1)};
          if (!side) std::swap(f1[1], f1[2]), std::swap(f2[1], f2[2]);
          m.faces.push_back(f1);
          m.faces.push_back(f2);
        }
  orient_outward(m);
  return m;
}

struct named_shape {
  std::string name;
  geometry::triangle_mesh mesh;
};

/// Every shape above at its default size.
inline std::vector<named_shape> cad_shapes() {
  return {{"torus knot", torus_knot()}, {"pipe", pipe()}, {"plate with hole", plate_with_hole()}, {"filleted box", filleted_box()}};
}

} // namespace ecove::testing
