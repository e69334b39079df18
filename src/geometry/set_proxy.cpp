#include "geometry/set_proxy.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <unordered_map>

#include <glm/common.hpp>

#include <meshoptimizer.h>

namespace ecove::geometry {

proxy_frame frame_of(const triangle_mesh& mesh) {
  glm::dvec3 lo(std::numeric_limits<double>::max()), hi(std::numeric_limits<double>::lowest());
  for (const auto& v : mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  proxy_frame f;
  if (mesh.vertices.empty()) return f;
  f.centre = 0.5 * (lo + hi);
  const double e = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  f.extent = e > 0.0 ? e : 1.0;
  return f;
}

double proxy_fraction(double budget, std::uint32_t peers) {
  return peers > 1 ? budget / double(peers - 1) : budget;
}

namespace {

/// Border vertices (local ids) of a triangle list: on an edge exactly one triangle uses
/// (counted with multiplicity, so a degenerate triangle's repeated edge counts twice). O(n):
/// each edge is looked up among the triangles around its first vertex.
std::size_t count_border_vertices(const std::vector<std::uint32_t>& tri) {
  std::uint32_t vertices = 0;
  for (auto v : tri) vertices = std::max(vertices, v + 1);
  const std::size_t n = tri.size() / 3;
  std::vector<std::uint32_t> start(std::size_t{vertices} + 1, 0), around(3 * n);
  for (std::size_t c = 0; c < 3 * n; ++c) ++start[tri[c] + 1];
  for (std::uint32_t v = 0; v < vertices; ++v) start[v + 1] += start[v];
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t c = 0; c < 3 * n; ++c) around[fill[tri[c]]++] = static_cast<std::uint32_t>(c / 3); // ascending per vertex
  }
  const auto uses = [&](std::uint32_t t, std::uint32_t a, std::uint32_t b) {
    int k = 0;
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t x = tri[3 * t + e], y = tri[3 * t + (e + 1) % 3];
      k += (x == a && y == b) || (x == b && y == a);
    }
    return k;
  };
  std::vector<std::uint8_t> on(vertices, 0);
  for (std::size_t t = 0; t < n; ++t)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = tri[3 * t + e], b = tri[3 * t + (e + 1) % 3];
      int count = 0;
      for (std::uint32_t i = start[a], last = UINT32_MAX; i < start[a + 1] && count < 2; ++i)
        if (around[i] != last) count += uses(last = around[i], a, b); // a triangle listed once per corner at a
      if (count == 1) on[a] = on[b] = 1;
    }
  return static_cast<std::size_t>(std::count(on.begin(), on.end(), std::uint8_t{1}));
}

} // namespace

