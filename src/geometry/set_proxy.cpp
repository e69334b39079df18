#include "geometry/set_proxy.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <glm/common.hpp>

#include <meshoptimizer.h>

#include "geometry/release_memory.hpp"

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

/// Snapped coordinates (integers, |q| <= 32769 since positions lie within half the extent of
/// the frame's centre) as one key; never `empty_key` (its top bit is 0).
std::uint64_t snap_key(const std::int64_t q[3]) {
  constexpr std::int64_t offset = 1 << 20;
  return std::uint64_t(q[0] + offset) | std::uint64_t(q[1] + offset) << 21 | std::uint64_t(q[2] + offset) << 42;
}
constexpr std::uint64_t empty_key = UINT64_MAX;

/// The box of positions given 3 floats each; extent(): its longest side (0 for one point).
struct float_box {
  float lo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), std::numeric_limits<float>::max()};
  float hi[3] = {std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest(),
                 std::numeric_limits<float>::lowest()};
  float extent() const { return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}); }
};
float_box box_of(const std::vector<float>& xyz) {
  float_box b;
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    b.lo[i % 3] = std::min(b.lo[i % 3], xyz[i]);
    b.hi[i % 3] = std::max(b.hi[i % 3], xyz[i]);
  }
  return b;
}

/// One owner set in its own vertex numbering: what both stages simplify.
struct set_work {
  std::vector<std::uint32_t> verts;     ///< local id -> mesh vertex, ascending
  std::vector<float> xyz;               ///< 3 per local vertex, in the frame, snapped (below)
  float extent = 0.0f;                  ///< the set's box's longest side, in the frame's units
  std::vector<std::uint32_t> tri;       ///< 3 per triangle, local ids; piece k is [piece_end[k-1], piece_end[k])
  std::vector<std::size_t> piece_end;   ///< in triangles
  std::vector<std::vector<std::uint32_t>> piece_out; ///< stage 1's triangles of each piece, local ids
  std::vector<double> piece_error;      ///< stage 1's error reached per piece, fraction of the whole extent
  std::size_t target = 0;               ///< the proxy's triangles at most
  bool simplify = false;                ///< false: the set is within its target, kept as it is
  bool split() const { return piece_end.size() > 1; }
};

