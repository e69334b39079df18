#include "app/partition_command.hpp"

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <iostream>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "app/enum_option.hpp"
#include "app/owner_sets_report.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/mesh_source.hpp"
#include "geometry/partition_file.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/refine_schema.hpp"
#include "geometry/write_colored_ply.hpp"
#include "geometry/write_file_atomically.hpp"

namespace ecove::app {
namespace {

using namespace ecove::geometry;

const char* key_name(int key) {
  static const char* const names[] = {"+X", "-X", "+Y", "-Y", "+Z", "-Z"};
  return names[key];
}

// 1234567 -> "1,234,567"
std::string grouped(std::size_t n) {
  const std::string digits = std::to_string(n);
  std::string out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string fixed(double x, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  return buf;
}

// Meshes beyond this many faces (the dragon has 871,414) show progress on a terminal.
constexpr std::size_t progress_faces = 500'000;

} // namespace

partition_command::partition_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("partition", "Ellipsoidal Mesh Partitioning of one mesh: code-vector densities "
                                            "(thesis Tables 4.2-4.5), fragments, orphans, timings");
  cmd_->add_option("mesh", mesh_, "Mesh file (.ply .obj .off .stl) or gaea-sphere:N (the thesis's test model)")
      ->required();
  cmd_->add_option("--schema,-s", schemas_,
                   "Gaea schema: gaea-N (6N^2 code-vectors), gaea-NX,NY,NZ (2(NxNy+NyNz+NzNx)), or "
                   "auto[:MAX-VECTORS[:THRESHOLD-PERCENT]] to grow a non-uniform one greedily (default auto:256:0), or "
                   "best[:MAX-VECTORS] to try every one within the size; "
                   "repeat for several table columns")
      ->capture_default_str();
  add_enum_option(cmd_, "--adjacency", adjacency_,
                  "edge: faces sharing an edge join a fragment (reproduces the thesis's 5,076 bunny fragments "
                  "closely); vertex: faces sharing a vertex join (the thesis's written definition)");
  add_enum_option(cmd_, "--code-vector", rule_,
                  "Which vector of a projected cube cell is its code-vector; only quad-normal reproduces the "
                  "thesis's tables");
  cmd_->add_option("--json", json_, "Write the statistics as JSON to FILE (- for standard output; the table then goes to standard error)");
  cmd_->add_option("--colored-mesh", colored_mesh_,
                   "Write a binary PLY with one color per fragment (of the first --schema) to FILE");
  add_enum_option(cmd_, "--color-by", color_by_, "Color the --colored-mesh by fragment or by code-vector");
  cmd_->add_flag("--weed", weed_, "Weed orphans (thesis 2.2.3): single-face fragments join a neighbour");
  cmd_->add_option("--weed-to", weed_to_, "Weed the least popular fragments until K are left")->check(CLI::PositiveNumber);
  cmd_->add_option("--merge-to", merge_to_,
                   "After weeding, merge neighbouring fragments by least L2,1 distortion until K are left")
      ->check(CLI::PositiveNumber);
  cmd_->add_option("--weed-below", weed_below_,
                   "Weed every fragment whose popularity (a share, 0 to 1) is below this")
      ->check(CLI::Range(0.0, 1.0));
  cmd_->add_option("--weights", weights_, "Popularity weights w_s,w_i of face share and area share")
      ->expected(2)
      ->delimiter(',')
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd_->add_flag("--distortion", distortion_,
                 "Measure the L2,1 distortion per unit area of the fragments (as CGAL's VSA reports it)");
  cmd_->add_flag("--masks", masks_, "Flatten every fragment into its mask (thesis 2.2.1.3) and measure them");
  cmd_->add_option("--mask-tolerance", mask_tolerance_,
                   "Flatten a fragment only if no vertex is farther than this from its plane, as a fraction of the "
                   "mesh's bounding-box diagonal (0: exact masks; larger: fewer triangles, more error)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd_->add_option("--out", out_,
                   "Write the partition file (fragments, masks, schema, source checksum; of the first --schema) to "
                   "FILE, for the renderer and the data server");
  cmd_->add_option("--owners", owners_,
                   "Group the fragments (of the first --schema) into P owner sets with CAMP (thesis 3.2) and print them")
      ->check(CLI::Range(1u, 4096u));
  cmd_->add_option("--owners-png", owners_png_, "With --owners: render the mesh colored by owner set to FILE.png");
  cmd_->add_option("--mask-mesh", mask_mesh_, "Write the masks (of the first --schema) as a colored PLY to FILE");
  cmd_->add_flag("--progress", progress_, "Show progress even for small meshes or when stderr is not a terminal");
}

int partition_command::run() const {
  using clock = std::chrono::steady_clock;
  try {
    // Parse every schema before the (possibly long) load; "auto..." is resolved after it.
    std::vector<std::optional<gaea_schema>> parsed;
    std::vector<schema_search_options> searches(schemas_.size());
    for (std::size_t i = 0; i < schemas_.size(); ++i) {
      searches[i].rule = rule_;
      if (parse_schema_search(schemas_[i], searches[i])) parsed.emplace_back();
      else parsed.emplace_back(gaea_schema::parse(schemas_[i]));
    }
    const adjacency connectivity = adjacency_;
    const code_vector_rule rule = rule_;
    // Every output's folder must exist before any work or any write: a failed run leaves no
    // output behind (a good --json beside a bad --out used to be written, then exit 1).
    for (const std::string* f : {&json_, &out_, &colored_mesh_, &mask_mesh_, &owners_png_}) {
      if (f->empty() || *f == "-") continue;
      const std::filesystem::path parent = std::filesystem::path(*f).parent_path();
      std::error_code ec;
      if (!parent.empty() && !std::filesystem::is_directory(parent, ec))
        throw std::runtime_error(*f + ": cannot write (no folder " + parent.string() + ")");
      if (std::filesystem::is_directory(*f, ec)) throw std::runtime_error(*f + ": is a directory, expected a file name");
    }

    const bool tty = ::isatty(STDERR_FILENO) != 0;
    if (tty || progress_) std::cerr << "loading " << mesh_ << " ..." << std::flush;
    const auto t0 = clock::now();
    mesh_load_report report;
    const triangle_mesh mesh = load_mesh_source(mesh_, &report);
    const double load_ms = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
    if (tty || progress_) std::cerr << "\r\033[K" << std::flush;
    for (const auto& w : report.warnings) std::cerr << "ecove partition: " << w << "\n";
    if (const std::string w = precision_warning(mesh); !w.empty()) std::cerr << "ecove partition: " << w << "\n";
    const bool show_progress = progress_ || (tty && mesh.faces.size() > progress_faces);

    std::ostringstream search_log;
    std::vector<gaea_schema> schemas;
    for (std::size_t i = 0; i < parsed.size(); ++i) {
      if (parsed[i]) {
        schemas.push_back(*parsed[i]);
        continue;
      }
      std::size_t evaluated = 0;
      const schema_search_result found =
          searches[i].exhaustive ? best_schema(mesh, searches[i], &evaluated) : refine_schema(mesh, searches[i]);
      search_log << "schema search (" << schemas_[i] << "): at most " << searches[i].max_vectors << " code-vectors";
      if (searches[i].exhaustive) search_log << ", every schema tried (" << evaluated << ")\n";
      else search_log << ", threshold " << searches[i].threshold_percent << "%\n";
      for (const auto& step : found.steps) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "  %-14s %6zu code-vectors  highest %6.2f%%  lowest %5.2f%%  densest on %s",
                      step.schema.name().c_str(), step.code_book_size, step.density.highest, step.density.lowest,
                      key_name(step.densest_key));
        search_log << buf;
        if (step.split_axis >= 0) search_log << "  -> +1 along " << "XYZ"[step.split_axis];
        search_log << "\n";
      }
      search_log << "  stopped: " << found.stopped_because << "\n\n";
      schemas.push_back(found.schema);
    }

