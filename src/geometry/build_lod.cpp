#include "geometry/build_lod.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <meshoptimizer.h>

#include "geometry/parallel_for.hpp"

namespace ecove::geometry {

namespace {

/// Median splits of the triangles' centroids across the longest side of their box, until each
/// piece [b, e) of `order` holds at most `most`.
void split(std::vector<std::uint32_t>& order, std::size_t b, std::size_t e, const std::vector<glm::vec3>& centroid,
           std::size_t most, std::vector<std::pair<std::size_t, std::size_t>>& pieces) {
  if (e - b <= most) {
    pieces.push_back({b, e});
    return;
  }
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
  split(order, b, m, centroid, most, pieces);
  split(order, m, e, centroid, most, pieces);
}

struct built_group {
  lod_group group;
  std::vector<lod_level> levels;                       ///< first_cluster relative to the group's clusters
  std::vector<cluster> clusters;                       ///< first relative to the group's triangles
  std::vector<std::array<std::uint32_t, 3>> triangles; ///< global vertex indices
};

built_group build_group(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                        std::span<const std::uint32_t> members, const lod_options& o) {
  built_group out;
  // Local vertices: meshopt_simplify takes O(vertex count) memory per call.
  std::vector<std::uint32_t> global;
  global.reserve(members.size() * 3);
  for (auto t : members)
    for (auto v : triangles[t]) global.push_back(v);
  std::sort(global.begin(), global.end());
  global.erase(std::unique(global.begin(), global.end()), global.end());
  const auto local_of = [&](std::uint32_t v) {
    return static_cast<std::uint32_t>(std::lower_bound(global.begin(), global.end(), v) - global.begin());
  };
  std::vector<glm::vec3> xyz(global.size());
  glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < global.size(); ++i) {
    xyz[i] = positions[global[i]];
    lo = glm::min(lo, xyz[i]);
    hi = glm::max(hi, xyz[i]);
  }
  out.group.lo = lo;
  out.group.hi = hi;
  std::vector<std::vector<std::uint32_t>> level_index(1);
  level_index[0].reserve(members.size() * 3);
  for (auto t : members)
    for (auto v : triangles[t]) level_index[0].push_back(local_of(v));
  std::vector<float> error{0.0f};
  const float scale = meshopt_simplifyScale(&xyz[0].x, xyz.size(), sizeof(glm::vec3));
  while (level_index.size() < std::max<std::size_t>(o.max_levels, 1)) {
    const auto& prev = level_index.back();
    const std::size_t target = std::max<std::size_t>(1, static_cast<std::size_t>(double(prev.size() / 3) * o.ratio)) * 3;
    std::vector<std::uint32_t> next(prev.size());
    float e = 0.0f;
    next.resize(meshopt_simplify(next.data(), prev.data(), prev.size(), &xyz[0].x, xyz.size(), sizeof(glm::vec3), target,
                                 1.0f, meshopt_SimplifyLockBorder, &e));
    // An empty level would open a hole (a small closed part collapses whole); one that barely
    // shrank is as far as the locked border lets this group go.
    if (next.empty() || double(next.size()) > double(o.least_gain) * double(prev.size())) break;
    error.push_back(error.back() + e * scale);
    level_index.push_back(std::move(next));
  }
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
    out.levels.push_back(level);
    const auto base = static_cast<std::uint32_t>(out.triangles.size());
    for (auto k : c.clusters) {
      k.first += base;
      out.clusters.push_back(k);
    }
    for (const auto& t : c.triangles) out.triangles.push_back({global[t[0]], global[t[1]], global[t[2]]});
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
  std::vector<std::pair<std::size_t, std::size_t>> pieces;
  const std::size_t most = o.group_triangles ? o.group_triangles : std::max<std::size_t>(16384, triangles.size() / 256);
  split(order, 0, order.size(), centroid, most, pieces);
  std::vector<built_group> built(pieces.size());
  parallel_for(pieces.size(), o.threads, [&](std::size_t g) {
    const auto [b, e] = pieces[g];
    built[g] = build_group(positions, triangles, std::span(order).subspan(b, e - b), o);
  });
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
    h.groups.push_back(group);
    g = {};
  }
  return h;
}

std::vector<std::uint32_t> choose_levels(const lod_hierarchy& h, const glm::dvec3& eye, const glm::dvec3& forward,
                                         double pixels_per_unit, double near, double max_pixels) {
  std::vector<std::uint32_t> out(h.groups.size());
  for (std::size_t g = 0; g < h.groups.size(); ++g) {
    const auto& group = h.groups[g];
    std::uint32_t pick = group.first_level;
    if (max_pixels > 0.0 && group.levels > 1) {
      double depth = std::numeric_limits<double>::infinity(); // least over the box: at a corner
      for (int k = 0; k < 8; ++k) {
        const glm::dvec3 corner(k & 1 ? group.hi.x : group.lo.x, k & 2 ? group.hi.y : group.lo.y, k & 4 ? group.hi.z : group.lo.z);
        depth = std::min(depth, glm::dot(corner - eye, forward));
      }
      depth = std::max(depth, near);
      for (std::uint32_t l = 1; l < group.levels; ++l) {
        if (double(h.levels[group.first_level + l].error) * pixels_per_unit / depth > max_pixels) break;
        pick = group.first_level + l;
      }
    }
    out[g] = pick;
  }
  return out;
}

} // namespace ecove::geometry
