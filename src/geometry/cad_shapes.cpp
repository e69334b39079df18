#include "geometry/cad_shapes.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

namespace ecove::geometry {

namespace {

constexpr double pi = 3.14159265358979323846;

/// A grid of `rings` x `sides` vertices that wraps in both directions (a torus's topology, so
/// closed with no seam), each vertex placed by at(ring, side); two triangles a cell.
triangle_mesh wrapped_grid(std::uint32_t rings, std::uint32_t sides, const std::function<glm::dvec3(std::uint32_t, std::uint32_t)>& at) {
  triangle_mesh m;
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
void orient_outward(triangle_mesh& m) {
  double volume = 0.0;
  for (const auto& f : m.faces) volume += glm::dot(m.vertices[f[0]], glm::cross(m.vertices[f[1]], m.vertices[f[2]]));
  if (volume < 0.0)
    for (auto& f : m.faces) std::swap(f[1], f[2]);
}

} // namespace

triangle_mesh torus_knot(std::uint32_t rings, std::uint32_t sides, double tube) {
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

triangle_mesh pipe(double wall, double length, std::uint32_t sides, std::uint32_t segments) {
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

triangle_mesh plate_with_hole(double hole, double thickness, std::uint32_t rays, std::uint32_t steps) {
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

triangle_mesh filleted_box(double fillet, std::uint32_t n) {
  const glm::dvec3 half(1.0, 0.6, 0.3), inner = half - glm::dvec3(fillet);
  triangle_mesh m;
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

bool is_cad_shape(std::string_view name) {
  return name == "torus-knot" || name == "pipe" || name == "plate" || name == "filleted-box";
}

triangle_mesh cad_shape(std::string_view name, std::uint32_t n) {
  if (n < 4 || n > 4096) throw std::invalid_argument(std::string(name) + ":" + std::to_string(n) + ": expected N from 4 to 4096");
  if (name == "torus-knot") return torus_knot(n, std::max(8u, n / 50));
  if (name == "pipe") return pipe(0.02, 2.0, n, std::max(1u, n / 5));
  if (name == "plate") return plate_with_hole(0.45, 0.08, n, std::max(1u, n / 16));
  if (name == "filleted-box") return filleted_box(0.15, n);
  throw std::invalid_argument(std::string(name) + ": not a built shape (torus-knot, pipe, plate or filleted-box)");
}

} // namespace ecove::geometry