    std::vector<mesh_partition> runs;
    struct mask_report {
      mask_set masks;
      mask_error error;
      double ms;
    };
    std::vector<mask_report> mask_reports;
    for (const auto& schema : schemas) {
      partition_options options;
      options.schema = schema;
      options.rule = rule;
      options.connectivity = connectivity;
      options.distortion = distortion_;
      options.merge_to = merge_to_;
      if (weed_ || weed_to_ > 0 || weed_below_ > 0.0) {
        weeding_options w;
        w.strength_weight = weights_[0];
        w.influence_weight = weights_[1];
        w.target_fragments = weed_to_;
        w.popularity_threshold = weed_below_;
        w.connectivity = connectivity;
        options.weeding = w;
      }
      if (show_progress)
        options.progress = [&](std::string_view stage, double fraction) {
          std::cerr << "\r" << schema.name() << " " << stage << " " << static_cast<int>(100.0 * fraction) << "%"
                    << (tty ? "\033[K" : "") << std::flush;
        };
      runs.push_back(partition_mesh(mesh, options));
      if (masks_ || !mask_mesh_.empty() || (!out_.empty() && runs.size() == 1)) {
        mask_options mo;
        mo.tolerance = mask_tolerance_;
        const auto m0 = clock::now();
        mask_set masks = flatten_fragments(mesh, runs.back().fragments, mo);
        const double mask_ms = std::chrono::duration<double, std::milli>(clock::now() - m0).count();
        const mask_error err = measure_mask_error(mesh, runs.back().fragments, masks);
        mask_reports.push_back({std::move(masks), err, mask_ms});
      }
      if (show_progress) std::cerr << (tty ? "\r\033[K" : "\n") << std::flush;
    }