/// Its vertices in mesh order (the same set numbers them the same way whatever order its faces
/// come in), its triangles in the faces' order, or in pieces of nearby triangles when the set is
/// larger than two pieces.
set_work prepare_set(const triangle_mesh& mesh, const proxy_frame& frame, std::span<const std::uint32_t> faces,
                     double fraction, const complement_options& o) {
  set_work w;
  {
    std::vector<std::uint32_t> local(mesh.vertices.size(), 0); // mesh vertex -> 1 + local id (0: unused)
    for (auto f : faces)
      for (auto v : mesh.faces[f]) local[v] = 1;
    for (std::uint32_t v = 0; v < local.size(); ++v)
      if (local[v]) {
        w.verts.push_back(v);
        local[v] = static_cast<std::uint32_t>(w.verts.size());
      }
    w.tri.resize(faces.size() * 3);
    for (std::size_t t = 0; t < faces.size(); ++t)
      for (int k = 0; k < 3; ++k) w.tri[3 * t + k] = local[mesh.faces[faces[t]][k]] - 1;
  }
  w.target = static_cast<std::size_t>(std::ceil(fraction * double(faces.size())));
  w.simplify = faces.size() > w.target;
  if (!w.simplify) return w;

  // Snapped to 2^-16 of the whole mesh's extent: the collapse order depends on ties, and the
  // snap keeps a model moved far from the origin collapsing as at the origin (see
  // build_complement_mask). A vertex whose snapped position another vertex of the set took
  // first (mesh order) keeps its unsnapped one: meshoptimizer takes equal positions for one
  // vertex and would lock it as a seam. The first owner of each snapped position is found in
  // an open-addressing table of packed integer keys.
  const double grid = 65536.0;
  const std::size_t nv = w.verts.size();
  w.xyz.resize(nv * 3);
  int bits = 1;
  while ((std::size_t{1} << bits) < 2 * nv) ++bits;
  const std::size_t mask = (std::size_t{1} << bits) - 1;
  std::vector<std::uint64_t> keys(mask + 1, empty_key);
  std::vector<std::uint32_t> owner(mask + 1);
  for (std::uint32_t v = 0; v < nv; ++v) {
    double u[3];
    std::int64_t q[3];
    for (int k = 0; k < 3; ++k) {
      u[k] = (mesh.vertices[w.verts[v]][k] - frame.centre[k]) / frame.extent;
      q[k] = static_cast<std::int64_t>(std::round(u[k] * grid)); // +-0 alike
    }
    const std::uint64_t key = snap_key(q);
    std::size_t slot = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
    while (keys[slot] != empty_key && keys[slot] != key) slot = (slot + 1) & mask;
    const bool taken = keys[slot] == key && mesh.vertices[w.verts[v]] != mesh.vertices[w.verts[owner[slot]]];
    if (keys[slot] == empty_key) {
      keys[slot] = key;
      owner[slot] = v;
    }
    for (int k = 0; k < 3; ++k)
      w.xyz[3 * v + k] = taken ? static_cast<float>(u[k]) : static_cast<float>(double(q[k]) / grid);
  }
  release(keys);
  release(owner);
  const float_box box = box_of(w.xyz);
  const float* lo = box.lo;
  const float* hi = box.hi;
  w.extent = box.extent();
  if (!(w.extent > 0.0f)) {
    w.simplify = false; // a set of one point: nothing meshoptimizer can measure
    return w;
  }

  const std::size_t n = faces.size();
  if (n <= 2 * o.piece_triangles) {
    w.piece_end = {n};
    return w;
  }
  // Pieces: triangles in Morton order of their centroids (10 bits an axis over the set's box,
  // ties by triangle number), cut into runs of equal size. Three stable counting sorts.
  std::vector<std::uint64_t> order(n), spare(n);
  const auto spread = [](std::uint64_t x) { // 10 bits to every third bit
    x &= 0x3ff;
    x = (x | x << 16) & 0x30000ff;
    x = (x | x << 8) & 0x300f00f;
    x = (x | x << 4) & 0x30c30c3;
    x = (x | x << 2) & 0x9249249;
    return x;
  };
  for (std::size_t t = 0; t < n; ++t) {
    std::uint64_t code = 0;
    for (int k = 0; k < 3; ++k) {
      const float c = (w.xyz[3 * w.tri[3 * t] + k] + w.xyz[3 * w.tri[3 * t + 1] + k] + w.xyz[3 * w.tri[3 * t + 2] + k]) / 3.0f;
      const float span = hi[k] - lo[k];
      const double cell = span > 0.0f ? std::clamp(double(c - lo[k]) / double(span), 0.0, 1.0) * 1023.0 : 0.0;
      code |= spread(static_cast<std::uint64_t>(cell + 0.5)) << k;
    }
    order[t] = code << 32 | t;
  }
  for (int pass = 0; pass < 3; ++pass) {
    const int shift = 32 + 10 * pass;
    std::vector<std::size_t> start(1025, 0);
    for (auto x : order) ++start[((x >> shift) & 0x3ff) + 1];
    for (std::size_t b = 0; b < 1024; ++b) start[b + 1] += start[b];
    for (auto x : order) spare[start[(x >> shift) & 0x3ff]++] = x;
    order.swap(spare);
  }
  release(spare);
  std::vector<std::uint32_t> sorted(w.tri.size());
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t t = order[i] & 0xffffffffu;
    for (int k = 0; k < 3; ++k) sorted[3 * i + k] = w.tri[3 * t + k];
  }
  w.tri.swap(sorted);
  const std::size_t pieces = (n + o.piece_triangles - 1) / o.piece_triangles;
  for (std::size_t k = 1; k <= pieces; ++k) w.piece_end.push_back(k * n / pieces);
  w.piece_out.resize(pieces);
  w.piece_error.assign(pieces, 0.0);
  return w;
}

/// Vertex tables (set-local id -> piece-local id, all `none` between uses) for the pieces in
/// flight: one per worker at most, reused.
class table_pool {
public:
  static constexpr std::uint32_t none = UINT32_MAX;
  explicit table_pool(std::size_t size) : size_(size) {}
  std::vector<std::uint32_t> take() {
    std::lock_guard<std::mutex> lock(m_);
    if (free_.empty()) return std::vector<std::uint32_t>(size_, none);
    auto t = std::move(free_.back());
    free_.pop_back();
    return t;
  }
  void give(std::vector<std::uint32_t> t) {
    std::lock_guard<std::mutex> lock(m_);
    free_.push_back(std::move(t));
  }

private:
  std::mutex m_;
  std::size_t size_;
  std::vector<std::vector<std::uint32_t>> free_;
};

/// meshoptimizer with the border locked: `in` (3 per triangle, ids into `xyz`) to at most
/// `target` triangles or `error` (a fraction of the whole extent; `extent` is that of the
/// positions in `xyz`, which meshoptimizer measures its error against), whichever comes first.
std::vector<std::uint32_t> simplify_locked(const std::vector<std::uint32_t>& in, const float* xyz, std::size_t vertices,
                                           float extent, std::size_t target, double error, double& reached) {
  std::vector<std::uint32_t> out(in.size());
  float r = 0.0f;
  const std::size_t n = meshopt_simplify(out.data(), in.data(), in.size(), xyz, vertices, 3 * sizeof(float), 3 * target,
                                         static_cast<float>(error / extent), meshopt_SimplifyLockBorder, &r);
  out.resize(n);
  reached = double(r) * extent;
  return out;
}

