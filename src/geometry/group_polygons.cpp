#include "geometry/group_polygons.hpp"

#include <algorithm>
#include <atomic>
#include <numeric>
#include <stdexcept>
#include <string>

#include "geometry/parallel_for.hpp"

namespace ecove::geometry {
namespace {

// Union-find over faces; the root of a set is its lowest face (a root is only ever linked under
// a lower one), which makes the final numbering independent of the order of unions. Safe from
// several threads at once: a root is linked by compare-and-swap, and path halving only ever
// points a face at one of its ancestors.
class disjoint_sets {
public:
  explicit disjoint_sets(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }

  std::uint32_t find(std::uint32_t x) {
    for (;;) {
      const std::uint32_t p = at(x).load(std::memory_order_relaxed);
      if (p == x) return x;
      const std::uint32_t g = at(p).load(std::memory_order_relaxed);
      if (g != p) { // halving: x's parent only ever becomes a higher ancestor
        std::uint32_t expected = p;
        at(x).compare_exchange_weak(expected, g, std::memory_order_relaxed);
      }
      x = g;
    }
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    for (;;) {
      a = find(a);
      b = find(b);
      if (a == b) return;
      if (a < b) std::swap(a, b); // link the higher root under the lower
      std::uint32_t expected = a;
      if (at(a).compare_exchange_strong(expected, b, std::memory_order_acq_rel)) return;
      // a stopped being a root meanwhile: look again
    }
  }

private:
  std::atomic_ref<std::uint32_t> at(std::uint32_t x) { return std::atomic_ref<std::uint32_t>(parent_[x]); }
  std::vector<std::uint32_t> parent_;
};

} // namespace

fragmentation group_polygons(const triangle_mesh& mesh, const vertex_faces& incidence,
                             std::span<const std::uint32_t> codes, adjacency rule, unsigned threads) {
  const std::size_t n = mesh.faces.size();
  if (codes.size() != n) throw std::invalid_argument("group_polygons: one code per face expected");
  disjoint_sets sets(n);
  if (rule == adjacency::vertex) {
    // At each vertex, join every face to the first earlier face of the same code there.
    for (std::uint32_t v = 0; v < incidence.vertex_count(); ++v) {
      const auto faces = incidence[v];
      for (std::size_t a = 1; a < faces.size(); ++a)
        for (std::size_t b = 0; b < a; ++b)
          if (codes[faces[a]] == codes[faces[b]]) {
            sets.unite(faces[a], faces[b]);
            break;
          }
    }
  } else {
    // Vertices in blocks, each block's shared edges (those whose lower vertex is in it) on one
    // worker: every edge is visited once, by one thread.
    constexpr std::uint32_t block = 1u << 15;
    const std::uint32_t nv = incidence.vertex_count();
    parallel_for((nv + block - 1) / block, threads, [&](std::size_t b) {
      const auto first = static_cast<std::uint32_t>(b * block);
      for_each_shared_edge(mesh, incidence, first, std::min(nv, first + block), [&](std::uint32_t f, std::uint32_t g) {
        if (codes[f] == codes[g]) sets.unite(f, g);
      });
    });
  }
  fragmentation out;
  out.fragment_of_face.resize(n);
  // Roots are the lowest face of their set, so visiting faces in order meets each root first.
  for (std::uint32_t f = 0; f < n; ++f) {
    const std::uint32_t root = sets.find(f);
    if (root == f) {
      out.fragment_of_face[f] = static_cast<std::uint32_t>(out.fragment_size.size());
      out.fragment_size.push_back(0);
    } else {
      out.fragment_of_face[f] = out.fragment_of_face[root];
    }
    ++out.fragment_size[out.fragment_of_face[f]];
  }
  return out;
}

} // namespace ecove::geometry
