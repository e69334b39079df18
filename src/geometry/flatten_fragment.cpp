#include "geometry/flatten_fragment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include <glm/geometric.hpp>

namespace ecove::geometry {
namespace {

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) { return (std::uint64_t{a} << 32) | b; }

struct point2 {
  double x, y;
};

double cross2(const point2& o, const point2& a, const point2& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

bool segments_cross(const point2& a, const point2& b, const point2& c, const point2& d) {
  const double d1 = cross2(c, d, a), d2 = cross2(c, d, b), d3 = cross2(a, b, c), d4 = cross2(a, b, d);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
  const auto on = [](const point2& p, const point2& q, const point2& r) { // r on segment pq, collinear
    return std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) && std::min(p.y, q.y) <= r.y &&
           r.y <= std::max(p.y, q.y);
  };
  return (d1 == 0 && on(c, d, a)) || (d2 == 0 && on(c, d, b)) || (d3 == 0 && on(a, b, c)) || (d4 == 0 && on(a, b, d));
}

// Ear clipping of a simple counter-clockwise polygon. Returns false when it finds no ear
// (degenerate input); out then holds a partial result the caller discards.
bool ear_clip(const std::vector<point2>& p, std::vector<std::array<std::uint32_t, 3>>& out) {
  std::vector<std::uint32_t> idx(p.size());
  for (std::uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
  while (idx.size() > 3) {
    bool clipped = false;
    const std::size_t m = idx.size();
    for (std::size_t i = 0; i < m; ++i) {
      const std::uint32_t a = idx[(i + m - 1) % m], b = idx[i], c = idx[(i + 1) % m];
      if (cross2(p[a], p[b], p[c]) <= 0.0) continue; // reflex or flat corner
      bool empty = true;
      for (std::size_t k = 0; k < m && empty; ++k) {
        const std::uint32_t q = idx[k];
        if (q == a || q == b || q == c) continue;
        if (cross2(p[a], p[b], p[q]) >= 0.0 && cross2(p[b], p[c], p[q]) >= 0.0 && cross2(p[c], p[a], p[q]) >= 0.0)
          empty = false;
      }
      if (!empty) continue;
      out.push_back({a, b, c});
      idx.erase(idx.begin() + static_cast<std::ptrdiff_t>(i));
      clipped = true;
      break;
    }
    if (!clipped) return false;
  }
  out.push_back({idx[0], idx[1], idx[2]});
  return true;
}

glm::dvec3 closest_on_triangle(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  // Ericson, Real-Time Collision Detection, 5.1.5.
  const glm::dvec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const glm::dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const glm::dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

double distance_to(const glm::dvec3& p, const triangle_mesh& mesh, std::span<const std::array<std::uint32_t, 3>> tris) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : tris) {
    const glm::dvec3 q = closest_on_triangle(p, mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]);
    best = std::min(best, glm::length(p - q));
  }
  return best;
}

std::optional<fragment_mask> triangulate_boundary(const triangle_mesh& mesh, std::span<const std::uint32_t> faces,
                                                  const glm::dvec3& normal, const glm::dvec3& centroid);
fragment_mask simplify_keep_boundary(const triangle_mesh& mesh, fragment_mask exact, const glm::dvec3& n);

} // namespace

double bounding_diagonal(const triangle_mesh& mesh) {
  if (mesh.vertices.empty()) return 0.0;
  glm::dvec3 lo = mesh.vertices[0], hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  return glm::length(hi - lo);
}

