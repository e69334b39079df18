#pragma once
/// Owner-set proxies (issue 26): each owner set's surface simplified once, with every border
/// between sets (and the mesh's own boundary) locked. An agent's complement mask is then the
/// union of the other sets' proxies: exact along its own border, because each edge of that
/// border is a locked border edge of the neighbouring set's proxy, and built from work that
/// adds up to O(n) over the whole ring instead of (P - 1) n. A union of proxies is a proxy of
/// the union, so a takeover (two sets become one) reuses them and simplifies nothing.

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/complement_mask.hpp"
#include "geometry/parallel_for.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// The frame the simplifier sees every set in: positions relative to the whole mesh's box centre
/// in units of its longest side, so a set's proxy does not depend on where the model lies or on
/// which other sets there are. Computed once per mesh.
struct proxy_frame {
  glm::dvec3 centre{0.0};
  double extent = 1.0; ///< > 0 (1 for a mesh of one point)
};
proxy_frame frame_of(const triangle_mesh& mesh);

struct set_proxy {
  /// Into the mesh's own vertices: a kept position is the mesh's double, bit for bit.
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::size_t source_triangles = 0; ///< the set's faces
  /// meshopt's error reached, a fraction of the whole mesh's extent (0: kept exact); for a set
  /// simplified in two stages, the sum of both (each within its share of the bound).
  double error = 0.0;
  bool simplified = false;          ///< false: kept as it is (within its target, or nothing could go)
};

/// The proxy of one owner set (`faces`: face indices, any order, no repeats): its faces
/// simplified by meshoptimizer to ceil(fraction x faces) triangles or o.error, whichever comes
/// first, with its border locked. A set of more than 2 x o.piece_triangles goes in two stages:
/// pieces of nearby triangles, each with its own border locked too, to 2 x fraction within
/// o.error / 2, then the whole set to its target within what is left of o.error. o.budget is ignored (the caller turns it into `fraction`);
/// o.with must be meshopt (the OpenMesh decimater is kept for the whole-complement comparison).
/// Deterministic: the same set gives the same proxy on any thread, in any process.
set_proxy build_set_proxy(const triangle_mesh& mesh, const proxy_frame& frame, std::span<const std::uint32_t> faces,
                          double fraction, const complement_options& o);

/// The fraction of its faces a set's proxy keeps so that an agent's complement (the other P - 1
/// sets' proxies) holds about budget x its own faces, as one whole-complement mask did.
double proxy_fraction(double budget, std::uint32_t peers);

/// Every set's proxy, the sets (or, for large sets, their pieces) spread over `threads` worker
/// threads (0: the machine's cores). `progress(share)` (may be empty) is called from a worker,
/// one call at a time, after each set or piece: the share of the work done (its triangles; a
/// set's second stage counts a tenth of them), 1 last. The same proxies on any number of threads.
std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, std::span<const std::span<const std::uint32_t>> sets,
                                         double fraction, const complement_options& o, unsigned threads = 0,
                                         const std::function<void(double)>& progress = {});
std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, const std::vector<std::vector<std::uint32_t>>& sets,
                                         double fraction, const complement_options& o, unsigned threads = 0,
                                         const std::function<void(double)>& progress = {});

/// The complement mask of an agent from the proxies of every set it does not own (`others`):
/// their triangles, vertices compacted in first-use order. `simplified` is true when any was.
/// The same, in a frame already computed (frame_of(mesh)).
std::vector<set_proxy> build_set_proxies(const triangle_mesh& mesh, const proxy_frame& frame,
                                         std::span<const std::span<const std::uint32_t>> sets, double fraction,
                                         const complement_options& o, unsigned threads,
                                         const std::function<void(double)>& progress);

complement_mask complement_from_proxies(const triangle_mesh& mesh, std::span<const set_proxy* const> others);

} // namespace ecove::geometry
