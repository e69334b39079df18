#include "geometry/partition_mesh.hpp"

#include <algorithm>
#include <chrono>

#include "geometry/face_normals.hpp"
#include "geometry/merge_fragments.hpp"
#include "geometry/parallel_for.hpp"

namespace ecove::geometry {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

} // namespace

mesh_partition partition_mesh(const triangle_mesh& mesh, const partition_options& options) {
  using clock = std::chrono::steady_clock;
  mesh_partition out;
  out.schema = options.schema;

  auto t0 = clock::now();
  const code_book book(options.schema, options.rule);
  const normal_classifier classifier(book);
  out.timings_ms.code_book = ms_since(t0);
  out.code_book_size = book.size();
  out.classifier_mean_candidates = classifier.mean_candidates();
  out.classifier_bytes = classifier.memory_bytes();

  // Incidence is needed by both steps; its cost is grouping's (classification uses it only
  // for degenerate faces).
  t0 = clock::now();
  const vertex_faces incidence(mesh);
  const double incidence_ms = ms_since(t0);

  t0 = clock::now();
  progress_fn progress;
  if (options.progress) progress = [&](double f) { options.progress("classify", f); };
  out.codes = classify_faces(mesh, incidence, classifier, progress, options.threads);
  out.timings_ms.classify = ms_since(t0);

  t0 = clock::now();
  if (options.progress) options.progress("group", 0.0);
  out.fragments = group_polygons(mesh, incidence, out.codes.codes, options.connectivity, options.threads);
  out.timings_ms.group = incidence_ms + ms_since(t0);
  if (options.progress) options.progress("group", 1.0);

  out.density = code_densities(out.codes.codes, book.size());
  out.summary = out.before_weeding = summarize_fragments(out.fragments);

  if (options.weeding || options.distortion || options.merge_to > 0) {
    t0 = clock::now();
    if (options.progress && options.weeding) options.progress("weed", 0.0);
    // Weeding alone needs only its orphans' normals (it makes them as classified); merging and
    // the distortion need every face's: 24 bytes a face (335 MB at dragon x16) only then.
    const bool all_normals = options.distortion || options.merge_to > 0;
    std::vector<glm::dvec3> normals(all_normals ? mesh.faces.size() : 0);
    std::vector<double> areas(mesh.faces.size());
    constexpr std::size_t block = 1u << 16;
    parallel_for((mesh.faces.size() + block - 1) / block, options.threads, [&](std::size_t b) {
      for (std::size_t f = b * block, end = std::min(mesh.faces.size(), f + block); f < end; ++f) {
        const auto& t = mesh.faces[f];
        const auto &a = mesh.vertices[t[0]], &c1 = mesh.vertices[t[1]], &c2 = mesh.vertices[t[2]];
        if (all_normals) normals[f] = quantize_normal(triangle_normal(a, c1, c2)); // as classified
        areas[f] = triangle_area(a, c1, c2);
      }
    });
    const double normals_ms = ms_since(t0); // charged to the first step that needs them
    if (options.weeding) {
      weeding_result w = weed_orphans(mesh, incidence, out.codes.codes, out.fragments, normals, areas, book.vectors(),
                                      *options.weeding);
      out.fragments = std::move(w.fragments);
      out.codes.codes = std::move(w.codes);
      out.weeded = w.weeded;
      out.stranded = w.stranded;
      out.summary = summarize_fragments(out.fragments);
      out.timings_ms.weed = ms_since(t0);
      if (options.progress) options.progress("weed", 1.0);
    }
    if (options.merge_to > 0) {
      t0 = clock::now();
      out.fragments = merge_fragments(mesh, incidence, out.fragments, normals, areas, options.merge_to);
      std::vector<glm::dvec3> mean(out.fragments.count(), glm::dvec3(0.0));
      for (std::size_t f = 0; f < mesh.faces.size(); ++f) mean[out.fragments.fragment_of_face[f]] += areas[f] * normals[f];
      std::vector<std::uint32_t> code(mean.size());
      classifier.classify(mean, code); // scale does not matter; a zero sum gets code 0
      for (std::size_t f = 0; f < mesh.faces.size(); ++f) out.codes.codes[f] = code[out.fragments.fragment_of_face[f]];
      out.summary = summarize_fragments(out.fragments);
      out.timings_ms.merge = ms_since(t0) + (options.weeding ? 0.0 : normals_ms);
    }
    if (options.distortion) out.l21_distortion = l21_distortion(out.fragments, normals, areas);
  }
  return out;
}

} // namespace ecove::geometry