fragment_mask flatten_fragment(const triangle_mesh& mesh, std::span<const std::uint32_t> faces,
                               const mask_options& options, double mesh_diagonal) {
  fragment_mask exact;
  for (std::uint32_t f : faces) exact.triangles.push_back(mesh.faces[f]);

  // The fragment's plane: area-weighted normal and centroid, summed relative to the first
  // corner (absolute sums far from the origin would lose the fragment's flatness).
  glm::dvec3 normal(0.0), centroid(0.0);
  double area = 0.0;
  const glm::dvec3 origin = faces.empty() ? glm::dvec3(0.0) : mesh.vertices[mesh.faces[faces[0]][0]];
  for (std::uint32_t f : faces) {
    const auto& t = mesh.faces[f];
    const glm::dvec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const glm::dvec3 n = glm::cross(b - a, c - a); // twice the area, along the face normal
    const double w = glm::length(n);
    normal += n;
    centroid += w * ((a - origin) + (b - origin) + (c - origin)) / 3.0;
    area += w;
  }
  const double nl = glm::length(normal);
  if (!(nl > 0.0) || !(area > 0.0)) return exact; // no plane: every face degenerate, or they cancel
  normal /= nl;
  centroid = origin + centroid / area;
  double deviation = 0.0;
  for (std::uint32_t f : faces)
    for (std::uint32_t v : mesh.faces[f]) deviation = std::max(deviation, std::abs(glm::dot(mesh.vertices[v] - centroid, normal)));
  if (!(options.tolerance > 0.0) || !(deviation <= options.tolerance * mesh_diagonal)) {
    exact.kind = mask_kind::exact_curved; // tolerance 0: exact masks, even for flat fragments
    return exact;
  }
  if (auto planar = triangulate_boundary(mesh, faces, normal, centroid)) return *planar;
  return simplify_keep_boundary(mesh, std::move(exact), normal);
}

namespace {

// A disk's boundary loop, ear-clipped in the fragment's plane; nullopt when the fragment is
// not a disk (holes, a pinch, no boundary) or its projected boundary folds.
std::optional<fragment_mask> triangulate_boundary(const triangle_mesh& mesh, std::span<const std::uint32_t> faces,
                                                  const glm::dvec3& normal, const glm::dvec3& centroid) {
  const std::optional<fragment_mask> not_a_disk, folded;

  // Boundary: directed edges whose reverse the fragment lacks. A disk has one boundary loop
  // and Euler characteristic V - E + F = 1.
  std::unordered_map<std::uint64_t, int> directed;
  directed.reserve(faces.size() * 4);
  for (std::uint32_t f : faces)
    for (int e = 0; e < 3; ++e)
      if (++directed[edge_key(mesh.faces[f][e], mesh.faces[f][(e + 1) % 3])] > 1)
        return not_a_disk; // inconsistent winding or non-manifold
  std::unordered_map<std::uint32_t, std::uint32_t> next;
  std::unordered_set<std::uint32_t> vertices;
  std::size_t undirected = 0;
  for (const auto& [key, count] : directed) {
    const auto a = static_cast<std::uint32_t>(key >> 32), b = static_cast<std::uint32_t>(key);
    vertices.insert(a);
    const bool has_reverse = directed.count(edge_key(b, a)) > 0;
    undirected += has_reverse ? (a < b) : 1;
    if (!has_reverse && !next.emplace(a, b).second) return not_a_disk; // pinch
  }
  const long long euler = static_cast<long long>(vertices.size()) - static_cast<long long>(undirected) +
                          static_cast<long long>(faces.size());
  if (next.empty() || euler != 1) return not_a_disk;
  std::vector<std::uint32_t> loop{next.begin()->first};
  for (std::uint32_t v = next[loop[0]]; v != loop[0]; v = next[v]) {
    if (loop.size() > next.size()) return not_a_disk;
    loop.push_back(v);
    if (!next.count(v)) return not_a_disk;
  }
  if (loop.size() != next.size()) return not_a_disk; // several loops

  // Project onto the plane; the loop must be a simple counter-clockwise polygon about +normal.
  const glm::dvec3 u = glm::normalize(std::abs(normal.x) < 0.9 ? glm::cross(normal, glm::dvec3(1, 0, 0))
                                                                 : glm::cross(normal, glm::dvec3(0, 1, 0)));
  const glm::dvec3 w = glm::cross(normal, u);
  std::vector<point2> p(loop.size());
  double signed_area = 0.0;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const glm::dvec3 d = mesh.vertices[loop[i]] - centroid;
    p[i] = {glm::dot(d, u), glm::dot(d, w)};
  }
  for (std::size_t i = 0; i < p.size(); ++i) {
    const point2 &a = p[i], &b = p[(i + 1) % p.size()];
    signed_area += a.x * b.y - b.x * a.y;
  }
  if (!(signed_area > 0.0)) return folded;
  const std::size_t m = p.size();
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = i + 1; j < m; ++j) {
      if (j == i + 1 || (i == 0 && j == m - 1)) continue; // neighbouring edges share a corner
      if (segments_cross(p[i], p[(i + 1) % m], p[j], p[(j + 1) % m])) return folded;
    }
  std::vector<std::array<std::uint32_t, 3>> local;
  if (!ear_clip(p, local)) return folded;
  fragment_mask out;
  out.kind = mask_kind::flattened;
  for (const auto& t : local) out.triangles.push_back({loop[t[0]], loop[t[1]], loop[t[2]]});
  // Flattening never adds triangles: a disk of F faces has at least F + 2 boundary corners
  // only when it has no interior vertex, and then the boundary re-triangulated has as many.
  if (out.triangles.size() > faces.size()) return folded;
  return out;
}

