#include "geometry/partition_stats.hpp"

#include <algorithm>
#include <stdexcept>

namespace ecove::geometry {

std::vector<std::uint32_t> faces_per_code(std::span<const std::uint32_t> codes, std::size_t code_book_size) {
  std::vector<std::uint32_t> count(code_book_size, 0);
  for (std::uint32_t c : codes) {
    if (c >= code_book_size) throw std::out_of_range("faces_per_code: code beyond the code-book");
    ++count[c];
  }
  return count;
}

density_percent code_densities(std::span<const std::uint32_t> codes, std::size_t code_book_size) {
  density_percent d;
  if (code_book_size == 0) return d;
  d.average = 100.0 / static_cast<double>(code_book_size);
  if (codes.empty()) return d;
  const auto count = faces_per_code(codes, code_book_size);
  const auto [lo, hi] = std::minmax_element(count.begin(), count.end());
  const double total = static_cast<double>(codes.size());
  d.highest = 100.0 * *hi / total;
  d.lowest = 100.0 * *lo / total;
  return d;
}

fragment_summary summarize_fragments(const fragmentation& f) {
  fragment_summary s;
  s.fragments = f.count();
  for (std::uint32_t size : f.fragment_size) {
    s.largest = std::max<std::size_t>(s.largest, size);
    if (size == 1) ++s.orphans;
  }
  return s;
}

} // namespace ecove::geometry
