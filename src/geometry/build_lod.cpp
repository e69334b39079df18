#include "geometry/build_lod.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <meshoptimizer.h>

#include "geometry/parallel_for.hpp"
#include "geometry/release_memory.hpp"

namespace ecove::geometry {

namespace {

/// A node of the median-split tree over `order`: a leaf holds [b, e); an inner node, children.
struct split_node {
  std::size_t b = 0, e = 0;
  int child[2] = {-1, -1};
  int height = 0; ///< 0 for a leaf
};

/// Median splits of the triangles' centroids across the longest side of their box, until each
/// leaf [b, e) of `order` holds at most `most`. Returns the node's index in `nodes`.
int split(std::vector<std::uint32_t>& order, std::size_t b, std::size_t e, const std::vector<glm::vec3>& centroid,
          std::size_t most, std::vector<split_node>& nodes) {
  const int id = static_cast<int>(nodes.size());
  nodes.push_back({b, e});
  if (e - b <= most) return id;
  glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
  for (std::size_t i = b; i < e; ++i) {
    lo = glm::min(lo, centroid[order[i]]);
    hi = glm::max(hi, centroid[order[i]]);
  }
  const glm::vec3 d = hi - lo;
  const int axis = d.x >= d.y && d.x >= d.z ? 0 : (d.y >= d.z ? 1 : 2);
  const std::size_t m = b + (e - b) / 2;
  std::nth_element(order.begin() + static_cast<std::ptrdiff_t>(b), order.begin() + static_cast<std::ptrdiff_t>(m),
                   order.begin() + static_cast<std::ptrdiff_t>(e), [&](std::uint32_t x, std::uint32_t y) {
                     const float cx = centroid[x][axis], cy = centroid[y][axis];
                     return cx < cy || (cx == cy && x < y); // ties by index: the same groups on any machine
                   });
  const int l = split(order, b, m, centroid, most, nodes);
  const int r = split(order, m, e, centroid, most, nodes);
  nodes[id].child[0] = l;
  nodes[id].child[1] = r;
  nodes[id].height = 1 + std::max(nodes[l].height, nodes[r].height);
  return id;
}

struct built_group {
  lod_group group;
  std::vector<lod_level> levels;                       ///< first_cluster relative to the group's clusters
  std::vector<cluster> clusters;                       ///< first relative to the group's triangles
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< global vertex indices
  /// What the parent starts from: the coarsest level's triangles (global), or for an inner
  /// node without levels its children's together. Freed once the parent is built.
  std::vector<std::uint32_t> coarsest;
  float coarsest_error = 0.0f;
  std::uint32_t coarsest_rank = 0;
};

/// Levels of one node from `input` (global indices, 3 a triangle): a leaf keeps `input` as its
/// level 0; an inner node keeps only what it simplifies further, its errors and ranks going on
/// from `base_error` and `base_rank`. Each level halves the one before, its border locked.
built_group build_group(std::span<const glm::vec3> positions, std::vector<std::uint32_t> input, bool leaf, float base_error,
                        std::uint32_t base_rank, const lod_options& o) {
  built_group out;
  // Local vertices: meshopt_simplify takes O(vertex count) memory per call.
  std::vector<std::uint32_t> global(input);
  std::sort(global.begin(), global.end());
  global.erase(std::unique(global.begin(), global.end()), global.end());
  std::vector<glm::vec3> xyz(global.size());
  for (std::size_t i = 0; i < global.size(); ++i) xyz[i] = positions[global[i]];
  if (leaf) {
    glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
    for (const auto& p : xyz) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
    out.group.lo = lo;
    out.group.hi = hi;
  }
  for (auto& v : input) v = static_cast<std::uint32_t>(std::lower_bound(global.begin(), global.end(), v) - global.begin());
  std::vector<std::vector<std::uint32_t>> level_index;
  std::vector<float> error;
  std::vector<std::uint32_t> rank;
  if (leaf) {
    error.push_back(0.0f);
    rank.push_back(0);
  }
  const float scale = meshopt_simplifyScale(&xyz[0].x, xyz.size(), sizeof(glm::vec3));
  const std::size_t most = std::max<std::size_t>(o.max_levels, 1) - (leaf ? 1 : 0);
  {
    const std::vector<std::uint32_t>* prev = &input;
    float err = base_error;
    for (std::size_t made = 0; made < most; ++made) {
      const std::size_t target = std::max<std::size_t>(1, static_cast<std::size_t>(double(prev->size() / 3) * o.ratio)) * 3;
      std::vector<std::uint32_t> next(prev->size());
      float e = 0.0f;
      next.resize(meshopt_simplify(next.data(), prev->data(), prev->size(), &xyz[0].x, xyz.size(), sizeof(glm::vec3), target,
                                   1.0f, meshopt_SimplifyLockBorder, &e));
      // An empty level would open a hole (a small closed part collapses whole); one that barely
      // shrank is as far as the locked border lets this node go.
      if (next.empty() || double(next.size()) > double(o.least_gain) * double(prev->size())) break;
      // A jump in error means the locked border now forces the collapses: the parent, where
      // that border is free, goes on from here. A node's first level is kept regardless.
      if (made > 0 && err > 0.0f && err + e * scale > o.max_error_growth * err) break;
      err += e * scale;
      error.push_back(err);
      rank.push_back(base_rank + static_cast<std::uint32_t>(made) + 1);
      level_index.push_back(std::move(next));
      prev = &level_index.back();
    }
  }
  if (leaf) level_index.insert(level_index.begin(), std::move(input));
  cluster_options co = o.clusters;
  co.threads = 1;
  for (std::size_t l = 0; l < level_index.size(); ++l) {
    std::vector<std::array<std::uint32_t, 3>> tris(level_index[l].size() / 3);
    for (std::size_t t = 0; t < tris.size(); ++t) tris[t] = {level_index[l][3 * t], level_index[l][3 * t + 1], level_index[l][3 * t + 2]};
    auto c = build_clusters(xyz, tris, co);
    lod_level level;
    level.first_cluster = static_cast<std::uint32_t>(out.clusters.size());
    level.clusters = static_cast<std::uint32_t>(c.clusters.size());
    level.triangles = static_cast<std::uint32_t>(c.triangles.size());
    level.error = error[l];
    level.rank = rank[l];
    out.levels.push_back(level);
    const auto base = static_cast<std::uint32_t>(out.triangles.size());
    for (auto k : c.clusters) {
      k.first += base;
      out.clusters.push_back(k);
    }
    for (const auto& t : c.triangles) out.triangles.push_back({global[t[0]], global[t[1]], global[t[2]]});
  }
  if (!level_index.empty()) {
    out.coarsest = std::move(level_index.back());
    for (auto& v : out.coarsest) v = global[v];
    out.coarsest_error = error.back();
    out.coarsest_rank = rank.back();
  } else { // an inner node that could not go coarser: its input, as it came
    out.coarsest.resize(input.size());
    for (std::size_t i = 0; i < input.size(); ++i) out.coarsest[i] = global[input[i]];
    out.coarsest_error = base_error;
    out.coarsest_rank = base_rank;
  }
  return out;
}

} // namespace

lod_hierarchy build_lod(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                        const lod_options& o) {
  lod_hierarchy h;
  h.full_triangles = triangles.size();
  if (triangles.empty()) return h;
  std::vector<glm::vec3> centroid(triangles.size());
  std::vector<std::uint32_t> order(triangles.size());
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    centroid[t] = (positions[triangles[t][0]] + positions[triangles[t][1]] + positions[triangles[t][2]]) / 3.0f;
    order[t] = t;
  }
  std::vector<split_node> nodes;
  const std::size_t most = o.group_triangles ? o.group_triangles : std::max<std::size_t>(16384, triangles.size() / 256);
  split(order, 0, order.size(), centroid, most, nodes);
  release(centroid);
  // Group numbers: the leaves in split order, then the inner nodes by height (children first).
  std::vector<int> by_height(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) by_height[i] = static_cast<int>(i);
  std::stable_sort(by_height.begin(), by_height.end(), [&](int a, int b) { return nodes[a].height < nodes[b].height; });
  std::vector<std::uint32_t> group_of(nodes.size());
  for (std::size_t g = 0; g < by_height.size(); ++g) group_of[by_height[g]] = static_cast<std::uint32_t>(g);
  std::vector<built_group> built(nodes.size());
  // One height at a time, its nodes in parallel: a node needs its children's coarsest levels.
  for (std::size_t first = 0; first < by_height.size();) {
    std::size_t last = first;
    while (last < by_height.size() && nodes[by_height[last]].height == nodes[by_height[first]].height) ++last;
    parallel_for(last - first, o.threads, [&](std::size_t k) {
      const auto& n = nodes[by_height[first + k]];
      auto& out = built[group_of[by_height[first + k]]];
      if (n.child[0] < 0) {
        std::vector<std::uint32_t> input;
        input.reserve((n.e - n.b) * 3);
        for (std::size_t i = n.b; i < n.e; ++i)
          for (auto v : triangles[order[i]]) input.push_back(v);
        out = build_group(positions, std::move(input), true, 0.0f, 0, o);
        return;
      }
      auto& a = built[group_of[n.child[0]]];
      auto& b = built[group_of[n.child[1]]];
      if (o.merge) {
        std::vector<std::uint32_t> input(std::move(a.coarsest));
        input.insert(input.end(), b.coarsest.begin(), b.coarsest.end());
        out = build_group(positions, std::move(input), false, std::max(a.coarsest_error, b.coarsest_error),
                          std::max(a.coarsest_rank, b.coarsest_rank), o);
      }
      release(a.coarsest);
      release(b.coarsest);
      out.group.lo = glm::min(a.group.lo, b.group.lo);
      out.group.hi = glm::max(a.group.hi, b.group.hi);
      out.group.child[0] = group_of[n.child[0]];
      out.group.child[1] = group_of[n.child[1]];
    });
    first = last;
  }
  release(order);
  for (auto& g : built) {
    lod_group group = g.group;
    group.first_level = static_cast<std::uint32_t>(h.levels.size());
    group.levels = static_cast<std::uint32_t>(g.levels.size());
    const auto cluster_base = static_cast<std::uint32_t>(h.clusters.size());
    const auto triangle_base = static_cast<std::uint32_t>(h.triangles.size());
    for (auto l : g.levels) {
      l.first_cluster += cluster_base;
      h.levels.push_back(l);
    }
    for (auto c : g.clusters) {
      c.first += triangle_base;
      h.clusters.push_back(c);
    }
    h.triangles.insert(h.triangles.end(), g.triangles.begin(), g.triangles.end());
    h.leaves += group.leaf();
    h.groups.push_back(group);
    g = {};
  }
  h.root = static_cast<std::uint32_t>(h.groups.size() - 1);
  return h;
}