// Half-edge collapses of interior vertices onto a neighbour, the boundary locked: a collapse
// v -> u is taken when u and v share exactly the two vertices opposite their edge (the link
// condition, so the surface stays a manifold with the same boundary) and every triangle that
// changes keeps a positive area and faces the same way in the fragment's plane (normal . n > 0,
// and within 60 degrees of its normal before the collapse). Repeated until no vertex goes.
fragment_mask simplify_keep_boundary(const triangle_mesh& mesh, fragment_mask exact, const glm::dvec3& n) {
  std::vector<std::array<std::uint32_t, 3>> tris = exact.triangles;
  std::vector<char> alive(tris.size(), 1);
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> around; // vertex -> triangles (may hold dead ones)
  std::unordered_map<std::uint64_t, int> directed;
  for (std::uint32_t t = 0; t < tris.size(); ++t)
    for (int e = 0; e < 3; ++e) {
      around[tris[t][e]].push_back(t);
      ++directed[edge_key(tris[t][e], tris[t][(e + 1) % 3])];
    }
  std::unordered_set<std::uint32_t> locked; // boundary and non-manifold vertices
  for (const auto& [key, count] : directed) {
    const auto a = static_cast<std::uint32_t>(key >> 32), b = static_cast<std::uint32_t>(key);
    if (count > 1 || !directed.count(edge_key(b, a))) {
      locked.insert(a);
      locked.insert(b);
    }
  }
  const auto& p = mesh.vertices;
  const auto normal_of = [&](const std::array<std::uint32_t, 3>& t) { return glm::cross(p[t[1]] - p[t[0]], p[t[2]] - p[t[0]]); };
  std::vector<std::uint32_t> interior;
  for (const auto& [v, ts] : around)
    if (!locked.count(v)) interior.push_back(v);
  std::sort(interior.begin(), interior.end()); // deterministic order
  std::size_t removed = 0;
  for (bool changed = true; changed;) {
    changed = false;
    for (std::uint32_t v : interior) {
      auto& star = around[v];
      star.erase(std::remove_if(star.begin(), star.end(), [&](std::uint32_t t) { return !alive[t]; }), star.end());
      if (star.empty()) continue;
      std::vector<std::uint32_t> ring; // neighbours of v
      for (std::uint32_t t : star)
        for (std::uint32_t w : tris[t])
          if (w != v && std::find(ring.begin(), ring.end(), w) == ring.end()) ring.push_back(w);
      std::sort(ring.begin(), ring.end(), [&](std::uint32_t a, std::uint32_t b) {
        const double da = glm::dot(p[a] - p[v], p[a] - p[v]), db = glm::dot(p[b] - p[v], p[b] - p[v]);
        return da != db ? da < db : a < b;
      });
      for (std::uint32_t u : ring) {
        // Link condition: common neighbours of u and v are exactly the two opposite corners.
        std::size_t shared_tris = 0;
        for (std::uint32_t t : star) shared_tris += (tris[t][0] == u || tris[t][1] == u || tris[t][2] == u);
        if (shared_tris != 2) continue;
        std::vector<std::uint32_t> u_ring;
        for (std::uint32_t t : around[u])
          if (alive[t])
            for (std::uint32_t w : tris[t])
              if (w != u && std::find(u_ring.begin(), u_ring.end(), w) == u_ring.end()) u_ring.push_back(w);
        std::size_t common = 0;
        for (std::uint32_t w : ring) common += w != u && std::find(u_ring.begin(), u_ring.end(), w) != u_ring.end();
        if (common != 2) continue;
        bool ok = true;
        for (std::uint32_t t : star) {
          auto moved = tris[t];
          if (moved[0] == u || moved[1] == u || moved[2] == u) continue; // deleted by the collapse
          for (auto& w : moved) if (w == v) w = u;
          const glm::dvec3 before = normal_of(tris[t]), after = normal_of(moved);
          const double la = glm::length(after), lb = glm::length(before);
          if (!(la > 1e-12 * lb) || !(glm::dot(after, n) > 0.0) || !(glm::dot(after, before) > 0.5 * la * lb)) {
            ok = false;
            break;
          }
        }
        if (!ok) continue;
        for (std::uint32_t t : star) {
          auto& tri = tris[t];
          if (tri[0] == u || tri[1] == u || tri[2] == u) {
            alive[t] = 0;
            continue;
          }
          for (auto& w : tri) if (w == v) w = u;
          around[u].push_back(t);
        }
        star.clear();
        ++removed;
        changed = true;
        break;
      }
    }
  }
  if (removed == 0) return exact;
  fragment_mask out;
  out.kind = mask_kind::simplified;
  for (std::uint32_t t = 0; t < tris.size(); ++t)
    if (alive[t]) out.triangles.push_back(tris[t]);
  return out;
}

} // namespace

