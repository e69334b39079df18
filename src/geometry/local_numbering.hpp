#pragma once
/// Vertices of a subset renumbered 0, 1, 2, ... in first-use order, as a part's own vertex list
/// needs them: a dense table over the source's vertices (4 bytes each), O(1) a lookup, where a
/// hash map took most of a scene part's build at dragon x16.

#include <cstdint>
#include <utility>
#include <vector>

namespace ecove::geometry {

class local_numbering {
public:
  /// For source vertex indices 0 .. source_vertices - 1.
  explicit local_numbering(std::size_t source_vertices) : local_(source_vertices, none) {}

  /// Source vertex v's local index, and whether this is its first use (the caller then appends
  /// its data, so local indices and appended vertices stay in step).
  std::pair<std::uint32_t, bool> add(std::uint32_t v) {
    std::uint32_t& l = local_[v];
    if (l != none) return {l, false};
    l = count_++;
    return {l, true};
  }
  std::uint32_t size() const { return count_; }

private:
  static constexpr std::uint32_t none = UINT32_MAX;
  std::vector<std::uint32_t> local_;
  std::uint32_t count_ = 0;
};

} // namespace ecove::geometry