/// Stage 1 on piece k of a split set: its triangles in their own numbering, simplified to
/// 2 x the proxy's fraction (stage 2 chooses the last collapses over the whole set) within half
/// the error bound, the piece's border locked.
void simplify_piece(set_work& w, std::size_t k, double fraction, const complement_options& o, table_pool& pool) {
  const std::size_t first = k == 0 ? 0 : w.piece_end[k - 1], last = w.piece_end[k];
  std::vector<std::uint32_t> table = pool.take(), back, in;
  in.reserve(3 * (last - first));
  for (std::size_t c = 3 * first; c < 3 * last; ++c) {
    std::uint32_t& l = table[w.tri[c]];
    if (l == table_pool::none) {
      l = static_cast<std::uint32_t>(back.size());
      back.push_back(w.tri[c]);
    }
    in.push_back(l);
  }
  for (auto v : back) table[v] = table_pool::none;
  pool.give(std::move(table));
  std::vector<float> xyz(back.size() * 3);
  for (std::size_t v = 0; v < back.size(); ++v)
    for (int a = 0; a < 3; ++a) xyz[3 * v + a] = w.xyz[3 * back[v] + a];
  const float extent = box_of(xyz).extent();
  const std::size_t triangles = last - first;
  const auto target = static_cast<std::size_t>(std::ceil(std::min(1.0, 2.0 * fraction) * double(triangles)));
  std::vector<std::uint32_t> out;
  double reached = 0.0;
  if (extent > 0.0f && triangles > target) out = simplify_locked(in, xyz.data(), back.size(), extent, target, o.error / 2, reached);
  else out = std::move(in);
  for (auto& v : out) v = back[v];
  w.piece_out[k] = std::move(out);
  w.piece_error[k] = reached;
}

/// The proxy from a prepared set: one pass over the whole set, or stage 2 over its pieces'
/// results (the error bound what stage 1 left of it; the error reported the sum of both, a bound
/// on the distance to the set's own surface). A set nothing could go from is kept as it is, in
/// its faces' order.
set_proxy finish_set(const triangle_mesh& mesh, set_work& w, std::span<const std::uint32_t> faces, const complement_options& o) {
  set_proxy p;
  p.source_triangles = faces.size();
  std::vector<std::uint32_t> out;
  if (w.simplify && !w.split()) {
    out = simplify_locked(w.tri, w.xyz.data(), w.verts.size(), w.extent, w.target, o.error, p.error);
  } else if (w.simplify) {
    std::size_t size = 0;
    double stage1 = 0.0;
    for (std::size_t k = 0; k < w.piece_out.size(); ++k) {
      size += w.piece_out[k].size();
      stage1 = std::max(stage1, w.piece_error[k]);
    }
    // Stage 2 sees only the vertices the pieces kept (a tenth of the set's or so), renumbered in
    // ascending order: meshoptimizer allocates its tables for every vertex it is given, and two
    // sets' stage 2 over all their vertices took 1.2 GB at dragon x64.
    release(w.tri);
    constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();
    std::vector<std::uint32_t> local(w.verts.size(), none), back;
    for (const auto& piece : w.piece_out)
      for (auto v : piece) local[v] = 0;
    for (std::uint32_t v = 0; v < local.size(); ++v)
      if (local[v] == 0) {
        local[v] = static_cast<std::uint32_t>(back.size());
        back.push_back(v);
      }
    std::vector<std::uint32_t> in;
    in.reserve(size);
    for (auto& piece : w.piece_out) {
      for (auto v : piece) in.push_back(local[v]);
      release(piece);
    }
    release(local);
    std::vector<float> xyz(back.size() * 3);
    for (std::size_t v = 0; v < back.size(); ++v)
      for (int a = 0; a < 3; ++a) xyz[3 * v + a] = w.xyz[3 * back[v] + a];
    release(w.xyz);
    double stage2 = 0.0;
    const float extent = box_of(xyz).extent();
    out = extent > 0.0f ? simplify_locked(in, xyz.data(), back.size(), extent, w.target, std::max(0.0, o.error - stage1), stage2)
                        : std::move(in); // what the pieces kept is one point: nothing to measure
    for (auto& v : out) v = back[v];
    p.error = stage1 + stage2;
  }
  p.simplified = w.simplify && out.size() / 3 < faces.size();
  if (!p.simplified) {
    p.error = 0.0;
    p.triangles.reserve(faces.size());
    for (auto f : faces) p.triangles.push_back(mesh.faces[f]);
    return p;
  }
  p.triangles.resize(out.size() / 3);
  for (std::size_t t = 0; t < p.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) p.triangles[t][k] = w.verts[out[3 * t + k]];
  return p;
}

} // namespace

