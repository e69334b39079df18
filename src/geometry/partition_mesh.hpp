#pragma once
/// The EMP core in one call: face normals, code-book, classification, polygon grouping.

#include <cstddef>
#include <functional>
#include <string_view>

#include "geometry/classify_faces.hpp"
#include "geometry/code_book.hpp"
#include "geometry/group_polygons.hpp"
#include "geometry/partition_stats.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

struct partition_options {
  gaea_schema schema = gaea_schema::uniform(3);
  code_vector_rule rule = code_vector_rule::quad_normal;
  adjacency connectivity = adjacency::edge;
  /// Called as (stage, fraction done) during the long steps; may be empty.
  std::function<void(std::string_view stage, double fraction)> progress;
};

/// Wall-clock milliseconds of each step.
struct partition_timings {
  double code_book = 0.0; ///< code-vectors and the classifier's lookup grid
  double classify = 0.0;  ///< face normals and their classification
  double group = 0.0;     ///< adjacency and fragments
};

struct mesh_partition {
  gaea_schema schema;
  std::size_t code_book_size = 0;
  face_codes codes;
  fragmentation fragments;
  density_percent density;
  fragment_summary summary;
  partition_timings timings_ms;
  double classifier_mean_candidates = 0.0;
  std::size_t classifier_bytes = 0;
};

mesh_partition partition_mesh(const triangle_mesh& mesh, const partition_options& options);

} // namespace ecove::geometry
