#include "geometry/build_clusters.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <meshoptimizer.h>

#include "geometry/parallel_for.hpp"

namespace ecove::geometry {

namespace {

/// Cluster limits as meshoptimizer asserts them: 3..255 vertices, 4..512 triangles, a multiple
/// of 4. Both builders keep the same ones.
std::size_t vertex_limit(const cluster_options& o) { return std::clamp<std::size_t>(o.max_vertices, 3, 255); }
std::size_t triangle_limit(const cluster_options& o) { return std::clamp<std::size_t>(o.max_triangles / 4 * 4, 4, 512); }

/// A cluster of triangles [first, first + count) with meshoptimizer's bounds.
cluster cluster_of(std::uint32_t first, std::uint32_t count, const meshopt_Bounds& b) {
  cluster c;
  c.first = first;
  c.count = count;
  c.center = glm::vec3(b.center[0], b.center[1], b.center[2]);
  c.radius = b.radius;
  c.apex = glm::vec3(b.cone_apex[0], b.cone_apex[1], b.cone_apex[2]);
  c.axis = glm::vec3(b.cone_axis[0], b.cone_axis[1], b.cone_axis[2]);
  c.cutoff = b.cone_cutoff;
  return c;
}

clustered_triangles build_chunk(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                                const cluster_options& o) {
  clustered_triangles out;
  if (triangles.empty()) return out;
  const std::size_t n = triangles.size() * 3;
  std::vector<std::uint32_t> index(n);
  for (std::size_t t = 0; t < triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) index[3 * t + k] = triangles[t][k];
  const float* xyz = &positions[0].x;
  const std::size_t stride = sizeof(glm::vec3);
  if (o.optimize_vertex_cache) {
    std::vector<std::uint32_t> ordered(n);
    meshopt_optimizeVertexCache(ordered.data(), index.data(), n, positions.size());
    index.swap(ordered);
  }
  const std::size_t max_v = vertex_limit(o), max_t = triangle_limit(o);
  const std::size_t bound = meshopt_buildMeshletsBound(n, max_v, max_t);
  std::vector<meshopt_Meshlet> meshlets(bound);
  std::vector<unsigned int> meshlet_vertices(bound * max_v);
  std::vector<unsigned char> meshlet_triangles(bound * max_t * 3);
  meshlets.resize(meshopt_buildMeshlets(meshlets.data(), meshlet_vertices.data(), meshlet_triangles.data(), index.data(), n,
                                        xyz, positions.size(), stride, max_v, max_t, o.cone_weight));
  out.triangles.reserve(triangles.size());
  out.clusters.reserve(meshlets.size());
  for (const auto& m : meshlets) {
    const auto first = static_cast<std::uint32_t>(out.triangles.size());
    for (std::uint32_t t = 0; t < m.triangle_count; ++t) {
      std::array<std::uint32_t, 3> tri{};
      for (int k = 0; k < 3; ++k)
        tri[k] = meshlet_vertices[m.vertex_offset + meshlet_triangles[m.triangle_offset + 3 * t + k]];
      out.triangles.push_back(tri);
    }
    out.clusters.push_back(cluster_of(first, m.triangle_count,
                                      meshopt_computeMeshletBounds(&meshlet_vertices[m.vertex_offset],
                                                                   &meshlet_triangles[m.triangle_offset], m.triangle_count, xyz,
                                                                   positions.size(), stride)));
  }
  return out;
}

// The grid builder's bins: 8 x 8 cells of the octahedral map of the normal (about 14 degrees
// across), and cells of a cubic grid holding about 2,000 triangles each on a surface.
constexpr int normal_bins = 8;

std::uint32_t normal_bin(const glm::vec3& n) {
  const float l = std::fabs(n.x) + std::fabs(n.y) + std::fabs(n.z);
  float u = n.x / l, v = n.y / l;
  if (n.z < 0.0f) { // the lower half folded over the diagonals
    const float fu = (1.0f - std::fabs(v)) * (u >= 0.0f ? 1.0f : -1.0f), fv = (1.0f - std::fabs(u)) * (v >= 0.0f ? 1.0f : -1.0f);
    u = fu;
    v = fv;
  }
  const auto cell = [](float x) { return std::clamp(static_cast<int>((x * 0.5f + 0.5f) * normal_bins), 0, normal_bins - 1); };
  return static_cast<std::uint32_t>(cell(v) * normal_bins + cell(u));
}

clustered_triangles build_grid(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                               std::size_t max_v, std::size_t max_t) {
  clustered_triangles out;
  const std::size_t n = triangles.size();
  if (n == 0) return out;
  glm::vec3 lo(std::numeric_limits<float>::max()), hi(std::numeric_limits<float>::lowest());
  for (const auto& t : triangles)
    for (auto v : t) {
      lo = glm::min(lo, positions[v]);
      hi = glm::max(hi, positions[v]);
    }
  const glm::vec3 extent = hi - lo;
  const float longest = std::max({extent.x, extent.y, extent.z});
  const int g = std::clamp(static_cast<int>(std::lround(std::sqrt(double(n) / 2000.0))), 1, 256);
  const float cell = longest > 0.0f ? longest / float(g) : 1.0f;
  int dims[3];
  for (int k = 0; k < 3; ++k) dims[k] = std::clamp(static_cast<int>(std::ceil(extent[k] / cell)), 1, g);
  // Key: cell, then normal bin. A zero-area triangle takes the bin of the one before it in the
  // list (it rasterizes nothing, and so must not start a cluster of its own).
  std::vector<std::uint32_t> cell_of(n), bin_of(n);
  std::uint32_t last_bin = 0;
  for (std::size_t t = 0; t < n; ++t) {
    const glm::vec3 &a = positions[triangles[t][0]], &b = positions[triangles[t][1]], &c = positions[triangles[t][2]];
    const glm::vec3 nrm = glm::cross(b - a, c - a);
    if (std::fabs(nrm.x) + std::fabs(nrm.y) + std::fabs(nrm.z) > 0.0f) last_bin = normal_bin(nrm);
    bin_of[t] = last_bin;
    const glm::vec3 centre = (a + b + c) / 3.0f - lo;
    int i[3];
    for (int k = 0; k < 3; ++k) i[k] = std::clamp(static_cast<int>(centre[k] / cell), 0, dims[k] - 1);
    cell_of[t] = static_cast<std::uint32_t>((i[2] * dims[1] + i[1]) * dims[0] + i[0]);
  }
  // Counting sorts, stable: by bin, then by cell (so by cell, then bin, then list order).
  const auto counting_sort = [&](const std::vector<std::uint32_t>& key, std::size_t keys, const std::vector<std::uint32_t>& in) {
    std::vector<std::uint32_t> start(keys + 1, 0), sorted(in.size());
    for (auto t : in) ++start[key[t] + 1];
    for (std::size_t k = 0; k < keys; ++k) start[k + 1] += start[k];
    for (auto t : in) sorted[start[key[t]]++] = t;
    return sorted;
  };
  std::vector<std::uint32_t> order(n);
  for (std::uint32_t t = 0; t < n; ++t) order[t] = t;
  order = counting_sort(bin_of, normal_bins * normal_bins, order);
  order = counting_sort(cell_of, std::size_t(dims[0]) * dims[1] * dims[2], order);
  // Packed in that order; a cluster ends at a new key or at a limit.
  std::vector<std::uint32_t> stamp(positions.size(), UINT32_MAX), index;
  std::uint32_t id = 0, vertices = 0;
  out.triangles.reserve(n);
  const auto close = [&] {
    if (index.empty()) return;
    const auto count = static_cast<std::uint32_t>(index.size() / 3);
    out.clusters.push_back(cluster_of(static_cast<std::uint32_t>(out.triangles.size() - count), count,
                                      meshopt_computeClusterBounds(index.data(), index.size(), &positions[0].x,
                                                                   positions.size(), sizeof(glm::vec3))));
    index.clear();
    vertices = 0;
    ++id;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t t = order[i];
    std::uint32_t fresh = 0;
    for (auto v : triangles[t]) fresh += stamp[v] != id;
    if (i > 0 && (cell_of[t] != cell_of[order[i - 1]] || bin_of[t] != bin_of[order[i - 1]] || vertices + fresh > max_v ||
                  index.size() / 3 >= max_t))
      close();
    for (auto v : triangles[t]) {
      if (stamp[v] != id) {
        stamp[v] = id;
        ++vertices;
      }
      index.push_back(v);
    }
    out.triangles.push_back(triangles[t]);
  }
  close();
  return out;
}

} // namespace

namespace {
clustered_triangles build_any(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                              const cluster_options& o) {
  if (o.builder == cluster_builder::grid)
    return build_grid(positions, triangles, vertex_limit(o), triangle_limit(o));
  const std::size_t chunk = std::max<std::size_t>(o.chunk_triangles, 1);
  if (triangles.size() <= chunk) return build_chunk(positions, triangles, o);
  // Pieces of the list clustered on their own, joined in list order: the same clusters on any
  // number of threads. A cluster never spans two pieces.
  const std::size_t pieces = (triangles.size() + chunk - 1) / chunk;
  std::vector<clustered_triangles> part(pieces);
  parallel_for(pieces, o.threads, [&](std::size_t i) {
    part[i] = build_chunk(positions, triangles.subspan(i * chunk, std::min(chunk, triangles.size() - i * chunk)), o);
  });
  clustered_triangles out;
  out.triangles.reserve(triangles.size());
  for (auto& p : part) {
    const auto base = static_cast<std::uint32_t>(out.triangles.size());
    for (auto c : p.clusters) {
      c.first += base;
      out.clusters.push_back(c);
    }
    out.triangles.insert(out.triangles.end(), p.triangles.begin(), p.triangles.end());
    p = {}; // its memory back before the next is copied
  }
  return out;
}
} // namespace

clustered_triangles build_clusters(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                                   const cluster_options& o) {
  clustered_triangles out = build_any(positions, triangles, o);
  parallel_for(out.clusters.size(), o.threads, [&](std::size_t i) {
    cluster& c = out.clusters[i];
    glm::dvec3 area(0.0);
    for (std::uint32_t t = c.first; t < c.first + c.count; ++t) {
      const auto& tri = out.triangles[t];
      for (auto v : tri) {
        c.lo = glm::min(c.lo, positions[v]);
        c.hi = glm::max(c.hi, positions[v]);
      }
      const glm::dvec3 a(positions[tri[0]]), b(positions[tri[1]]), d(positions[tri[2]]);
      area += glm::cross(b - a, d - a);
    }
    const double len = glm::length(area);
    if (len > 0.0 && std::isfinite(len)) {
      c.slab_normal = glm::vec3(area / len);
      const glm::dvec3 n(c.slab_normal); // the stored normal's slab, exactly
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (std::uint32_t t = c.first; t < c.first + c.count; ++t)
        for (auto v : out.triangles[t]) {
          const double s = glm::dot(n, glm::dvec3(positions[v]));
          lo = std::min(lo, s);
          hi = std::max(hi, s);
        }
      // Widened by float's rounding of the bounds (the test adds its own margin for depth).
      const double pad = 1e-6 * (std::abs(lo) + std::abs(hi)) + 1e-7;
      c.slab_lo = static_cast<float>(lo - pad);
      c.slab_hi = static_cast<float>(hi + pad);
    }
  });
  return out;
}

} // namespace ecove::geometry
