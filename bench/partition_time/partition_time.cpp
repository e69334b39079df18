// How long does EMP take, against the thesis's Table 4.6 and an O(S) brute-force classifier?
// Partition time = face normals + classification + polygon grouping, mesh already in memory
// (load time reported apart), one thread, median of --reps runs, all measured in this run.
//
//   build/bench/partition_time/ecove_bench_partition [--meshes bunny.ply,igea.ply,dragon.ply]
//       [--schemas 1,3,4,5,6,7,8,16,32,64] [--reps 5] [--brute-reps 1] [--json FILE]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "geometry/classify_faces.hpp"
#include "geometry/face_normals.hpp"
#include "geometry/group_polygons.hpp"
#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"

using namespace ecove::geometry;
using clock_type = std::chrono::steady_clock;

namespace {

double ms(clock_type::time_point a, clock_type::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}


// Thesis Table 4.6 (ms), by mesh and Gaea-N.
const std::map<std::string, std::map<int, double>> thesis = {
    {"bunny.ply", {{3, 1087}, {4, 1382}, {5, 1837}, {6, 2319}, {7, 2870}, {8, 3486}}},
    {"dragon.ply", {{3, 13972}, {4, 16528}, {5, 20950}, {6, 26611}, {7, 32943}, {8, 40260}}},
};

struct timing {
  double classify = 0, group = 0, total = 0;
  std::size_t fragments = 0;
};

// One partition: normals, classification (fast or brute force), grouping by edges.
timing partition_once(const triangle_mesh& m, const code_book& book, const normal_classifier* fast,
                      std::vector<std::uint32_t>* codes_out = nullptr) {
  timing t;
  const auto t0 = clock_type::now();
  const vertex_faces incidence(m);
  const auto t1 = clock_type::now();
  std::vector<std::uint32_t> codes;
  if (fast) {
    codes = classify_faces(m, incidence, *fast).codes;
  } else {
    // The thesis's classify: a scan of the whole code-book per face (O(S)).
    codes.resize(m.faces.size());
    std::vector<std::uint32_t> degenerate;
    for (std::uint32_t f = 0; f < m.faces.size(); ++f) {
      const auto& t = m.faces[f];
      const glm::dvec3 n = triangle_normal(m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]);
      if (n == glm::dvec3(0.0)) degenerate.push_back(f);
      else codes[f] = classify_brute_force(quantize_normal(n), book.vectors()); // as classify_faces sees it
    }
    codes = resolve_degenerate_faces(m, incidence, std::move(codes), degenerate).codes;
  }
  const auto t2 = clock_type::now();
  const fragmentation frags = group_polygons(m, incidence, codes, adjacency::edge);
  const auto t3 = clock_type::now();
  t.classify = ms(t1, t2);
  t.group = ms(t0, t1) + ms(t2, t3);
  t.total = t.classify + t.group;
  t.fragments = frags.count();
  if (codes_out) *codes_out = std::move(codes);
  return t;
}


} // namespace

