#include "geometry/weed_orphans.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "geometry/classify_faces.hpp"
#include "geometry/classify_normal.hpp"
#include "geometry/face_normals.hpp"

namespace ecove::geometry {
namespace {

constexpr std::uint32_t none = ~0u;

// Calls visit(g) for every face g != f adjacent to f under `rule` (g may repeat).
template <class Visit>
void for_each_neighbour(const triangle_mesh& mesh, const vertex_faces& incidence, std::uint32_t f, adjacency rule,
                        Visit&& visit) {
  const auto& t = mesh.faces[f];
  for (int e = 0; e < 3; ++e) {
    if (rule == adjacency::vertex) {
      for (std::uint32_t g : incidence[t[e]])
        if (g != f) visit(g);
      continue;
    }
    const auto a = incidence[t[e]], b = incidence[t[(e + 1) % 3]];
    std::size_t i = 0, j = 0;
    while (i < a.size() && j < b.size()) {
      if (a[i] < b[j]) ++i;
      else if (b[j] < a[i]) ++j;
      else {
        if (a[i] != f) visit(a[i]);
        ++i;
        ++j;
      }
    }
  }
}

} // namespace

std::vector<double> fragment_popularity(const fragmentation& f, std::span<const double> areas,
                                        double strength_weight, double influence_weight) {
  std::vector<double> area(f.count(), 0.0);
  double total = 0.0;
  for (std::size_t face = 0; face < f.fragment_of_face.size(); ++face) {
    area[f.fragment_of_face[face]] += areas[face];
    total += areas[face];
  }
  const double faces = static_cast<double>(f.fragment_of_face.size());
  std::vector<double> p(f.count());
  for (std::size_t k = 0; k < f.count(); ++k)
    p[k] = strength_weight * f.fragment_size[k] / faces + influence_weight * (total > 0.0 ? area[k] / total : 0.0);
  return p;
}

weeding_result weed_orphans(const triangle_mesh& mesh, const vertex_faces& incidence,
                            std::span<const std::uint32_t> codes, const fragmentation& fragments,
                            std::span<const glm::dvec3> normals, std::span<const double> areas,
                            std::span<const glm::dvec3> code_vectors, const weeding_options& options) {
  const std::size_t n = mesh.faces.size(), count = fragments.count();
  if (codes.size() != n || (normals.size() != n && !normals.empty()) || areas.size() != n ||
      fragments.fragment_of_face.size() != n)
    throw std::invalid_argument("weed_orphans: one code, normal (or none) and area per face expected");
  const auto normal_of = [&](std::uint32_t f) {
    if (!normals.empty()) return normals[f];
    const auto& t = mesh.faces[f];
    return quantize_normal(triangle_normal(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]));
  };

