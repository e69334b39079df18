#pragma once
/// Complement masks (issue 12): for one agent, every face it does not own is one occluder
/// surface. Only its border with the agent's own faces must stay exact (that is where holes and
/// conflicts come from); the rest is simplified to a triangle budget or an error bound. The
/// border between two other agents' sets does not matter to this agent and is not kept.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/enum_names.hpp"
#include "geometry/local_numbering.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// The simplifier behind a complement mask; both collapse edges onto existing vertices (no
/// position is ever invented, so kept vertices are bit-exact) and lock the border.
enum class mask_simplifier {
  meshopt,  ///< meshoptimizer 0.18 meshopt_simplify with meshopt_SimplifyLockBorder
  openmesh, ///< OpenMesh 9 DecimaterT + ModQuadricT, border vertices locked
};

struct complement_options {
  /// Target triangles as a fraction of the agent's own faces, 0 < budget <= 1e6 (0.1: a tenth).
  double budget = 0.1;
  /// Largest error a collapse may introduce, as a fraction of the whole mesh's extent (its
  /// bounding box's longest side), 0 to 1. The simplifier stops at whichever limit comes first.
  /// meshopt: its relative quadric error, about a distance (measured worst sampled distance 1.4x
  /// the bound on the bunny). openmesh: a bound on the area-weighted quadric cost in units of
  /// the extent, not a distance (measured 9.3x).
  double error = 0.01;
  mask_simplifier with = mask_simplifier::meshopt;
  /// Owner-set proxies only: a set of more than twice this many triangles is simplified in two
  /// stages, first in pieces of at most this many (nearby triangles, every piece's border
  /// locked, on all cores), then as one surface. meshoptimizer runs 2.8x faster per triangle on
  /// 100 k triangles than on 3.4 M (docs/large_meshes.md). At least 1.
  std::size_t piece_triangles = 131072;
};

/// Throws std::invalid_argument naming the field ("mask_budget", "mask_error") and what was expected.
void check_complement_options(const complement_options& o);

struct complement_mask {
  std::vector<glm::dvec3> vertices;                   ///< scene units, the mesh's own doubles
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< into `vertices`
  std::size_t source_triangles = 0; ///< faces outside the owner set
  std::size_t border_vertices = 0;  ///< vertices on the complement's border (locked)
  double error = 0.0; ///< meshopt: the error reached; openmesh: the bound it was given (0: kept exact)
  /// False when the complement was kept as it is: it is already within the budget, or the
  /// simplifier could not remove a triangle (too small to simplify).
  bool simplified = false;
};

/// The complement mask of the faces with owned[f] == 0. owned has one entry per face.
/// A complement with no faces gives an empty mask.
complement_mask build_complement_mask(const triangle_mesh& mesh, std::span<const std::uint8_t> owned,
                                      const complement_options& o);

/// Appends `triangles` (into the mesh's vertices) to m.triangles, each vertex added to m.vertices
/// the first time `local` (over the mesh's vertices, used for m alone) sees it: the mesh's
/// doubles, bit for bit.
void append_compacted(const triangle_mesh& mesh, std::span<const std::array<std::uint32_t, 3>> triangles,
                      local_numbering& local, complement_mask& m);

/// Vertices on the border of a triangle set: on an edge that exactly one of the triangles uses.
/// Edges are compared by vertex index. Sorted, unique.
std::vector<std::uint32_t> border_vertices(std::span<const std::array<std::uint32_t, 3>> triangles);

} // namespace ecove::geometry

template <> struct ecove::enum_table<ecove::geometry::mask_simplifier> {
  static constexpr std::string_view what = "mask simplifier";
  static constexpr enum_names_of<geometry::mask_simplifier, 2> names{
      {{geometry::mask_simplifier::meshopt, "meshopt"}, {geometry::mask_simplifier::openmesh, "openmesh"}}};
};
