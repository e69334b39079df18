#pragma once
/// The figures of the thesis's Tables 4.2-4.5 and of its fragment counts.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "geometry/group_polygons.hpp"

namespace ecove::geometry {

/// Share of all faces per code-vector, in percent (thesis "density"). Empty code-vectors
/// count (lowest can be 0). average is 100 / code_book_size whatever the mesh.
struct density_percent {
  double highest = 0.0;
  double lowest = 0.0;
  double average = 0.0;
};

/// Faces per code-vector.
std::vector<std::uint32_t> faces_per_code(std::span<const std::uint32_t> codes, std::size_t code_book_size);

density_percent code_densities(std::span<const std::uint32_t> codes, std::size_t code_book_size);

struct fragment_summary {
  std::size_t fragments = 0;
  std::size_t largest = 0;  ///< faces in the largest fragment
  std::size_t orphans = 0;  ///< fragments of a single face (thesis 2.2.3)
};

fragment_summary summarize_fragments(const fragmentation& f);

} // namespace ecove::geometry
