#pragma once
/// Polygon grouping (thesis Algorithm 2.1, section 2.1.2): fragments are maximal connected
/// sets of faces that share one code-vector.

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "geometry/enum_names.hpp"
#include "geometry/triangle_mesh.hpp"
#include "geometry/vertex_faces.hpp"

namespace ecove::geometry {

/// How two faces connect. `vertex` is the thesis's written definition ("every vertex is
/// connected to another"): faces touching at a single vertex join. `edge` joins only faces
/// that share an edge (both endpoints). Non-manifold edges and vertices connect all their faces.
enum class adjacency { vertex, edge };


struct fragmentation {
  /// Fragment of each face. Fragments are numbered in the order of their lowest face index.
  std::vector<std::uint32_t> fragment_of_face;
  /// Face count of each fragment.
  std::vector<std::uint32_t> fragment_size;
  std::size_t count() const { return fragment_size.size(); }
};

/// Groups faces into fragments. `codes[f]` is face f's code-vector (any integer labels work).
/// With the edge rule, the mesh's vertices are split over `threads` worker threads (0: the
/// machine's cores; the vertex rule keeps one); the fragments do not depend on it.
fragmentation group_polygons(const triangle_mesh& mesh, const vertex_faces& incidence,
                             std::span<const std::uint32_t> codes, adjacency rule, unsigned threads = 1);

} // namespace ecove::geometry

template <> struct ecove::enum_table<ecove::geometry::adjacency> {
  static constexpr std::string_view what = "adjacency";
  static constexpr enum_names_of<geometry::adjacency, 2> names{
      {{geometry::adjacency::vertex, "vertex"}, {geometry::adjacency::edge, "edge"}}};
};
