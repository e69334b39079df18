#include "geometry/merge_fragments.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <queue>
#include <stdexcept>
#include <tuple>
#include <vector>

#include <glm/geometric.hpp>

namespace ecove::geometry {

fragmentation merge_fragments(const triangle_mesh& mesh, const vertex_faces& incidence, const fragmentation& fragments,
                              std::span<const glm::dvec3> normals, std::span<const double> areas, std::size_t target) {
  const std::size_t n = mesh.faces.size(), count = fragments.count();
  if (normals.size() != n || areas.size() != n) throw std::invalid_argument("merge_fragments: one normal and area per face");
  std::vector<glm::dvec3> sum(count, glm::dvec3(0.0));
  for (std::size_t f = 0; f < n; ++f) sum[fragments.fragment_of_face[f]] += areas[f] * normals[f];

  // Fragment adjacency through shared edges: pairs (a < b), from the sorted incidence lists.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  for_each_shared_edge(mesh, incidence, [&](std::uint32_t f, std::uint32_t g) {
    const std::uint32_t x = fragments.fragment_of_face[f], y = fragments.fragment_of_face[g];
    if (x != y) pairs.emplace_back(std::min(x, y), std::max(x, y));
  });
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<std::vector<std::uint32_t>> neighbours(count);
  for (const auto& [a, b] : pairs) {
    neighbours[a].push_back(b);
    neighbours[b].push_back(a);
  }

  std::vector<std::uint32_t> parent(count), version(count, 0);
  std::iota(parent.begin(), parent.end(), 0u);
  const auto find = [&](std::uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  const auto cost = [&](std::uint32_t a, std::uint32_t b) {
    return 2.0 * (glm::length(sum[a]) + glm::length(sum[b]) - glm::length(sum[a] + sum[b]));
  };
  using entry = std::tuple<double, std::uint32_t, std::uint32_t, std::uint32_t, std::uint32_t>; // cost, a, b, va, vb
  std::priority_queue<entry, std::vector<entry>, std::greater<>> queue;
  for (const auto& [a, b] : pairs) queue.emplace(cost(a, b), a, b, 0u, 0u);

  std::size_t alive = count;
  while (alive > target && !queue.empty()) {
    const auto [c, a, b, va, vb] = queue.top();
    queue.pop();
    if (parent[a] != a || parent[b] != b || version[a] != va || version[b] != vb) continue; // stale
    // Merge into the lower number; the merged region's neighbours get fresh costs.
    const std::uint32_t keep = std::min(a, b), gone = std::max(a, b);
    parent[gone] = keep;
    sum[keep] += sum[gone];
    ++version[keep];
    auto& list = neighbours[keep];
    list.insert(list.end(), neighbours[gone].begin(), neighbours[gone].end());
    neighbours[gone].clear();
    neighbours[gone].shrink_to_fit();
    for (auto& x : list) x = find(x);
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
    list.erase(std::remove(list.begin(), list.end(), keep), list.end());
    for (std::uint32_t x : list) queue.emplace(cost(std::min(keep, x), std::max(keep, x)), std::min(keep, x),
                                               std::max(keep, x), version[std::min(keep, x)], version[std::max(keep, x)]);
    --alive;
  }

  fragmentation out;
  out.fragment_of_face.resize(n);
  std::vector<std::uint32_t> renumber(count, ~0u);
  for (std::size_t f = 0; f < n; ++f) {
    std::uint32_t& r = renumber[find(fragments.fragment_of_face[f])];
    if (r == ~0u) {
      r = static_cast<std::uint32_t>(out.fragment_size.size());
      out.fragment_size.push_back(0);
    }
    out.fragment_of_face[f] = r;
    ++out.fragment_size[r];
  }
  return out;
}

} // namespace ecove::geometry
