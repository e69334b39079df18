#pragma once
/// The EMP core in one call: face normals, code-book, classification, polygon grouping.

#include <cstddef>
#include <functional>
#include <optional>
#include <string_view>

#include "geometry/classify_faces.hpp"
#include "geometry/code_book.hpp"
#include "geometry/group_polygons.hpp"
#include "geometry/partition_stats.hpp"
#include "geometry/triangle_mesh.hpp"
#include "geometry/weed_orphans.hpp"

namespace ecove::geometry {

struct partition_options {
  gaea_schema schema = gaea_schema::uniform(3);
  code_vector_rule rule = code_vector_rule::quad_normal;
  adjacency connectivity = adjacency::edge;
  /// Orphan weeding after grouping (thesis 2.2.3); none when empty.
  std::optional<weeding_options> weeding;
  /// After weeding, merge neighbouring fragments by least L2,1 cost until this many remain
  /// (merge_fragments); 0: no merging. A merged fragment's code is the code-vector nearest its
  /// area-weighted mean normal.
  std::size_t merge_to = 0;
  /// Also measure the L2,1 distortion of the final fragments.
  bool distortion = false;
  /// Worker threads for the per-face steps (classification, grouping by edges, normals and
  /// areas for weeding);
  /// 0: the machine's cores. The partition does not depend on it; `ecove partition` keeps 1 so
  /// that its step timings compare with the thesis's single-core tables.
  unsigned threads = 1;
  /// Called as (stage, fraction done) during the long steps; may be empty.
  std::function<void(std::string_view stage, double fraction)> progress;
};

/// Wall-clock milliseconds of each step.
struct partition_timings {
  double code_book = 0.0; ///< code-vectors and the classifier's lookup grid
  double classify = 0.0;  ///< face normals and their classification
  double group = 0.0;     ///< adjacency and fragments
  double weed = 0.0;      ///< face normals and areas, popularity, regrouping (0 without weeding)
  double merge = 0.0;     ///< merging to options.merge_to (0 without)
};

struct mesh_partition {
  gaea_schema schema;
  std::size_t code_book_size = 0;
  face_codes codes;
  fragmentation fragments;       ///< after weeding, when it ran
  density_percent density;       ///< of the classification, before weeding
  fragment_summary summary;      ///< of `fragments`
  fragment_summary before_weeding; ///< equal to summary without weeding
  std::size_t weeded = 0, stranded = 0;
  double l21_distortion = -1.0;  ///< per unit area; -1 unless options.distortion
  partition_timings timings_ms;
  double classifier_mean_candidates = 0.0;
  std::size_t classifier_bytes = 0;
};

mesh_partition partition_mesh(const triangle_mesh& mesh, const partition_options& options);

} // namespace ecove::geometry
