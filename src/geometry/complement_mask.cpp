#include "geometry/complement_mask.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include <glm/common.hpp>

#include <meshoptimizer.h>

#include "geometry/decimate_openmesh.hpp"

namespace ecove::geometry {

void check_complement_options(const complement_options& o) {
  const auto text = [](double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  };
  if (!(o.budget > 0.0 && o.budget <= 1e6))
    throw std::invalid_argument("mask_budget " + text(o.budget) +
                                ": expected a fraction of the own triangles above 0 (0.1: a tenth), at most 1e6");
  if (!(o.error >= 0.0 && o.error <= 1.0))
    throw std::invalid_argument("mask_error " + text(o.error) + ": expected a fraction of the mesh's extent, 0 to 1");
  if (o.piece_triangles == 0) throw std::invalid_argument("piece_triangles 0: expected at least 1 triangle a piece");
}

std::vector<std::uint32_t> border_vertices(std::span<const std::array<std::uint32_t, 3>> triangles) {
  std::unordered_map<std::uint64_t, std::uint32_t> uses; // undirected edge -> triangles using it
  uses.reserve(triangles.size() * 3);
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t a = t[k], b = t[(k + 1) % 3];
      ++uses[std::min(a, b) << 32 | std::max(a, b)];
    }
  std::vector<std::uint32_t> out;
  for (const auto& [e, n] : uses)
    if (n == 1) out.insert(out.end(), {static_cast<std::uint32_t>(e >> 32), static_cast<std::uint32_t>(e)});
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

complement_mask build_complement_mask(const triangle_mesh& mesh, std::span<const std::uint8_t> owned,
                                      const complement_options& o) {
  check_complement_options(o);
  if (owned.size() != mesh.faces.size())
    throw std::invalid_argument("build_complement_mask: " + std::to_string(owned.size()) + " owner flags for " +
                                std::to_string(mesh.faces.size()) + " faces");
  std::vector<std::array<std::uint32_t, 3>> rest;
  std::size_t own = 0;
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    if (owned[f]) ++own;
    else rest.push_back(mesh.faces[f]);
  }
  complement_mask m;
  m.source_triangles = rest.size();
  m.border_vertices = border_vertices(rest).size();
  const auto target = static_cast<std::size_t>(std::ceil(o.budget * double(own)));
  std::vector<std::array<std::uint32_t, 3>> kept;
  if (rest.size() > target) {
    // Both simplifiers see positions relative to the box centre in units of the extent (float
    // keeps its precision far from the origin, and a scaled model gets the same floats, so the
    // same mask) and return indices into the mesh's vertices: kept positions stay exact.
    glm::dvec3 lo(std::numeric_limits<double>::max()), hi(std::numeric_limits<double>::lowest());
    for (const auto& v : mesh.vertices) {
      lo = glm::min(lo, v);
      hi = glm::max(hi, v);
    }
    const glm::dvec3 c = 0.5 * (lo + hi);
    const double extent = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
    if (o.with == mask_simplifier::meshopt) {
      // Snapped to 2^-16 of the extent: the collapse order depends on ties, and without the snap
      // the rounding of a model moved 1e6 from the origin (1e-9 of its extent) reordered enough
      // collapses to change 0.024% of a frame's pixels (bunny, x y z + 1e6, 1024x768); with it
      // 0.010%. A coarser grid keeps more collapses alike (2^-12: the masks came out identical)
      // but simplifies from positions that far off: the bunny's masks then missed 0.033% of the
      // pixels against 0.025%, the dragon's 0.018% against 0.013% (P = 4), in every frame of
      // every model, which is the worse trade. Distinct vertices stay distinct: meshoptimizer
      // takes equal positions for one vertex (a seam) and locks it, and the dragon's
      // near-coincident vertices (7.8% at 2^-12) then kept its masks at 2.5-6x their budget. A
      // vertex whose snapped position is taken by another keeps its unsnapped one.
      const double unit = extent > 0.0 ? extent : 1.0, grid = 65536.0;
      std::vector<float> xyz(mesh.vertices.size() * 3);
      struct key_hash {
        std::size_t operator()(const std::array<float, 3>& p) const {
          std::size_t h = 0;
          for (float x : p) h = h * 0x9E3779B97F4A7C15ull + std::hash<float>{}(x);
          return h;
        }
      };
      std::unordered_map<std::array<float, 3>, std::uint32_t, key_hash> taken; // snapped position -> vertex
      taken.reserve(mesh.vertices.size());
      for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        std::array<float, 3> snapped, plain;
        for (int k = 0; k < 3; ++k) {
          const double u = (mesh.vertices[v][k] - c[k]) / unit;
          snapped[k] = static_cast<float>(std::round(u * grid) / grid);
          plain[k] = static_cast<float>(u);
        }
        const auto [it, fresh] = taken.try_emplace(snapped, static_cast<std::uint32_t>(v));
        const bool same_point = fresh || mesh.vertices[it->second] == mesh.vertices[v];
        const auto& p = same_point ? snapped : plain;
        for (int k = 0; k < 3; ++k) xyz[3 * v + k] = p[k];
      }
      std::vector<std::uint32_t> in(rest.size() * 3), out(rest.size() * 3);
      for (std::size_t t = 0; t < rest.size(); ++t)
        for (int k = 0; k < 3; ++k) in[3 * t + k] = rest[t][k];
      float reached = 0.0f;
      const std::size_t n = meshopt_simplify(out.data(), in.data(), in.size(), xyz.data(), mesh.vertices.size(),
                                             3 * sizeof(float), 3 * target, static_cast<float>(o.error),
                                             meshopt_SimplifyLockBorder, &reached);
      for (std::size_t t = 0; t < n / 3; ++t) kept.push_back({out[3 * t], out[3 * t + 1], out[3 * t + 2]});
      m.error = reached; // meshopt's error is relative to the extent of the positions it was given
    } else {
      kept = decimate_openmesh(mesh.vertices, rest, target, o.error, c, extent).triangles;
      m.error = o.error; // the bound it was given (OpenMesh reports no distance)
    }
    m.simplified = kept.size() < rest.size();
  }
  if (!m.simplified) {
    kept = std::move(rest);
    m.error = 0.0;
  }
  local_numbering local(mesh.vertices.size()); // the kept triangles' vertices, compacted in first-use order
  m.triangles.reserve(kept.size());
  append_compacted(mesh, kept, local, m);
  return m;
}

void append_compacted(const triangle_mesh& mesh, std::span<const std::array<std::uint32_t, 3>> triangles,
                      local_numbering& local, complement_mask& m) {
  for (const auto& t : triangles) {
    std::array<std::uint32_t, 3> u{};
    for (int k = 0; k < 3; ++k) {
      const auto [l, fresh] = local.add(t[k]);
      if (fresh) m.vertices.push_back(mesh.vertices[t[k]]);
      u[k] = l;
    }
    m.triangles.push_back(u);
  }
}

} // namespace ecove::geometry