    // The thesis's table layout: one column per schema.
    std::ostringstream out;
    out << mesh_ << ": " << grouped(mesh.faces.size()) << " faces, " << grouped(mesh.vertices.size())
        << " vertices (" << report.format << ")";
    if (report.triangulated_polygons) out << ", " << grouped(report.triangulated_polygons) << " polygons triangulated";
    if (report.dropped_polygons) out << ", " << grouped(report.dropped_polygons) << " degenerate polygons dropped";
    if (report.unreferenced_vertices) out << ", " << grouped(report.unreferenced_vertices) << " unreferenced vertices dropped";
    if (report.non_manifold_edges) out << ", " << grouped(report.non_manifold_edges) << " non-manifold edges (faces kept)";
    out << "\ncode-vectors: " << name_of(rule) << "; fragments: " << name_of(connectivity) << " adjacency\n\n";
    const auto row = [&](const std::string& label, auto cell) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%-22s", label.c_str());
      out << buf;
      for (const auto& r : runs) {
        std::snprintf(buf, sizeof buf, "%14s", cell(r).c_str());
        out << buf;
      }
      out << "\n";
    };
    row("", [](const mesh_partition& r) { return r.schema.name(); });
    row("Code-Book Size", [](const mesh_partition& r) { return grouped(r.code_book_size); });
    row("Highest Density (%)", [](const mesh_partition& r) { return fixed(r.density.highest, 2); });
    row("Lowest Density (%)", [](const mesh_partition& r) { return fixed(r.density.lowest, 2); });
    row("Average Density (%)", [](const mesh_partition& r) { return fixed(r.density.average, 2); });
    out << "\n";
    const bool weeded = !runs.empty() && runs.front().timings_ms.weed > 0.0;
    if (weeded) {
      row("fragments (grouped)", [](const mesh_partition& r) { return grouped(r.before_weeding.fragments); });
      row("orphans (grouped)", [](const mesh_partition& r) { return grouped(r.before_weeding.orphans); });
      row("fragments weeded", [](const mesh_partition& r) { return grouped(r.weeded); });
    }
    row("fragments", [](const mesh_partition& r) { return grouped(r.summary.fragments); });
    row("largest fragment", [](const mesh_partition& r) { return grouped(r.summary.largest); });
    row("orphans", [](const mesh_partition& r) { return grouped(r.summary.orphans); });
    row("degenerate faces", [](const mesh_partition& r) { return grouped(r.codes.degenerate); });
    if (distortion_) row("L2,1 distortion / area", [](const mesh_partition& r) { return fixed(r.l21_distortion, 4); });
    if (!mask_reports.empty()) {
      std::size_t i = 0;
      const auto mask_row = [&](const std::string& label, auto cell) {
        i = 0;
        // Masks exist for every schema with --masks, else for the first only (--out).
        row(label, [&](const mesh_partition&) { return i < mask_reports.size() ? cell(mask_reports[i++]) : std::string("-"); });
      };
      out << "\n";
      mask_row("masks flattened", [](const mask_report& m) { return grouped(m.masks.kinds[0]); });
      mask_row("masks simplified", [](const mask_report& m) { return grouped(m.masks.kinds[1]); });
      mask_row("exact: too curved", [](const mask_report& m) { return grouped(m.masks.kinds[2]); });
      mask_row("exact: irreducible", [](const mask_report& m) { return grouped(m.masks.kinds[3]); });
      mask_row("mask triangles", [](const mask_report& m) { return grouped(m.masks.mask_triangles); });
      mask_row("reduction (%)", [](const mask_report& m) {
        return fixed(100.0 * (1.0 - static_cast<double>(m.masks.mask_triangles) / m.masks.fragment_triangles), 1);
      });
      mask_row("mask error max (%)", [](const mask_report& m) { return fixed(100.0 * m.error.max, 3); });
      mask_row("mask error mean (%)", [](const mask_report& m) { return fixed(100.0 * m.error.mean, 4); });
      mask_row("masks (ms)", [](const mask_report& m) { return fixed(m.ms, 1); });
    }
    out << "\n";
    row("load (ms)", [&](const mesh_partition&) { return fixed(load_ms, 1); });
    row("code-book (ms)", [](const mesh_partition& r) { return fixed(r.timings_ms.code_book, 1); });
    row("classify (ms)", [](const mesh_partition& r) { return fixed(r.timings_ms.classify, 1); });
    row("group (ms)", [](const mesh_partition& r) { return fixed(r.timings_ms.group, 1); });
    if (weeded) row("weed (ms)", [](const mesh_partition& r) { return fixed(r.timings_ms.weed, 1); });
    if (merge_to_ > 0) row("merge (ms)", [](const mesh_partition& r) { return fixed(r.timings_ms.merge, 1); });
    out << "\ndegenerate faces (zero area) take the code of an edge-neighbour; orphans are single-face fragments\n";
    if (owners_ > 0) {
      owner_sets_request request;
      request.nodes = owners_;
      request.png = owners_png_;
      report_owner_sets(out, mesh, runs.front().fragments, request);
    } else if (!owners_png_.empty()) {
      throw std::invalid_argument("--owners-png needs --owners P");
    }
    // With --json -, standard output is the JSON alone; the table goes to standard error.
    (json_ == "-" ? std::cerr : std::cout) << search_log.str() << out.str() << std::flush;

    if (!json_.empty()) {
      nlohmann::json all = nlohmann::json::array();
      for (const auto& r : runs) {
        all.push_back({
            {"mesh", mesh_},
            {"faces", mesh.faces.size()},
            {"vertices", mesh.vertices.size()},
            {"schema", r.schema.name()},
            {"code_vector_rule", std::string(name_of(rule))},
            {"adjacency", std::string(name_of(connectivity))},
            {"code_book_size", r.code_book_size},
            {"density_percent", {{"highest", r.density.highest}, {"lowest", r.density.lowest}, {"average", r.density.average}}},
            {"fragments", r.summary.fragments},
            {"largest_fragment", r.summary.largest},
            {"orphans", r.summary.orphans},
            {"fragments_before_weeding", r.before_weeding.fragments},
            {"orphans_before_weeding", r.before_weeding.orphans},
            {"weeded", r.weeded},
            {"weeding_stranded", r.stranded},
            {"l21_distortion", r.l21_distortion < 0 ? nlohmann::json() : nlohmann::json(r.l21_distortion)},
            {"degenerate_faces", r.codes.degenerate},
            {"degenerate_faces_without_neighbour", r.codes.degenerate_unresolved},
            {"input", {{"format", report.format},
                       {"triangulated_polygons", report.triangulated_polygons},
                       {"dropped_polygons", report.dropped_polygons},
                       {"unreferenced_vertices", report.unreferenced_vertices},
                       {"non_manifold_edges", report.non_manifold_edges}}},
            {"timings_ms", {{"load", load_ms},
                            {"code_book", r.timings_ms.code_book},
                            {"classify", r.timings_ms.classify},
                            {"group", r.timings_ms.group},
                            {"weed", r.timings_ms.weed},
                            {"merge", r.timings_ms.merge}}},
        });
      }
      for (std::size_t i = 0; i < mask_reports.size(); ++i) {
        const auto& m = mask_reports[i];
        all[i]["masks"] = {{"tolerance", mask_tolerance_},
                           {"flattened", m.masks.kinds[0]},
                           {"simplified", m.masks.kinds[1]},
                           {"exact_too_curved", m.masks.kinds[2]},
                           {"exact_irreducible", m.masks.kinds[3]},
                           {"fragment_triangles", m.masks.fragment_triangles},
                           {"mask_triangles", m.masks.mask_triangles},
                           {"error_max_of_diagonal", m.error.max},
                           {"error_mean_of_diagonal", m.error.mean},
                           {"ms", m.ms}};
      }
      // The first schema's figures at top level (the documented keys); every schema in "runs".
      nlohmann::json doc = all.front();
      doc["runs"] = all;
      write_file_atomically(json_, doc.dump(2) + "\n");
    }
    if (!out_.empty()) {
      const auto& r = runs.front();
      const partition_data data = make_partition_data(mesh, r.schema, rule, connectivity, r.fragments, r.codes.codes,
                                                      mask_reports.front().masks);
      write_partition_file(out_, data);
      std::cerr << "wrote " << out_ << " (" << r.schema.name() << ", " << grouped(data.fragments.size())
                << " fragments with masks)\n";
    }
    if (!mask_mesh_.empty()) {
      triangle_mesh masks_mesh;
      masks_mesh.vertices = mesh.vertices;
      std::vector<std::uint32_t> labels;
      const auto& ms = mask_reports.front().masks.masks;
      for (std::uint32_t k = 0; k < ms.size(); ++k)
        for (const auto& t : ms[k].triangles) {
          masks_mesh.faces.push_back(t);
          labels.push_back(k);
        }
      write_colored_ply(mask_mesh_, masks_mesh, labels);
      std::cerr << "wrote " << mask_mesh_ << " (" << grouped(masks_mesh.faces.size()) << " mask triangles)\n";
    }
    if (!colored_mesh_.empty()) {
      const auto& r = runs.front();
      write_colored_ply(colored_mesh_, mesh, color_by_ == color_by::code ? r.codes.codes : r.fragments.fragment_of_face);
      std::cerr << "wrote " << colored_mesh_ << " (" << r.schema.name() << ", " << grouped(r.summary.fragments)
                << " fragments, colored by " << name_of(color_by_) << ")\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "ecove partition: error: " << e.what() << "\n";
    return 1;
  }
}

} // namespace ecove::app
