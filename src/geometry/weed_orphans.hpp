#pragma once
/// Orphan weeding (thesis 2.2.3): the least popular fragments give their faces to neighbours.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/group_polygons.hpp"
#include "geometry/triangle_mesh.hpp"
#include "geometry/vertex_faces.hpp"

namespace ecove::geometry {

struct weeding_options {
  double strength_weight = 0.5;  ///< w_s: weight of the share of faces (eq. 2.6)
  double influence_weight = 0.5; ///< w_i: weight of the share of area (eq. 2.7)
  /// Terminating condition. With target_fragments > 0: weed the least popular fragments until
  /// that many are left. Else with popularity_threshold > 0: weed every fragment less popular
  /// than it. Else: weed every orphan (single-face fragment) until none is left.
  std::size_t target_fragments = 0;
  double popularity_threshold = 0.0;
  adjacency connectivity = adjacency::edge; ///< how weeded faces may join a neighbour
};

struct weeding_result {
  fragmentation fragments;                 ///< numbered by lowest face, like group_polygons
  std::vector<std::uint32_t> codes;        ///< per face: the code-vector of its fragment now
  std::vector<std::uint32_t> fragment_code;///< per fragment
  std::size_t weeded = 0;   ///< fragments dissolved into neighbours
  std::size_t stranded = 0; ///< chosen for weeding but kept: no kept fragment reachable (an island)
};

/// Popularity of each fragment: w_s |F| / M + w_i A_F / A_M, with face areas `areas`.
std::vector<double> fragment_popularity(const fragmentation& f, std::span<const double> areas,
                                        double strength_weight, double influence_weight);

/// Weeds fragments (see weeding_options). The faces of a weeded fragment are grouped again
/// against a code-book of only their neighbouring kept fragments' code-vectors: in rounds,
/// each such face adjacent to a kept fragment joins the adjacent fragment whose code-vector is
/// nearest its normal (largest dot; ties to the lower fragment), so they grow inward from the
/// neighbours. A face only ever joins a fragment it touches, so fragments stay connected and
/// each face stays in exactly one. Fragments are never merged with each other.
/// `normals` may hold zero vectors (degenerate faces: they join their lowest adjacent fragment);
/// empty, each face's normal is made when needed as classify_faces makes it (quantize_normal of
/// triangle_normal), for the orphans only.
weeding_result weed_orphans(const triangle_mesh& mesh, const vertex_faces& incidence,
                            std::span<const std::uint32_t> codes, const fragmentation& fragments,
                            std::span<const glm::dvec3> normals, std::span<const double> areas,
                            std::span<const glm::dvec3> code_vectors, const weeding_options& options);

/// L2,1 distortion per unit area (Cohen-Steiner et al. 2004, CGAL's VSA): sum over faces of
/// area x |n_face - n_region|^2, n_region the fragment's area-weighted mean normal, divided by
/// the total area. 0 for planar fragments, at most 4.
double l21_distortion(const fragmentation& f, std::span<const glm::dvec3> normals, std::span<const double> areas);

} // namespace ecove::geometry
