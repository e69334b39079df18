#include "geometry/classify_faces.hpp"

#include <algorithm>
#include <limits>

namespace ecove::geometry {

namespace {

bool is_zero(const glm::dvec3& n) { return n.x == 0.0 && n.y == 0.0 && n.z == 0.0; }

} // namespace

face_codes classify_faces(const triangle_mesh& mesh, const vertex_faces& incidence,
                          const std::vector<glm::dvec3>& normals, const normal_classifier& classify,
                          const progress_fn& progress) {
  const std::size_t n = mesh.faces.size();
  std::vector<std::uint32_t> codes(n);
  constexpr std::size_t chunk = 1u << 16;
  for (std::size_t begin = 0; begin < n; begin += chunk) {
    const std::size_t end = std::min(n, begin + chunk);
    for (std::size_t f = begin; f < end; ++f) codes[f] = is_zero(normals[f]) ? 0 : classify(normals[f]);
    if (progress) progress(static_cast<double>(end) / static_cast<double>(n));
  }
  return resolve_degenerate_faces(mesh, incidence, normals, std::move(codes));
}

face_codes resolve_degenerate_faces(const triangle_mesh& mesh, const vertex_faces& incidence,
                                    const std::vector<glm::dvec3>& normals, std::vector<std::uint32_t> codes) {
  constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();
  face_codes out;
  out.codes = std::move(codes);
  std::vector<std::uint32_t> pending;
  for (std::uint32_t f = 0; f < mesh.faces.size(); ++f)
    if (is_zero(normals[f])) {
      out.codes[f] = none;
      pending.push_back(f);
    }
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
