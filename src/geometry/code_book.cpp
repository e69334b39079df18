#include "geometry/code_book.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <stdexcept>

namespace ecove::geometry {
namespace {

glm::dvec3 normalized(const glm::dvec3& v) {
  return v / std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
}

glm::dvec3 cross(const glm::dvec3& a, const glm::dvec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// 6 * 512^2 = 1.57M code-vectors (the thesis goes to Gaea-64). Measured here on a 2-face mesh:
// Gaea-512 takes 12.5 s and 0.37 GB, Gaea-1024 60 s and 1.6 GB, Gaea-4096 (the former bound)
// over 120 s and 9.1 GB.
constexpr int max_subdivisions = gaea_schema::max_count;

} // namespace

gaea_schema gaea_schema::parse(std::string_view text) {
  std::string s;
  for (char c : text) s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto fail = [&]() -> gaea_schema {
    throw std::invalid_argument("schema '" + std::string(text) +
                                "': expected gaea-N or gaea-NX,NY,NZ with counts from 1 to " +
                                std::to_string(max_subdivisions));
  };
  std::string_view rest = s;
  for (std::string_view prefix : {"gaea-", "gaea", "g-", "g"}) {
    if (rest.substr(0, prefix.size()) == prefix) {
      rest.remove_prefix(prefix.size());
      break;
    }
  }
  std::vector<int> counts;
  while (!rest.empty()) {
    int value = 0;
    const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), value);
    if (ec != std::errc() || ptr == rest.data() || value < 1 || value > max_subdivisions) return fail();
    counts.push_back(value);
    rest.remove_prefix(static_cast<std::size_t>(ptr - rest.data()));
    if (rest.empty()) break;
    if (rest.front() != ',' || rest.size() == 1) return fail();
    rest.remove_prefix(1);
  }
  if (counts.size() == 1) return uniform(counts[0]);
  if (counts.size() == 3) return {{counts[0], counts[1], counts[2]}};
  return fail();
}

std::string gaea_schema::name() const {
  if (is_uniform()) return "gaea-" + std::to_string(n[0]);
  return "gaea-" + std::to_string(n[0]) + "," + std::to_string(n[1]) + "," + std::to_string(n[2]);
}

std::size_t gaea_schema::size() const {
  const auto x = static_cast<std::size_t>(n[0]), y = static_cast<std::size_t>(n[1]),
             z = static_cast<std::size_t>(n[2]);
  return 2 * (x * y + y * z + z * x);
}

gaea_schema gaea_schema::coarser() const {
  return {{std::max(1, n[0] - 1), std::max(1, n[1] - 1), std::max(1, n[2] - 1)}};
}

glm::dvec3 cube_point(int key, double u, double v) {
  const int axis = key / 2;
  glm::dvec3 p(0.0);
  p[axis] = (key % 2 == 0) ? 1.0 : -1.0;
  p[(axis + 1) % 3] = u;
  p[(axis + 2) % 3] = v;
  return p;
}

code_book::code_book(gaea_schema schema, code_vector_rule rule) : schema_(schema), rule_(rule) {
  for (int a = 0; a < 3; ++a)
    if (schema.n[a] < 1 || schema.n[a] > max_subdivisions)
      throw std::invalid_argument("code_book: subdivision counts must be 1.." +
                                  std::to_string(max_subdivisions));
  vectors_.reserve(schema.size());
  for (int key = 0; key < key_count; ++key) {
    face_offset_[key] = static_cast<std::uint32_t>(vectors_.size());
    const auto [cu, cv] = cells_on_face(key);
    for (int i = 0; i < cu; ++i) {
      const double u0 = -1.0 + 2.0 * i / cu, u1 = -1.0 + 2.0 * (i + 1) / cu;
      for (int j = 0; j < cv; ++j) {
        const double v0 = -1.0 + 2.0 * j / cv, v1 = -1.0 + 2.0 * (j + 1) / cv;
        glm::dvec3 c;
        switch (rule) {
        case code_vector_rule::cell_centre:
          c = normalized(cube_point(key, 0.5 * (u0 + u1), 0.5 * (v0 + v1)));
          break;
        case code_vector_rule::corner_mean:
          c = normalized(normalized(cube_point(key, u0, v0)) + normalized(cube_point(key, u1, v0)) +
                         normalized(cube_point(key, u1, v1)) + normalized(cube_point(key, u0, v1)));
          break;
        case code_vector_rule::quad_normal: {
          // Corners in counter-clockwise order seen from outside; for a quad the Newell
          // normal is the cross product of its diagonals.
          const glm::dvec3 p00 = normalized(cube_point(key, u0, v0));
          const glm::dvec3 p10 = normalized(cube_point(key, u1, v0));
          const glm::dvec3 p11 = normalized(cube_point(key, u1, v1));
          const glm::dvec3 p01 = normalized(cube_point(key, u0, v1));
          glm::dvec3 n = cross(p11 - p00, p01 - p10);
          if (key % 2 == 1) n = -n; // tangent frame is left-handed on the negative faces
          c = normalized(n);
          break;
        }
        }
        vectors_.push_back(c);
      }
    }
  }
  face_offset_[key_count] = static_cast<std::uint32_t>(vectors_.size());
}

std::array<int, 2> code_book::cells_on_face(int key) const {
  const int axis = key / 2;
  return {schema_.n[(axis + 1) % 3], schema_.n[(axis + 2) % 3]};
}

cube_cell code_book::cell(std::uint32_t index) const {
  int key = 0;
  while (index >= face_offset_[key + 1]) ++key;
  const int cv = cells_on_face(key)[1];
  const auto local = static_cast<int>(index - face_offset_[key]);
  return {key, local / cv, local % cv};
}

std::uint32_t code_book::index(const cube_cell& c) const {
  return face_offset_[c.key] + static_cast<std::uint32_t>(c.i * cells_on_face(c.key)[1] + c.j);
}

std::uint32_t code_book::parent_in(std::uint32_t index, const gaea_schema& coarser) const {
  for (int a = 0; a < 3; ++a)
    if (coarser.n[a] > schema_.n[a] || coarser.n[a] < 1)
      throw std::invalid_argument("parent_in: " + coarser.name() + " is not coarser than " +
                                  schema_.name());
  const cube_cell c = cell(index);
  const int axis = c.key / 2;
  const int fu = schema_.n[(axis + 1) % 3], fv = schema_.n[(axis + 2) % 3];
  const int pu = coarser.n[(axis + 1) % 3], pv = coarser.n[(axis + 2) % 3];
  // Cell centre (i + 1/2) / fu in [0, 1] lands in coarse cell floor(centre * pu); in integers:
  const int i = ((2 * c.i + 1) * pu) / (2 * fu);
  const int j = ((2 * c.j + 1) * pv) / (2 * fv);
  std::uint32_t offset = 0;
  for (int k = 0; k < c.key; ++k) {
    const int ax = k / 2;
    offset += static_cast<std::uint32_t>(coarser.n[(ax + 1) % 3] * coarser.n[(ax + 2) % 3]);
  }
  return offset + static_cast<std::uint32_t>(i * pv + j);
}

} // namespace ecove::geometry