  // Which fragments to weed.
  std::vector<char> weed(count, 0);
  const auto popularity =
      fragment_popularity(fragments, areas, options.strength_weight, options.influence_weight);
  if (options.target_fragments > 0) {
    std::vector<std::uint32_t> order(count);
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(),
                     [&](std::uint32_t a, std::uint32_t b) { return popularity[a] < popularity[b]; });
    const std::size_t drop = count > options.target_fragments ? count - options.target_fragments : 0;
    for (std::size_t k = 0; k < drop; ++k) weed[order[k]] = 1;
  } else if (options.popularity_threshold > 0.0) {
    for (std::size_t k = 0; k < count; ++k) weed[k] = popularity[k] < options.popularity_threshold;
  } else {
    for (std::size_t k = 0; k < count; ++k) weed[k] = fragments.fragment_size[k] == 1;
  }

  // Faces of weeded fragments start unowned; kept fragments grow into them.
  std::vector<std::uint32_t> owner(n), fragment_code(count, 0);
  for (std::size_t f = 0; f < n; ++f) {
    const std::uint32_t k = fragments.fragment_of_face[f];
    fragment_code[k] = codes[f];
    owner[f] = weed[k] ? none : k;
  }
  // Level-synchronous growth: each level decides from the owners of the level before and
  // applies afterwards, so the result does not depend on the order faces are visited in.
  std::vector<char> queued(n, 0);
  std::vector<std::uint32_t> frontier, next;
  for (std::uint32_t f = 0; f < n; ++f)
    if (owner[f] == none)
      for_each_neighbour(mesh, incidence, f, options.connectivity, [&](std::uint32_t g) {
        if (owner[g] != none && !queued[f]) {
          queued[f] = 1;
          frontier.push_back(f);
        }
      });
  std::vector<std::uint32_t> choice;
  while (!frontier.empty()) {
    choice.assign(frontier.size(), none);
    for (std::size_t i = 0; i < frontier.size(); ++i) {
      const std::uint32_t f = frontier[i];
      double best_dot = -3.0;
      const glm::dvec3 normal = normal_of(f);
      const bool degenerate = normal == glm::dvec3(0.0);
      for_each_neighbour(mesh, incidence, f, options.connectivity, [&](std::uint32_t g) {
        const std::uint32_t k = owner[g];
        if (k == none) return;
        const double d = degenerate ? 0.0 : dot3(normal, code_vectors[fragment_code[k]]);
        if (d > best_dot || (d == best_dot && k < choice[i])) {
          best_dot = d;
          choice[i] = k;
        }
      });
    }
    for (std::size_t i = 0; i < frontier.size(); ++i) owner[frontier[i]] = choice[i];
    next.clear();
    for (std::uint32_t f : frontier)
      for_each_neighbour(mesh, incidence, f, options.connectivity, [&](std::uint32_t g) {
        if (owner[g] == none && !queued[g]) {
          queued[g] = 1;
          next.push_back(g);
        }
      });
    frontier.swap(next);
  }
  std::vector<std::uint32_t> pending;
  for (std::uint32_t f = 0; f < n; ++f)
    if (owner[f] == none) pending.push_back(f);
  // Islands with no kept fragment in reach keep their own fragments.
  std::vector<char> stranded(count, 0);
  for (std::uint32_t f : pending) {
    owner[f] = fragments.fragment_of_face[f];
    stranded[owner[f]] = 1;
  }

  weeding_result out;
  for (std::size_t k = 0; k < count; ++k) {
    out.weeded += weed[k] && !stranded[k];
    out.stranded += stranded[k];
  }
  // Renumber by lowest face.
  std::vector<std::uint32_t> renumber(count, none);
  out.fragments.fragment_of_face.resize(n);
  out.codes.resize(n);
  for (std::size_t f = 0; f < n; ++f) {
    std::uint32_t& r = renumber[owner[f]];
    if (r == none) {
      r = static_cast<std::uint32_t>(out.fragments.fragment_size.size());
      out.fragments.fragment_size.push_back(0);
      out.fragment_code.push_back(fragment_code[owner[f]]);
    }
    out.fragments.fragment_of_face[f] = r;
    ++out.fragments.fragment_size[r];
    out.codes[f] = fragment_code[owner[f]];
  }
  return out;
}

double l21_distortion(const fragmentation& f, std::span<const glm::dvec3> normals, std::span<const double> areas) {
  std::vector<glm::dvec3> sum(f.count(), glm::dvec3(0.0));
  double total = 0.0;
  for (std::size_t face = 0; face < normals.size(); ++face) {
    sum[f.fragment_of_face[face]] += areas[face] * normals[face];
    total += areas[face];
  }
  for (auto& s : sum) {
    const double l = std::sqrt(dot3(s, s));
    s = l > 0.0 ? s / l : glm::dvec3(0.0);
  }
  double e = 0.0;
  for (std::size_t face = 0; face < normals.size(); ++face) {
    const glm::dvec3 d = normals[face] - sum[f.fragment_of_face[face]];
    e += areas[face] * dot3(d, d);
  }
  return total > 0.0 ? e / total : 0.0;
}

} // namespace ecove::geometry