mask_set flatten_fragments(const triangle_mesh& mesh, const fragmentation& fragments, const mask_options& options) {
  const std::size_t count = fragments.count();
  std::vector<std::uint32_t> offsets(count + 1, 0), faces(fragments.fragment_of_face.size());
  for (std::uint32_t k : fragments.fragment_of_face) ++offsets[k + 1];
  for (std::size_t k = 0; k < count; ++k) offsets[k + 1] += offsets[k];
  std::vector<std::uint32_t> cursor(offsets.begin(), offsets.end() - 1);
  for (std::uint32_t f = 0; f < fragments.fragment_of_face.size(); ++f) faces[cursor[fragments.fragment_of_face[f]]++] = f;
  const double diagonal = bounding_diagonal(mesh);
  mask_set out;
  out.masks.resize(count);
  for (std::size_t k = 0; k < count; ++k) {
    out.masks[k] = flatten_fragment(mesh, std::span(faces).subspan(offsets[k], offsets[k + 1] - offsets[k]), options,
                                    diagonal);
    ++out.kinds[static_cast<std::size_t>(out.masks[k].kind)];
    out.fragment_triangles += offsets[k + 1] - offsets[k];
    out.mask_triangles += out.masks[k].triangles.size();
  }
  return out;
}

mask_error measure_mask_error(const triangle_mesh& mesh, const fragmentation& fragments, const mask_set& masks) {
  std::vector<std::vector<std::array<std::uint32_t, 3>>> faces_of(fragments.count());
  for (std::uint32_t f = 0; f < fragments.fragment_of_face.size(); ++f)
    if (!masks.masks[fragments.fragment_of_face[f]].is_exact()) faces_of[fragments.fragment_of_face[f]].push_back(mesh.faces[f]);
  const double diagonal = bounding_diagonal(mesh);
  mask_error e;
  double sum = 0.0;
  const auto sample = [&](const std::array<std::uint32_t, 3>& t, std::span<const std::array<std::uint32_t, 3>> other) {
    const glm::dvec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    for (const glm::dvec3& p : {a, b, c, 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a), (a + b + c) / 3.0}) {
      const double d = distance_to(p, mesh, other) / diagonal;
      e.max = std::max(e.max, d);
      sum += d;
      ++e.samples;
    }
  };
  for (std::size_t k = 0; k < fragments.count(); ++k) {
    const auto& mask = masks.masks[k];
    if (mask.is_exact()) {
      e.samples += 7 * fragments.fragment_size[k]; // exact: every sample at distance 0
      continue;
    }
    for (const auto& t : faces_of[k]) sample(t, mask.triangles);
    for (const auto& t : mask.triangles) sample(t, faces_of[k]);
  }
  e.mean = e.samples ? sum / static_cast<double>(e.samples) : 0.0;
  return e;
}

} // namespace ecove::geometry
