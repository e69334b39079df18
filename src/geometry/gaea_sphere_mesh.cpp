#include "geometry/gaea_sphere_mesh.hpp"

#include <cmath>
#include <map>
#include <stdexcept>
#include <tuple>

#include "geometry/code_book.hpp"

namespace ecove::geometry {

triangle_mesh gaea_sphere_mesh(int n) {
  if (n < 1 || n > 2048) throw std::invalid_argument("gaea_sphere_mesh: n must be 1..2048");
  triangle_mesh mesh;
  // Cube lattice points are identified by integer coordinates in [0, n]^3 so that the corners
  // shared by neighbouring faces weld exactly.
  std::map<std::tuple<int, int, int>, std::uint32_t> index;
  const auto vertex = [&](int key, int i, int j) {
    const int axis = key / 2;
    std::array<int, 3> c{};
    c[axis] = key % 2 == 0 ? n : 0;
    c[(axis + 1) % 3] = i;
    c[(axis + 2) % 3] = j;
    const auto [it, fresh] = index.try_emplace({c[0], c[1], c[2]}, static_cast<std::uint32_t>(mesh.vertices.size()));
    if (fresh) {
      const glm::dvec3 p = cube_point(key, -1.0 + 2.0 * i / n, -1.0 + 2.0 * j / n);
      mesh.vertices.push_back(p / std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z));
    }
    return it->second;
  };
  for (int key = 0; key < key_count; ++key) {
    const bool flip = key % 2 == 1; // tangent frame is left-handed on the negative faces
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const std::uint32_t a = vertex(key, i, j), b = vertex(key, i + 1, j), c = vertex(key, i + 1, j + 1),
                            d = vertex(key, i, j + 1);
        if (!flip) {
          mesh.faces.push_back({a, b, c});
          mesh.faces.push_back({a, c, d});
        } else {
          mesh.faces.push_back({a, c, b});
          mesh.faces.push_back({a, d, c});
        }
      }
  }
  return mesh;
}

} // namespace ecove::geometry
