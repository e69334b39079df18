#include "geometry/group_polygons.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>

namespace ecove::geometry {
namespace {

// Union-find over faces; the root of a set is its lowest face (union by index), which makes
// the final numbering independent of the order of unions.
class disjoint_sets {
public:
  explicit disjoint_sets(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }

  std::uint32_t find(std::uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]]; // path halving
      x = parent_[x];
    }
    return x;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) parent_[b] = a;
    else parent_[a] = b;
  }

private:
  std::vector<std::uint32_t> parent_;
};

} // namespace

fragmentation group_polygons(const triangle_mesh& mesh, const vertex_faces& incidence,
                             std::span<const std::uint32_t> codes, adjacency rule) {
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
    for_each_shared_edge(mesh, incidence, [&](std::uint32_t f, std::uint32_t g) {
      if (codes[f] == codes[g]) sets.unite(f, g);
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
