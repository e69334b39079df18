#include <catch2/catch.hpp>

#include <glm/geometric.hpp>

#include <cmath>
#include <random>

#include "geometry/face_normals.hpp"

using namespace ecove::geometry;

TEST_CASE("triangle_normal: right-hand rule, unit length", "[geometry]") {
  const glm::dvec3 n = triangle_normal({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  CHECK(n == glm::dvec3(0, 0, 1));
  CHECK(triangle_normal({0, 0, 0}, {0, 1, 0}, {1, 0, 0}) == glm::dvec3(0, 0, -1));
  CHECK(triangle_area({0, 0, 0}, {2, 0, 0}, {0, 3, 0}) == Approx(3.0));
}

TEST_CASE("triangle_normal: degenerate triangles get the zero vector", "[geometry]") {
  const glm::dvec3 zero(0.0);
  CHECK(triangle_normal({1, 2, 3}, {1, 2, 3}, {1, 2, 3}) == zero);          // a point
  CHECK(triangle_normal({0, 0, 0}, {1, 1, 1}, {2, 2, 2}) == zero);          // collinear
  CHECK(triangle_normal({0, 0, 0}, {1, 0, 0}, {1, 0, 0}) == zero);          // repeated corner
  CHECK(triangle_normal({0, 0, 0}, {1e300, 0, 0}, {0, 0, 0}) == zero);
  CHECK(triangle_normal({NAN, 0, 0}, {1, 0, 0}, {0, 1, 0}) == zero);
  CHECK(triangle_normal({0, 0, 0}, {INFINITY, 0, 0}, {0, 1, 0}) == zero);
  // 0.1, 0.2, 0.3 along a line are collinear only to within rounding: still degenerate.
  CHECK(triangle_normal({0.1, 0.1, 0.1}, {0.2, 0.2, 0.2}, {0.3, 0.3, 0.3}) == zero);
}

TEST_CASE("triangle_normal: slivers keep an accurate normal", "[geometry]") {
  // A needle 1 long and 1e-9 wide in the plane z = 0, far from the origin: the exact normal is
  // +Z. Naive (b - a) x (c - a) from the wrong corner loses digits; ours stays within 1e-6 rad.
  for (double offset : {0.0, 1e3, 1e6})
    for (double width : {1e-3, 1e-6, 1e-9}) {
      INFO("offset " << offset << " width " << width);
      const glm::dvec3 a{offset, offset, 5.0}, b{offset + 1.0, offset, 5.0}, c{offset + 0.5, offset + width, 5.0};
      const glm::dvec3 n = triangle_normal(a, b, c);
      REQUIRE(n.z > 0.0);
      CHECK(std::sqrt(n.x * n.x + n.y * n.y) < 1e-6);
    }
  // Rotated slivers: the normal is perpendicular to both long edges to within rounding.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 1000; ++i) {
    const glm::dvec3 a{u(rng), u(rng), u(rng)}, d{u(rng), u(rng), u(rng)}, e{u(rng), u(rng), u(rng)};
    const glm::dvec3 b = a + d, c = a + 0.5 * d + 1e-7 * e;
    const glm::dvec3 n = triangle_normal(a, b, c);
    if (n == glm::dvec3(0.0)) continue;
    CHECK(std::abs(glm::dot(n, glm::normalize(d))) < 1e-8);
  }
}

TEST_CASE("compute_face_normals: counts degenerate faces", "[geometry]") {
  triangle_mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}};
  m.faces = {{0, 1, 2}, {0, 1, 3}, {1, 2, 0}};
  const auto n = compute_face_normals(m);
  CHECK(n.degenerate == 1);
  CHECK(n.normals[1] == glm::dvec3(0.0));
  CHECK(n.normals[0] == n.normals[2]);
}
