#include "geometry/build_clusters.hpp"

#include <algorithm>

#include <meshoptimizer.h>

#include "geometry/parallel_for.hpp"

namespace ecove::geometry {

namespace {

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
  // meshoptimizer asserts 3 <= vertices <= 255 and 4 <= triangles <= 512, a multiple of 4.
  const std::size_t max_v = std::clamp<std::size_t>(o.max_vertices, 3, 255);
  const std::size_t max_t = std::clamp<std::size_t>(o.max_triangles / 4 * 4, 4, 512);
  const std::size_t bound = meshopt_buildMeshletsBound(n, max_v, max_t);
  std::vector<meshopt_Meshlet> meshlets(bound);
  std::vector<unsigned int> meshlet_vertices(bound * max_v);
  std::vector<unsigned char> meshlet_triangles(bound * max_t * 3);
  meshlets.resize(meshopt_buildMeshlets(meshlets.data(), meshlet_vertices.data(), meshlet_triangles.data(), index.data(), n,
                                        xyz, positions.size(), stride, max_v, max_t, o.cone_weight));
  out.triangles.reserve(triangles.size());
  out.clusters.reserve(meshlets.size());
  for (const auto& m : meshlets) {
    cluster c;
    c.first = static_cast<std::uint32_t>(out.triangles.size());
    c.count = m.triangle_count;
    for (std::uint32_t t = 0; t < m.triangle_count; ++t) {
      std::array<std::uint32_t, 3> tri{};
      for (int k = 0; k < 3; ++k)
        tri[k] = meshlet_vertices[m.vertex_offset + meshlet_triangles[m.triangle_offset + 3 * t + k]];
      out.triangles.push_back(tri);
    }
    const meshopt_Bounds b = meshopt_computeMeshletBounds(&meshlet_vertices[m.vertex_offset], &meshlet_triangles[m.triangle_offset],
                                                          m.triangle_count, xyz, positions.size(), stride);
    c.center = glm::vec3(b.center[0], b.center[1], b.center[2]);
    c.radius = b.radius;
    c.apex = glm::vec3(b.cone_apex[0], b.cone_apex[1], b.cone_apex[2]);
    c.axis = glm::vec3(b.cone_axis[0], b.cone_axis[1], b.cone_axis[2]);
    c.cutoff = b.cone_cutoff;
    out.clusters.push_back(c);
  }
  return out;
}

} // namespace

clustered_triangles build_clusters(std::span<const glm::vec3> positions, std::span<const std::array<std::uint32_t, 3>> triangles,
                                   const cluster_options& o) {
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

} // namespace ecove::geometry
