// Near-planar regions at equal counts: ecove's fragments (EMP grouping, then merging by least
// L2,1 cost down to K) against CGAL's Variational Shape Approximation, whose figures were
// measured on this machine (../shared/notes/ANCHORS.md: CGAL 5.5.1, L2,1 metric, hierarchical
// seeding, 20 iterations, one thread). Time = classify + group + normals + merge, mesh in
// memory, one thread, median of --reps.
//
//   build/bench/vsa_compare/ecove_bench_vsa [--meshes bunny.ply,igea.ply,dragon.ply]
//       [--counts 54,200,1000] [--schemas gaea-2,gaea-3,gaea-8] [--reps 3] [--json FILE]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench_util.hpp"
#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/partition_mesh.hpp"

using namespace ecove::geometry;

namespace {

// ANCHORS.md: seconds and L2,1/area of CGAL VSA, by mesh and K.
const std::map<std::string, std::map<std::size_t, std::pair<double, double>>> vsa = {
    {"bunny.ply", {{54, {0.90, 0.145}}, {200, {1.09, 0.056}}, {1000, {1.47, 0.021}}}},
    {"horse.ply", {{54, {1.56, 0.18}}, {200, {2.10, 0.068}}, {1000, {2.11, 0.022}}}},
    {"igea.ply", {{54, {4.21, 0.092}}, {200, {5.19, 0.046}}, {1000, {6.54, 0.019}}}},
    {"dragon.ply", {{200, {11.1, 0.74}}, {1000, {13.7, 0.195}}}},
};


} // namespace

int main(int argc, char** argv) {
  CLI::App app{"ecove fragments merged to K regions vs CGAL VSA (L2,1 distortion per area, time)"};
  std::string meshes = "bunny.ply,igea.ply,dragon.ply", counts = "54,200,1000", schemas = "gaea-2,gaea-3,gaea-8", json_file;
  int reps = 3;
  app.add_option("--meshes", meshes)->capture_default_str();
  app.add_option("--counts", counts, "Region counts K")->capture_default_str();
  app.add_option("--schemas", schemas, "Starting schemas, comma-separated uniform ones")->capture_default_str();
  app.add_option("--reps", reps)->capture_default_str();
  app.add_option("--json", json_file);
  CLI11_PARSE(app, argc, argv);

  nlohmann::json results = nlohmann::json::array();
  std::printf("%-11s %5s  %-8s %9s %8s %10s  %9s %9s %9s %9s\n", "mesh", "K", "schema", "regions", "ms", "L2,1/area",
              "VSA s", "VSA L21", "x VSA L21", "VSA/ours t");
  for (const auto& name : ecove::bench::split_list(meshes)) {
    const auto path = find_mesh(name);
    if (!path) {
      std::fprintf(stderr, "%s: not in the mesh folder\n", name.c_str());
      return 1;
    }
    const triangle_mesh mesh = read_mesh(*path);
    for (const auto& ks : ecove::bench::split_list(counts)) {
      const std::size_t k = std::stoul(ks);
      for (const auto& s : ecove::bench::split_list(schemas)) {
        partition_options o;
        o.schema = gaea_schema::parse(s);
        o.merge_to = k;
        o.distortion = true;
        std::vector<double> times;
        mesh_partition p;
        for (int r = 0; r < reps; ++r) {
          p = partition_mesh(mesh, o);
          times.push_back(p.timings_ms.classify + p.timings_ms.group + p.timings_ms.merge);
        }
        std::sort(times.begin(), times.end());
        const double t = times[times.size() / 2];
        double vsa_s = -1, vsa_l = -1;
        if (auto m = vsa.find(name); m != vsa.end())
          if (auto e = m->second.find(k); e != m->second.end()) std::tie(vsa_s, vsa_l) = e->second;
        char a[32] = "-", b[32] = "-", c[32] = "-", d[32] = "-";
        if (vsa_s > 0) {
          std::snprintf(a, sizeof a, "%.2f", vsa_s);
          std::snprintf(b, sizeof b, "%.3f", vsa_l);
          std::snprintf(c, sizeof c, "%.2f", p.l21_distortion / vsa_l);
          std::snprintf(d, sizeof d, "%.0f", 1000.0 * vsa_s / t);
        }
        std::printf("%-11s %5zu  %-8s %9zu %8.1f %10.4f  %9s %9s %9s %9s\n", name.c_str(), k, s.c_str(),
                    p.summary.fragments, t, p.l21_distortion, a, b, c, d);
        std::fflush(stdout);
        results.push_back({{"mesh", name}, {"k", k}, {"schema", s}, {"regions", p.summary.fragments}, {"ms", t},
                           {"l21_per_area", p.l21_distortion},
                           {"vsa_seconds", vsa_s > 0 ? nlohmann::json(vsa_s) : nlohmann::json()},
                           {"vsa_l21_per_area", vsa_l > 0 ? nlohmann::json(vsa_l) : nlohmann::json()}});
      }
    }
  }
  if (!json_file.empty() && !ecove::bench::write_json(json_file, results)) return 1;
  return 0;
}
