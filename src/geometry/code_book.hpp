#pragma once
/// Gaea-sphere code-books (thesis 2.2.1, 2.2.2): the code-vectors that face normals are
/// quantized to.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/enum_names.hpp"

namespace ecove::geometry {

/// Gaea-Nx,Ny,Nz: a cube whose edges along X, Y, Z are cut into nx, ny, nz equal parts, its
/// vertices projected onto the unit sphere. Gaea-N is Gaea-N,N,N. Each count is >= 1.
struct gaea_schema {
  std::array<int, 3> n{1, 1, 1};
  /// The largest count per axis parse() and code books take (code_book.cpp says why).
  static constexpr int max_count = 512;

  static gaea_schema uniform(int n) { return {{n, n, n}}; }

  /// Parses "gaea-3", "gaea-3,2,4", "g3", "G-3,2,4" (case-insensitive). Throws
  /// std::invalid_argument naming the text and what was expected.
  static gaea_schema parse(std::string_view text);

  /// "gaea-3" when uniform, else "gaea-3,2,4".
  std::string name() const;

  bool is_uniform() const { return n[0] == n[1] && n[1] == n[2]; }

  /// Code-vector count, eq. 2.5: 2 (nx ny + ny nz + nz nx); eq. 2.4 (6 N^2) when uniform.
  std::size_t size() const;

  /// Each count decreased by one (never below 1): the next sphere up the hierarchy.
  gaea_schema coarser() const;

  friend bool operator==(const gaea_schema&, const gaea_schema&) = default;
};

/// Which vector of a projected cube cell is its code-vector. The thesis does not say; only
/// quad_normal reproduces its bunny densities (Tables 4.2-4.5) to the printed two decimals
/// (see docs/partitioning.md and tests/geometry/partition_stats_test.cpp).
enum class code_vector_rule {
  quad_normal,  ///< normal of the projected quad (the Gaea-sphere polygon's own normal, Newell)
  corner_mean,  ///< mean of the four projected corners, normalized
  cell_centre,  ///< the cube cell's centre projected onto the sphere
};


/// The six key vectors of Gaea-1, in code-book order: +X, -X, +Y, -Y, +Z, -Z.
/// A cube face is identified by its key index k: axis k / 2, sign + when k is even.
inline constexpr int key_count = 6;

/// Where a code-vector comes from: cube face (= its key vector) and cell (i, j), i along the
/// face's first tangent axis (axis+1 mod 3), j along the second (axis+2 mod 3).
struct cube_cell {
  int key;
  int i;
  int j;
};

/// The code-vectors of one Gaea schema. Order: by key (+X, -X, +Y, -Y, +Z, -Z), then i, then
/// j. The order is the tie rule of classification (lowest index wins), so it is part of the
/// contract. Code-vectors are unit length and distinct.
class code_book {
public:
  explicit code_book(gaea_schema schema, code_vector_rule rule = code_vector_rule::quad_normal);

  const gaea_schema& schema() const { return schema_; }
  code_vector_rule rule() const { return rule_; }
  std::size_t size() const { return vectors_.size(); }
  const std::vector<glm::dvec3>& vectors() const { return vectors_; }
  const glm::dvec3& operator[](std::size_t i) const { return vectors_[i]; }

  /// Cells along the first and second tangent axis of a cube face.
  std::array<int, 2> cells_on_face(int key) const;
  /// Index of the first code-vector of a cube face.
  std::uint32_t face_offset(int key) const { return face_offset_[key]; }

  cube_cell cell(std::uint32_t index) const;
  std::uint32_t index(const cube_cell& c) const;

  /// Index in Gaea-1 (0..5): the key vector this code-vector descends from.
  int key(std::uint32_t index) const { return cell(index).key; }

  /// Index, in the code-book of `coarser`, of the cell holding this code-vector's cell centre.
  /// Requires coarser.n[a] <= schema().n[a] on every axis (checked: std::invalid_argument).
  std::uint32_t parent_in(std::uint32_t index, const gaea_schema& coarser) const;

private:
  gaea_schema schema_;
  code_vector_rule rule_;
  std::vector<glm::dvec3> vectors_;
  std::array<std::uint32_t, key_count + 1> face_offset_{};
};

/// Point on the cube [-1,1]^3 of face `key` at tangent coordinates (u, v) in [-1, 1].
glm::dvec3 cube_point(int key, double u, double v);

} // namespace ecove::geometry

template <> struct ecove::enum_table<ecove::geometry::code_vector_rule> {
  static constexpr std::string_view what = "code-vector rule";
  static constexpr enum_names_of<geometry::code_vector_rule, 7> names{{
      {geometry::code_vector_rule::quad_normal, "quad-normal"},
      {geometry::code_vector_rule::corner_mean, "corner-mean"},
      {geometry::code_vector_rule::cell_centre, "cell-centre"},
      {geometry::code_vector_rule::quad_normal, "quad_normal"}, // aliases
      {geometry::code_vector_rule::corner_mean, "corner_mean"},
      {geometry::code_vector_rule::cell_centre, "cell_centre"},
      {geometry::code_vector_rule::cell_centre, "cell-center"},
  }};
};