std::vector<std::uint32_t> choose_levels(const lod_hierarchy& h, const glm::dvec3& eye, const glm::dvec3& forward,
                                         double pixels_per_unit, double near, double max_pixels) {
  std::vector<std::uint32_t> out;
  if (h.groups.empty()) return out;
  out.reserve(h.leaves);
  std::vector<std::uint32_t> stack{h.root};
  while (!stack.empty()) {
    const auto& group = h.groups[stack.back()];
    stack.pop_back();
    std::uint32_t pick = no_group;
    if (max_pixels > 0.0 && group.levels > 0) {
      double depth = std::numeric_limits<double>::infinity(); // least over the box: at a corner
      for (int k = 0; k < 8; ++k) {
        const glm::dvec3 corner(k & 1 ? group.hi.x : group.lo.x, k & 2 ? group.hi.y : group.lo.y, k & 4 ? group.hi.z : group.lo.z);
        depth = std::min(depth, glm::dot(corner - eye, forward));
      }
      depth = std::max(depth, near);
      for (std::uint32_t l = group.leaf() ? 1 : 0; l < group.levels; ++l) {
        if (double(h.levels[group.first_level + l].error) * pixels_per_unit / depth > max_pixels) break;
        pick = group.first_level + l;
      }
    }
    if (pick == no_group && group.leaf()) pick = group.first_level;
    if (pick != no_group) {
      out.push_back(pick);
      continue;
    }
    stack.push_back(group.child[1]);
    stack.push_back(group.child[0]);
  }
  return out;
}

} // namespace ecove::geometry
