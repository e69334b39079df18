#include "geometry/classify_faces.hpp"

#include "geometry/face_normals.hpp"
#include "geometry/parallel_for.hpp"

#include <algorithm>
#include <cmath>
#include <array>
#include <limits>
#include <mutex>

namespace ecove::geometry {

glm::dvec3 quantize_normal(const glm::dvec3& n) {
  constexpr double grid = 16777216.0; // 2^24: exact scaling, nearbyint rounds half to even
  return {std::nearbyint(n.x * grid) / grid, std::nearbyint(n.y * grid) / grid, std::nearbyint(n.z * grid) / grid};
}

face_codes classify_faces(const triangle_mesh& mesh, const vertex_faces& incidence, const normal_classifier& classify,
                          const progress_fn& progress, unsigned threads) {
  const std::size_t n = mesh.faces.size();
  std::vector<std::uint32_t> codes(n);
  // Blocks of faces on the threads; within a block, normals go through a small buffer so that
  // the classifier can batch its lookups. Each block lists its degenerate faces (ascending).
  constexpr std::size_t block = 1u << 16, batch = 256;
  const std::size_t blocks = (n + block - 1) / block;
  std::vector<std::vector<std::uint32_t>> degenerate_in(blocks);
  std::mutex progress_lock;
  std::size_t blocks_done = 0;
  parallel_for(blocks, threads, [&](std::size_t b) {
    std::array<glm::dvec3, batch> normals;
    const std::size_t end = std::min(n, (b + 1) * block);
    for (std::size_t begin = b * block; begin < end; begin += batch) {
      const std::size_t count = std::min(batch, end - begin);
      for (std::size_t i = 0; i < count; ++i) {
        const auto& t = mesh.faces[begin + i];
        normals[i] = quantize_normal(triangle_normal(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]));
        if (normals[i] == glm::dvec3(0.0)) degenerate_in[b].push_back(static_cast<std::uint32_t>(begin + i));
      }
      // Zero normals classify to 0, then resolve_degenerate_faces gives them their real code.
      classify.classify(std::span(normals.data(), count), std::span(codes.data() + begin, count));
    }
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_lock);
      progress(static_cast<double>(++blocks_done) / static_cast<double>(blocks));
    }
  });
  std::vector<std::uint32_t> degenerate;
  for (const auto& d : degenerate_in) degenerate.insert(degenerate.end(), d.begin(), d.end());
  return resolve_degenerate_faces(mesh, incidence, std::move(codes), degenerate);
}

face_codes resolve_degenerate_faces(const triangle_mesh& mesh, const vertex_faces& incidence,
                                    std::vector<std::uint32_t> codes, const std::vector<std::uint32_t>& degenerate) {
  constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();
  face_codes out;
  out.codes = std::move(codes);
  std::vector<std::uint32_t> pending = degenerate;
  for (std::uint32_t f : pending) out.codes[f] = none;
  out.degenerate = pending.size();
  std::vector<std::pair<std::uint32_t, std::uint32_t>> resolved; // (face, code) of this round
  while (!pending.empty()) {
    resolved.clear();
    std::vector<std::uint32_t> still;
    for (std::uint32_t f : pending) {
      std::uint32_t best_face = none;
      const auto& t = mesh.faces[f];
      for (int e = 0; e < 3; ++e)
        for (std::uint32_t g : incidence[t[e]])
          if (g != f && g < best_face && out.codes[g] != none && face_has_vertex(mesh, g, t[(e + 1) % 3]))
            best_face = g;
      if (best_face == none) still.push_back(f);
      else resolved.emplace_back(f, out.codes[best_face]);
    }
    if (resolved.empty()) break;
    for (const auto& [f, code] : resolved) out.codes[f] = code; // applied after the round
    pending.swap(still);
  }
  out.degenerate_unresolved = pending.size();
  for (std::uint32_t f : pending) out.codes[f] = 0;
  return out;
}

} // namespace ecove::geometry