set_proxy build_set_proxy(const triangle_mesh& mesh, const proxy_frame& frame, std::span<const std::uint32_t> faces,
                          double fraction, const complement_options& o) {
  const std::span<const std::uint32_t> one[1] = {faces};
  return build_set_proxies(mesh, frame, one, fraction, o, 1, {}).front();
}

std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, const std::vector<std::vector<std::uint32_t>>& sets,
                                         double fraction, const complement_options& o, unsigned threads,
                                         const std::function<void(double)>& progress) {
  const std::vector<std::span<const std::uint32_t>> views(sets.begin(), sets.end());
  return build_set_proxies(mesh, views, fraction, o, threads, progress);
}

std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, std::span<const std::span<const std::uint32_t>> sets,
                                         double fraction, const complement_options& o, unsigned threads,
                                         const std::function<void(double)>& progress) {
  check_complement_options(o);
  return build_set_proxies(mesh, frame_of(mesh), sets, fraction, o, threads, progress);
}

std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, const proxy_frame& frame,
                                         std::span<const std::span<const std::uint32_t>> sets, double fraction,
                                         const complement_options& o, unsigned threads,
                                         const std::function<void(double)>& progress) {
  if (o.with != mask_simplifier::meshopt)
    throw std::invalid_argument("mask_simplifier openmesh: owner-set proxies are built with meshopt only");
  if (!(fraction > 0.0)) throw std::invalid_argument("build_set_proxy: the fraction kept must be above 0");
  check_complement_options(o);
  // Largest sets first: with fewer threads than sets the last one to start is a small one.
  std::vector<std::size_t> order(sets.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return sets[a].size() > sets[b].size(); });
  std::vector<set_work> work(sets.size());
  std::vector<set_proxy> out(sets.size());
  double total = 0.0, done = 0.0; // work, in triangles
  for (const auto& set : sets) total += double(set.size()) * (set.size() > 2 * o.piece_triangles ? 1.1 : 1.0);
  std::mutex progress_lock;
  const auto did = [&](double triangles) {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(progress_lock);
    done += triangles;
    progress(total > 0.0 ? std::min(1.0, done / total) : 1.0);
  };
  const auto finish = [&](std::size_t s) {
    out[s] = finish_set(mesh, work[s], sets[s], o);
    const bool split = work[s].split();
    work[s] = {};
    did(double(sets[s].size()) * (split ? 0.1 : 1.0));
  };
  // In waves of as many sets as threads, largest first, so that only one wave's working copies
  // (its sets' vertices, snapped positions and triangles: about 20 bytes a face) are held at
  // once: at dragon x16 four sets' at once were 0.6 GB beside the mesh. In a wave, sets within
  // two pieces are simplified whole, one set a task; the pieces of larger sets are the tasks of
  // stage 1, spread over the threads, each set's stage 2 one task after.
  const std::size_t wave = std::max<std::size_t>(1, threads == 0 ? std::max(1u, std::thread::hardware_concurrency()) : threads);
  for (std::size_t first = 0; first < order.size(); first += wave) {
    const std::span<const std::size_t> these(order.data() + first, std::min(wave, order.size() - first));
    parallel_for(these.size(), threads, [&](std::size_t i) {
      const std::size_t s = these[i];
      work[s] = prepare_set(mesh, frame, sets[s], fraction, o);
      if (!work[s].split()) finish(s);
    });
    std::vector<std::pair<std::size_t, std::size_t>> pieces; // (set, piece)
    std::vector<std::size_t> split;
    std::size_t widest = 0;
    for (std::size_t s : these)
      if (work[s].split()) {
        split.push_back(s);
        widest = std::max(widest, work[s].verts.size());
        for (std::size_t k = 0; k < work[s].piece_end.size(); ++k) pieces.emplace_back(s, k);
      }
    if (pieces.empty()) continue;
    table_pool pool(widest);
    parallel_for(pieces.size(), threads, [&](std::size_t i) {
      set_work& w = work[pieces[i].first];
      const std::size_t k = pieces[i].second;
      simplify_piece(w, k, fraction, o, pool);
      did(double(w.piece_end[k] - (k == 0 ? 0 : w.piece_end[k - 1])));
    });
    parallel_for(split.size(), threads, [&](std::size_t i) { finish(split[i]); });
    release_free_memory(); // this wave's copies, freed in the workers' arenas, before the next
  }
  if (progress) progress(1.0);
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