int main(int argc, char** argv) {
  CLI::App app{"EMP partition time: ecove's exact O(1) classifier vs brute force vs the thesis (Table 4.6)"};
  std::string meshes = "bunny.ply,igea.ply,dragon.ply", schemas = "1,3,4,5,6,7,8,16,32,64", json_file;
  int reps = 5, brute_reps = 1;
  std::size_t brute_max = 24'576;
  app.add_option("--meshes", meshes, "Comma-separated mesh files, looked up in the mesh folder")->capture_default_str();
  app.add_option("--schemas", schemas, "Comma-separated uniform Gaea-N")->capture_default_str();
  app.add_option("--reps", reps, "Runs per measurement (median reported)")->capture_default_str();
  app.add_option("--brute-reps", brute_reps, "Runs of the brute-force classifier (0 = skip)")->capture_default_str();
  app.add_option("--brute-max-codes", brute_max, "Skip brute force above this code-book size")->capture_default_str();
  app.add_option("--json", json_file, "Also write the results as JSON");
  CLI11_PARSE(app, argc, argv);

  nlohmann::json results = nlohmann::json::array();
  std::printf("%-11s %9s %8s  %-8s %7s %9s %9s %9s %9s  %11s %10s %10s %9s\n", "mesh", "faces", "load ms", "schema",
              "codes", "classify", "group", "total ms", "grid ms", "brute ms", "thesis ms", "x thesis", "x brute");
  for (const auto& name : ecove::bench::split_list(meshes)) {
    const auto path = find_mesh(name);
    if (!path) {
      std::fprintf(stderr, "%s: not in the mesh folder (set ECOVE_MESH_DIR or run deploy/fetch-meshes.sh)\n", name.c_str());
      return 1;
    }
    const auto l0 = clock_type::now();
    const triangle_mesh mesh = read_mesh(*path);
    const double load_ms = ms(l0, clock_type::now());
    for (const auto& s : ecove::bench::split_list(schemas)) {
      const int n = std::stoi(s);
      const auto b0 = clock_type::now();
      const code_book book(gaea_schema::uniform(n));
      const normal_classifier fast(book);
      const double build_ms = ms(b0, clock_type::now());
      std::vector<double> cl, gr, tot;
      timing last;
      std::vector<std::uint32_t> fast_codes, brute_codes;
      for (int r = 0; r < reps; ++r) {
        last = partition_once(mesh, book, &fast, &fast_codes);
        cl.push_back(last.classify);
        gr.push_back(last.group);
        tot.push_back(last.total);
      }
      std::vector<double> brute;
      if (book.size() <= brute_max)
        for (int r = 0; r < brute_reps; ++r) {
          const timing bt = partition_once(mesh, book, nullptr, &brute_codes);
          if (brute_codes != fast_codes) { // the fast classifier must be exact
            std::fprintf(stderr, "%s gaea-%d: brute force and ecove disagree\n", name.c_str(), n);
            return 2;
          }
          brute.push_back(bt.total);
        }
      const double total = ecove::bench::median(tot);
      const double brute_ms = brute.empty() ? -1.0 : ecove::bench::median(brute);
      double thesis_ms = -1.0;
      if (auto m = thesis.find(name); m != thesis.end())
        if (auto t = m->second.find(n); t != m->second.end()) thesis_ms = t->second;
      char brute_s[32] = "-", thesis_s[32] = "-", xt[32] = "-", xb[32] = "-";
      if (brute_ms >= 0) std::snprintf(brute_s, sizeof brute_s, "%.1f", brute_ms);
      if (brute_ms >= 0) std::snprintf(xb, sizeof xb, "%.1f", brute_ms / total);
      if (thesis_ms >= 0) std::snprintf(thesis_s, sizeof thesis_s, "%.0f", thesis_ms);
      if (thesis_ms >= 0) std::snprintf(xt, sizeof xt, "%.0f", thesis_ms / total);
      std::printf("%-11s %9zu %8.1f  gaea-%-3d %7zu %9.1f %9.1f %9.1f %9.1f  %11s %10s %10s %9s\n", name.c_str(),
                  mesh.faces.size(), load_ms, n, book.size(), ecove::bench::median(cl), ecove::bench::median(gr), total, build_ms, brute_s,
                  thesis_s, xt, xb);
      std::fflush(stdout);
      results.push_back({{"mesh", name}, {"faces", mesh.faces.size()}, {"load_ms", load_ms}, {"schema", n},
                         {"code_book_size", book.size()}, {"classify_ms", ecove::bench::median(cl)}, {"group_ms", ecove::bench::median(gr)},
                         {"total_ms", total}, {"code_book_build_ms", build_ms},
                         {"brute_force_total_ms", brute_ms < 0 ? nlohmann::json() : nlohmann::json(brute_ms)},
                         {"thesis_ms", thesis_ms < 0 ? nlohmann::json() : nlohmann::json(thesis_ms)},
                         {"fragments", last.fragments}, {"reps", reps}});
    }
  }
  if (!json_file.empty() && !ecove::bench::write_json(json_file, results)) return 1;
  return 0;
}