set_proxy build_set_proxy(const triangle_mesh& mesh, const proxy_frame& frame, std::span<const std::uint32_t> faces,
                          double fraction, const complement_options& o) {
  if (o.with != mask_simplifier::meshopt)
    throw std::invalid_argument("mask_simplifier openmesh: owner-set proxies are built with meshopt only");
  if (!(fraction > 0.0)) throw std::invalid_argument("build_set_proxy: the fraction kept must be above 0");
  set_proxy p;
  p.source_triangles = faces.size();
  if (faces.empty()) return p;
  // Local vertices in ascending mesh order (the same set numbers its vertices the same way,
  // whatever order its faces come in), triangles in the faces' own order.
  std::vector<std::uint32_t> local(mesh.vertices.size(), 0), verts; // mesh vertex -> 1 + local id (0: unused)
  for (auto f : faces)
    for (auto v : mesh.faces[f]) local[v] = 1;
  for (std::uint32_t v = 0; v < local.size(); ++v)
    if (local[v]) {
      verts.push_back(v);
      local[v] = static_cast<std::uint32_t>(verts.size());
    }
  std::vector<std::uint32_t> in(faces.size() * 3);
  for (std::size_t t = 0; t < faces.size(); ++t)
    for (int k = 0; k < 3; ++k) in[3 * t + k] = local[mesh.faces[faces[t]][k]] - 1;
  local = {};
  p.border_vertices = count_border_vertices(in);
  const auto target = static_cast<std::size_t>(std::ceil(fraction * double(faces.size())));
  std::vector<std::uint32_t> out;
  if (faces.size() > target) {
    // Snapped to 2^-16 of the whole mesh's extent: the collapse order depends on ties, and the
    // snap keeps a model moved far from the origin collapsing as at the origin (see
    // build_complement_mask). A vertex whose snapped position another vertex of the set took
    // first (mesh order) keeps its unsnapped one: meshoptimizer takes equal positions for one
    // vertex and would lock it as a seam.
    const double grid = 65536.0;
    std::vector<float> xyz(verts.size() * 3), plain(verts.size() * 3);
    for (std::size_t v = 0; v < verts.size(); ++v)
      for (int k = 0; k < 3; ++k) {
        const double u = (mesh.vertices[verts[v]][k] - frame.centre[k]) / frame.extent;
        xyz[3 * v + k] = static_cast<float>(std::round(u * grid) / grid);
        plain[3 * v + k] = static_cast<float>(u);
      }
    {
      struct key_hash {
        std::size_t operator()(const std::array<float, 3>& k) const { // equal keys, equal hashes: -0 is +0 here
          const float z[3] = {k[0] + 0.0f, k[1] + 0.0f, k[2] + 0.0f};
          std::uint32_t b[3];
          std::memcpy(b, z, sizeof b);
          return (std::size_t{b[0]} * 0x9E3779B97F4A7C15ull) ^ (std::size_t{b[1]} * 0xC2B2AE3D27D4EB4Full) ^ b[2];
        }
      };
      std::unordered_map<std::array<float, 3>, std::uint32_t, key_hash> first; // snapped position -> its first vertex
      first.reserve(verts.size());
      for (std::uint32_t v = 0; v < verts.size(); ++v) {
        const auto [it, fresh] = first.try_emplace(std::array<float, 3>{xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2]}, v);
        if (!fresh && mesh.vertices[verts[v]] != mesh.vertices[verts[it->second]])
          for (int k = 0; k < 3; ++k) xyz[3 * v + k] = plain[3 * v + k];
      }
    }
    plain = {};
    // meshoptimizer's error is relative to the extent of the positions it is given (this set's
    // box, in units of the whole extent): scaled so that the bound stays a fraction of the whole.
    float lo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), std::numeric_limits<float>::max()};
    float hi[3] = {std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest()};
    for (std::size_t v = 0; v < verts.size(); ++v)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], xyz[3 * v + k]);
        hi[k] = std::max(hi[k], xyz[3 * v + k]);
      }
    const float set_extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
    if (set_extent > 0.0f) {
      out.resize(in.size());
      float reached = 0.0f;
      const std::size_t n = meshopt_simplify(out.data(), in.data(), in.size(), xyz.data(), verts.size(), 3 * sizeof(float),
                                             3 * target, static_cast<float>(o.error / set_extent),
                                             meshopt_SimplifyLockBorder, &reached);
      out.resize(n);
      p.error = double(reached) * set_extent;
      p.simplified = n < in.size();
    }
  }
  const std::vector<std::uint32_t>& kept = p.simplified ? out : in;
  if (!p.simplified) p.error = 0.0;
  p.triangles.resize(kept.size() / 3);
  for (std::size_t t = 0; t < p.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) p.triangles[t][k] = verts[kept[3 * t + k]];
  return p;
}

std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, const std::vector<std::vector<std::uint32_t>>& sets,
                                         double fraction, const complement_options& o, unsigned threads,
                                         const std::function<void(std::size_t)>& done) {
  const std::vector<std::span<const std::uint32_t>> views(sets.begin(), sets.end());
  return build_set_proxies(mesh, views, fraction, o, threads, done);
}

std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, std::span<const std::span<const std::uint32_t>> sets,
                                         double fraction, const complement_options& o, unsigned threads,
                                         const std::function<void(std::size_t)>& done) {
  check_complement_options(o);
  const proxy_frame frame = frame_of(mesh);
  std::vector<set_proxy> out(sets.size());
  // Largest sets first: with fewer threads than sets the last one to start is a small one.
  std::vector<std::size_t> order(sets.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return sets[a].size() > sets[b].size(); });
  std::atomic<std::size_t> finished{0};
  parallel_for(sets.size(), threads, [&](std::size_t i) {
    out[order[i]] = build_set_proxy(mesh, frame, sets[order[i]], fraction, o);
    const std::size_t k = finished.fetch_add(1) + 1;
    if (done) done(k);
  });
  return out;
}

complement_mask complement_from_proxies(const triangle_mesh& mesh, std::span<const set_proxy* const> others) {
  complement_mask m;
  std::size_t kept = 0;
  for (const set_proxy* p : others) {
    m.source_triangles += p->source_triangles;
    m.simplified |= p->simplified;
    m.error = std::max(m.error, p->error);
    kept += p->triangles.size();
  }
  local_numbering local(mesh.vertices.size());
  m.triangles.reserve(kept);
  for (const set_proxy* p : others) append_compacted(mesh, p->triangles, local, m);
  std::vector<std::uint32_t> flat;
  flat.reserve(m.triangles.size() * 3);
  for (const auto& t : m.triangles) flat.insert(flat.end(), t.begin(), t.end());
  m.border_vertices = count_border_vertices(flat);
  return m;
}

} // namespace ecove::geometry
