#include <catch2/catch.hpp>

#include <zlib.h>

#include "test_meshes.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"
#include "run_ecove.hpp"

using namespace ecove::geometry;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

fs::path fixture(const std::string& name) { return fs::path(ECOVE_TEST_DATA_DIR) / name; }

/// A fresh folder under the system temp folder, removed with its contents.
class scratch_dir {
public:
  scratch_dir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("ecove-mesh-io-test-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~scratch_dir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  scratch_dir(const scratch_dir&) = delete;
  scratch_dir& operator=(const scratch_dir&) = delete;

  fs::path write(const std::string& name, const std::string& bytes) const {
    const fs::path p = path_ / name;
    std::ofstream(p, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    return p;
  }
  const fs::path& path() const { return path_; }

private:
  fs::path path_;
};

std::string read_file_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// what() of the mesh_error that reading `file` throws, or a note saying why there is none.
std::string error_of(const fs::path& file) {
  try {
    read_mesh(file);
  } catch (const mesh_error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("(not a mesh_error: ") + e.what() + ")";
  }
  return "(no exception)";
}

/// Checks that reading `file` fails with a message that names it and the problem.
void check_error(const fs::path& file, const std::string& problem) {
  CHECK_THAT(error_of(file), Contains(file.string()) && Contains(problem));
}

template <class T> void put(std::string& out, T value, bool big_endian = false) {
  char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) std::reverse(b, b + sizeof(T));
  out.append(b, sizeof(T));
}

struct polygon_soup {
  std::vector<std::array<double, 3>> vertices;
  std::vector<std::vector<std::int32_t>> faces;
};

/// Binary PLY with x y z of `type` (float or double) and `list uchar int vertex_indices`.
std::string binary_ply(const polygon_soup& m, bool big_endian = false, const std::string& type = "float") {
  std::string s = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\nelement vertex " + std::to_string(m.vertices.size()) + "\nproperty " + type +
                  " x\nproperty " + type + " y\nproperty " + type + " z\nelement face " +
                  std::to_string(m.faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& v : m.vertices)
    for (double c : v) {
      if (type == "double") put(s, c, big_endian);
      else put(s, static_cast<float>(c), big_endian);
    }
  for (const auto& f : m.faces) {
    put(s, static_cast<std::uint8_t>(f.size()), big_endian);
    for (std::int32_t i : f) put(s, i, big_endian);
  }
  return s;
}

using stl_triangle = std::array<std::array<float, 3>, 3>;

std::string binary_stl(const std::vector<stl_triangle>& tris) {
  std::string s(80, '\0');
  put(s, static_cast<std::uint32_t>(tris.size()));
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) put(s, 0.0f); // normal: unused
    for (const auto& v : t)
      for (float c : v) put(s, c);
    put(s, std::uint16_t{0});
  }
  return s;
}

std::string ascii_stl(const std::vector<stl_triangle>& tris) {
  std::ostringstream s;
  s << "solid test\n";
  for (const auto& t : tris) {
    s << "  facet normal 0 0 1\n    outer loop\n";
    for (const auto& v : t) s << "      vertex " << v[0] << ' ' << v[1] << ' ' << v[2] << '\n';
    s << "    endloop\n  endfacet\n";
  }
  s << "endsolid test\n";
  return s.str();
}

const polygon_soup square = {{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}}};

/// Real models: every test that needs one says so and passes when the mesh folder lacks it.
void check_real_mesh(const std::string& name, const std::string& why, std::size_t faces,
                     std::size_t vertices, mesh_load_report* report_out = nullptr) {
  const auto path = find_mesh(name);
  if (!path) {
    ecove::testing::mesh_missing(name, "this test needs that model because " + why);
    return;
  }
  mesh_load_report report;
  const triangle_mesh m = read_mesh(*path, &report);
  CHECK(m.faces.size() == faces);
  CHECK(m.vertices.size() == vertices);
  std::uint32_t highest = 0;
  for (const auto& f : m.faces) highest = std::max({highest, f[0], f[1], f[2]});
  CHECK(highest + 1 == m.vertices.size()); // every index valid, the last vertex used
  if (report_out) *report_out = report;
}

} // namespace

// ---- real meshes (counts from shared/meshes/MANIFEST.md) -------------------------------------

TEST_CASE("read_mesh: bunny.ply (ascii PLY) gives 69,451 faces on 34,834 used vertices", "[geometry]") {
  mesh_load_report r;
  check_real_mesh("bunny.ply", "it is the ascii PLY with unused vertices the thesis uses", 69451, 34834, &r);
  if (r.format.empty()) return;
  CHECK(r.format == "ply");
  CHECK(r.file_vertices == 35947);
  CHECK(r.unreferenced_vertices == 35947 - 34834);
  CHECK(r.non_manifold_edges == 0);
  CHECK(r.dropped_polygons == 0);
}

TEST_CASE("read_mesh: dragon.ply (binary PLY) gives 871,414 faces", "[geometry]") {
  const auto path = find_mesh("dragon.ply");
  if (!path) {
    ecove::testing::mesh_missing("dragon.ply", "this test needs that model because it is the large binary PLY");
    return;
  }
  mesh_load_report r;
  const auto t0 = std::chrono::steady_clock::now();
  const triangle_mesh m = read_mesh(*path, &r);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  WARN("dragon.ply read in " << ms << " ms");
  CHECK(m.faces.size() == 871414);
  CHECK(r.file_vertices == 437645);
  CHECK(m.vertices.size() + r.unreferenced_vertices == 437645);
  CHECK(r.non_manifold_edges == 0);
}

TEST_CASE("read_mesh: welds STL vertices", "[geometry]") {
  mesh_load_report r;
  check_real_mesh("torus.stl", "it is the binary STL whose vertices need welding", 3072, 1536, &r);
  if (!r.format.empty()) CHECK(r.format == "stl");
  if (!r.format.empty()) CHECK(r.non_manifold_edges == 0);
}

TEST_CASE("read_mesh: cube_quads.off is fan-triangulated into 12 triangles", "[geometry]") {
  mesh_load_report r;
  check_real_mesh("cube_quads.off", "it is the all-quad OFF", 12, 8, &r);
  if (!r.format.empty()) CHECK(r.triangulated_polygons == 6);
}

TEST_CASE("read_mesh: cube_shuffled.off (comments before the OFF keyword) gives 12 faces", "[geometry]") {
  check_real_mesh("cube_shuffled.off", "it is an OFF with comment lines, which OpenMesh alone refuses", 12, 8);
}

TEST_CASE("read_mesh: other real meshes have their manifest face counts", "[geometry]") {
  check_real_mesh("fandisk.obj", "it is the OBJ test model", 12946, 6475);
  check_real_mesh("armadillo.off", "it is the large OFF test model", 52000, 26002);
  check_real_mesh("horse.ply", "it is a second binary PLY", 96966, 48485);
  check_real_mesh("two_triangles.off", "it is the smallest OFF", 2, 4);
}

// ---- small fixtures ---------------------------------------------------------------------------

TEST_CASE("read_mesh: ascii PLY with a quad, extra properties and an unused vertex", "[geometry]") {
  mesh_load_report r;
  const triangle_mesh m = read_mesh(fixture("square_and_triangle.ply"), &r);
  // Vertex 2 (7 7 7) is unused: dropped, later vertices move down by one. Text is parsed
  // into double, so 0.1 arrives as the double nearest 0.1.
  const std::vector<glm::dvec3> want = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.1, -2.5, 1e-3}};
  CHECK(m.vertices == want);
  const std::vector<std::array<std::uint32_t, 3>> faces = {{0, 1, 2}, {0, 2, 3}, {1, 4, 2}};
  CHECK(m.faces == faces);
  CHECK(r.format == "ply");
  CHECK(r.file_vertices == 6);
  CHECK(r.file_polygons == 2);
  CHECK(r.triangulated_polygons == 1);
  CHECK(r.unreferenced_vertices == 1);
  CHECK(r.dropped_polygons == 0);
}

TEST_CASE("read_mesh: ascii and binary PLY of one mesh give identical meshes", "[geometry]") {
  const polygon_soup same = {{{0, 0, 0}, {1, 0, 0}, {7, 7, 7}, {1, 1, 0}, {0, 1, 0}, {0.1, -2.5, 1e-3}},
                             {{0, 1, 3, 4}, {1, 5, 3}}};
  const scratch_dir dir;
  const triangle_mesh ascii = read_mesh(fixture("square_and_triangle.ply"));
  const triangle_mesh little = read_mesh(dir.write("le.ply", binary_ply(same, false, "double")));
  const triangle_mesh big = read_mesh(dir.write("be.ply", binary_ply(same, true, "double")));
  CHECK(little.vertices == ascii.vertices);
  CHECK(little.faces == ascii.faces);
  CHECK(big.vertices == ascii.vertices);
  CHECK(big.faces == ascii.faces);
}

TEST_CASE("read_mesh: binary PLY of triangles only, and triangles then other polygons, as the OFF reader reads them",
          "[geometry]") {
  // The tight binary layout keeps faces as triangles while every one is; a repeated corner drops
  // the triangle either way, and a later quad or a 2-gon moves what came before into polygons.
  const std::vector<std::array<double, 3>> v = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {5, 5, 5}};
  const std::vector<std::vector<std::vector<std::int32_t>>> cases = {
      {{0, 1, 2}, {0, 2, 3}, {1, 1, 2}, {0, 3, 4}},               // triangles only, one degenerate
      {{0, 1, 2}, {2, 2, 3}, {0, 1, 2, 3}, {0, 3, 4}, {1, 2}},    // then a quad and a 2-gon
      {{0, 0, 1}, {1, 2, 2}}};                                     // triangles, all degenerate: no faces
  const scratch_dir dir;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    INFO("case " << c);
    std::string off = "OFF\n" + std::to_string(v.size()) + " " + std::to_string(cases[c].size()) + " 0\n";
    for (const auto& p : v) off += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\n";
    for (const auto& f : cases[c]) {
      off += std::to_string(f.size());
      for (auto i : f) off += " " + std::to_string(i);
      off += "\n";
    }
    const auto ply = dir.write("case" + std::to_string(c) + ".ply", binary_ply({v, cases[c]}, false, "double"));
    const auto off_file = dir.write("case" + std::to_string(c) + ".off", off);
    if (c == 2) {
      CHECK_THROWS_WITH(read_mesh(ply), Catch::Contains("no faces"));
      CHECK_THROWS_WITH(read_mesh(off_file), Catch::Contains("no faces"));
      continue;
    }
    mesh_load_report rp, ro;
    const triangle_mesh a = read_mesh(ply, &rp), b = read_mesh(off_file, &ro);
    CHECK(a.faces == b.faces);
    CHECK(a.vertices == b.vertices);
    CHECK(rp.file_polygons == cases[c].size());
    CHECK(rp.file_polygons == ro.file_polygons);
    CHECK(rp.dropped_polygons == ro.dropped_polygons);
    CHECK(rp.triangulated_polygons == ro.triangulated_polygons);
    CHECK(rp.unreferenced_vertices == ro.unreferenced_vertices);
  }
}

TEST_CASE("read_mesh: OBJ quad and pentagon are fan-triangulated in file order", "[geometry]") {
  mesh_load_report r;
  const triangle_mesh m = read_mesh(fixture("quad_and_pentagon.obj"), &r);
  const std::vector<std::array<std::uint32_t, 3>> want = {{0, 1, 2}, {0, 2, 3}, {3, 2, 4}, {3, 4, 5}, {3, 5, 6}};
  CHECK(m.faces == want);
  CHECK(m.vertices.size() == 7);
  CHECK(m.vertices[5] == glm::dvec3(0.5, 3, 0));
  CHECK(r.format == "obj");
  CHECK(r.file_polygons == 2);
  CHECK(r.triangulated_polygons == 2);
  CHECK(r.non_manifold_edges == 0);
}

TEST_CASE("read_mesh: OBJ polygons with fewer than 3 distinct corners count as dropped", "[geometry]") {
  const scratch_dir dir;
  mesh_load_report r;
  const triangle_mesh m = read_mesh(
      dir.write("skips.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 1 1 2\nf 1 2\nf\nf 3/1/1 1//1 2/1\n"), &r);
  const std::vector<std::array<std::uint32_t, 3>> want = {{0, 1, 2}, {2, 0, 1}};
  CHECK(m.faces == want);
  CHECK(r.file_polygons == 5);
  CHECK(r.dropped_polygons == 3);
}

TEST_CASE("read_mesh: drops unreferenced vertices and renumbers, keeping order", "[geometry]") {
  mesh_load_report r;
  const triangle_mesh m = read_mesh(fixture("unreferenced_vertex.off"), &r);
  const std::vector<glm::dvec3> verts = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  CHECK(m.vertices == verts);
  const std::vector<std::array<std::uint32_t, 3>> faces = {{0, 1, 2}, {0, 2, 3}};
  CHECK(m.faces == faces);
  CHECK(r.format == "off");
  CHECK(r.file_vertices == 5);
  CHECK(r.unreferenced_vertices == 1);
}

TEST_CASE("read_mesh: keeps faces around a non-manifold edge and counts the edge", "[geometry]") {
  // Three triangles on the edge 0-1, which a halfedge mesh (OpenMesh's kernel) would refuse.
  mesh_load_report r;
  const triangle_mesh m = read_mesh(fixture("non_manifold_edge.off"), &r);
  CHECK(m.faces.size() == 3);
  CHECK(r.non_manifold_edges == 1);
  CHECK(r.dropped_polygons == 0);
}

TEST_CASE("read_mesh: drops polygons with fewer than 3 distinct corners", "[geometry]") {
  // 3 0 1 1 -> dropped; 2 0 1 -> dropped; 4 0 1 1 2 and 4 0 1 2 0 -> one triangle each
  // (repeated corners removed first, so not counted as triangulated); 4 0 1 2 3 -> two.
  mesh_load_report r;
  const triangle_mesh m = read_mesh(fixture("degenerate_polygons.off"), &r);
  const std::vector<std::array<std::uint32_t, 3>> want = {{0, 1, 2}, {0, 1, 2}, {0, 1, 2}, {0, 2, 3}};
  CHECK(m.faces == want);
  CHECK(r.file_polygons == 5);
  CHECK(r.dropped_polygons == 2);
  CHECK(r.triangulated_polygons == 1);
  CHECK(r.non_manifold_edges == 3); // 0-1 and 1-2 carry three triangles, 0-2 four
}

TEST_CASE("read_mesh: OFF with comments, counts on the keyword line and face colors", "[geometry]") {
  const triangle_mesh m = read_mesh(fixture("comments_and_colors.off"));
  const std::vector<glm::dvec3> verts = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  CHECK(m.vertices == verts);
  const std::vector<std::array<std::uint32_t, 3>> faces = {{0, 1, 2}, {0, 2, 3}};
  CHECK(m.faces == faces);
}

TEST_CASE("read_mesh: COFF, NOFF and STOFF give their positions", "[geometry]") {
  // Values after x y z (colors, normals, texture coordinates) and after a face's corners
  // (a color) are ignored, however many there are.
  const scratch_dir dir;
  const std::vector<glm::dvec3> verts = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<std::array<std::uint32_t, 3>> faces = {{0, 1, 2}};
  for (const std::string& text :
       {std::string("COFF\n3 1 0\n0 0 0 255 0 0\n1 0 0 0 255 0 255\n0 1 0 1 2 3 4 5 6 7 8\n3 0 1 2 9 9 9 9 9 9 9\n"),
        std::string("NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0\n0 1 0 0 0 1\n3 0 1 2\n"),
        std::string("STOFF\n3 1 0\n0 0 0 0.5 0.5\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n")}) {
    INFO(text);
    const triangle_mesh m = read_mesh(dir.write("variant.off", text));
    CHECK(m.vertices == verts);
    CHECK(m.faces == faces);
  }
}

TEST_CASE("read_mesh: extension is case-insensitive", "[geometry]") {
  const scratch_dir dir;
  const triangle_mesh m = read_mesh(dir.write("SQUARE.PLY", binary_ply(square)));
  CHECK(m.faces.size() == 2);
}

TEST_CASE("read_mesh: welds generated binary and ascii STL exactly", "[geometry]") {
  // Two triangles of a square, each corner written out; -0 and +0 are one point; the third
  // triangle has two equal corners (it counts as dropped).
  const std::vector<stl_triangle> tris = {{{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}},
                                          {{{-0.0f, 0, 0}, {1, 1, 0}, {0, 1, 0}}},
                                          {{{0, 1, 0}, {0, 1, 0}, {1, 1, 0}}}};
  const scratch_dir dir;
  for (const fs::path& file : {dir.write("b.stl", binary_stl(tris)), dir.write("a.stl", ascii_stl(tris))}) {
    INFO(file);
    mesh_load_report r;
    const triangle_mesh m = read_mesh(file, &r);
    CHECK(m.vertices.size() == 4);
    const std::vector<std::array<std::uint32_t, 3>> faces = {{0, 1, 2}, {0, 2, 3}};
    CHECK(m.faces == faces);
    CHECK(r.file_vertices == 4);
    CHECK(r.file_polygons == 3);
    CHECK(r.dropped_polygons == 1);
  }
}

TEST_CASE("read_mesh: concurrent reads give the same meshes", "[geometry]") {
  // read_mesh keeps no state between calls.
  const std::vector<fs::path> files = {fixture("square_and_triangle.ply"), fixture("quad_and_pentagon.obj"),
                                       fixture("comments_and_colors.off"), fixture("out_of_range_index.off")};
  std::vector<std::string> expected;
  for (const auto& f : files) {
    try {
      expected.push_back(std::to_string(read_mesh(f).faces.size()));
    } catch (const mesh_error& e) {
      expected.push_back(e.what());
    }
  }
  std::vector<std::vector<std::string>> got(files.size());
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < files.size(); ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 25; ++i) {
        try {
          got[t].push_back(std::to_string(read_mesh(files[t]).faces.size()));
        } catch (const mesh_error& e) {
          got[t].push_back(e.what());
        }
      }
    });
  for (auto& th : threads) th.join();
  for (std::size_t t = 0; t < files.size(); ++t)
    CHECK(got[t] == std::vector<std::string>(25, expected[t]));
}

// ---- bad input ---------------------------------------------------------------------------------

TEST_CASE("read_mesh: unknown extension", "[geometry]") {
  CHECK_THAT(error_of("points.xyz"),
             Contains("points.xyz: unknown mesh format '.xyz' (expected .ply, .obj, .off or .stl, each maybe gzipped: .ply.gz)"));
  CHECK_THAT(error_of("no_extension"), Contains("no_extension") && Contains("unknown mesh format"));
}

TEST_CASE("read_mesh: missing, directory and unreadable files", "[geometry]") {
  const scratch_dir dir;
  check_error(dir.path() / "missing.ply", "no such file");
  fs::create_directory(dir.path() / "folder.off");
  check_error(dir.path() / "folder.off", "is a directory");
  const fs::path fifo = dir.path() / "pipe.obj"; // would block a reader that opened it
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  check_error(fifo, "not a regular file");

  const fs::path locked = dir.write("locked.ply", binary_ply(square));
  fs::permissions(locked, fs::perms::none);
  if (::geteuid() != 0) {
    check_error(locked, "Permission denied");
  } else {
    // Root reads any file (CI runs as root): the same read, by `ecove partition`, as nobody.
    fs::permissions(dir.path(), fs::perms::owner_all | fs::perms::others_read | fs::perms::others_exec);
    const auto r = ecove::testing::run_shell("setpriv --reuid=65534 --regid=65534 --clear-groups \"" ECOVE_BINARY
                                             "\" partition \"" + locked.string() + "\"");
    INFO(r.output);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.output, Contains(locked.string()) && Contains("Permission denied"));
  }
  fs::permissions(locked, fs::perms::owner_all);
}

TEST_CASE("read_mesh: empty files and garbage bytes give a mesh_error", "[geometry]") {
  const scratch_dir dir;
  std::mt19937 rng(7);
  std::string garbage(4096, '\0');
  for (char& c : garbage) c = static_cast<char>(rng() & 0xFF);
  for (const char* ext : {".ply", ".obj", ".off", ".stl"}) {
    check_error(dir.write(std::string("empty") + ext, ""), "empty file");
    const std::string message = error_of(dir.write(std::string("garbage") + ext, garbage));
    CHECK_THAT(message, Contains("garbage" + std::string(ext)) && !Contains("(no exception)") &&
                            !Contains("(not a mesh_error"));
  }
  check_error(dir.write("garbage2.ply", garbage), "not a PLY file");
  check_error(dir.write("garbage2.off", garbage), "not a text OFF file");
  check_error(dir.write("garbage2.obj", garbage), "not a text OBJ file");
  std::string printable = garbage; // text, but no mesh
  for (char& c : printable) c = static_cast<char>(' ' + static_cast<unsigned char>(c) % 95);
  check_error(dir.write("garbage3.off", printable), "not an OFF file");
  check_error(dir.write("garbage3.obj", printable), "no faces");
}

TEST_CASE("read_mesh: header-only files", "[geometry]") {
  check_error(fixture("header_only.ply"), "truncated: header declares 4 vertices, file holds 0");
  // OpenMesh 9's own OFF reader loops for ever on this one (it reads uninitialised counts).
  check_error(fixture("header_only.off"), "no vertex and face counts");
}

TEST_CASE("read_mesh: truncated PLY, ascii and binary", "[geometry]") {
  // Ascii cut inside the last face (OpenMesh 9 repeated the previous face and succeeded).
  check_error(fixture("truncated_ascii.ply"), "truncated: header declares 2 faces, file holds 1");
  const scratch_dir dir;
  const std::string full = binary_ply(square);
  check_error(dir.write("cut_face.ply", full.substr(0, full.size() - 5)),
              "truncated: header declares 2 faces, file holds 1");
  check_error(dir.write("cut_vertex.ply", full.substr(0, full.size() - 2 * 13 - 1)),
              "truncated: header declares 4 vertices, file holds 3");
  check_error(dir.write("cut_header.ply", full.substr(0, full.find("end_header") + 11)),
              "truncated: header declares 4 vertices, file holds 0");
}

TEST_CASE("read_mesh: truncated OFF", "[geometry]") {
  check_error(fixture("truncated_faces.off"), "truncated: header declares 3 faces, file holds 2");
  check_error(fixture("truncated_vertices.off"), "truncated: header declares 4 vertices, file holds 2");
  const scratch_dir dir;
  check_error(dir.write("mid_face.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2"),
              "truncated: header declares 2 faces, file holds 1");
}

TEST_CASE("read_mesh: binary STL whose size does not match its triangle count", "[geometry]") {
  const scratch_dir dir;
  const std::vector<stl_triangle> tris(3, stl_triangle{{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}});
  const std::string full = binary_stl(tris);
  check_error(dir.write("cut.stl", full.substr(0, full.size() - 20)),
              "truncated: header declares 3 triangles, file holds 2");
  check_error(dir.write("long.stl", full + "extra"), "size mismatch");
  const std::string ascii = ascii_stl(tris);
  check_error(dir.write("cut_ascii.stl", ascii.substr(0, ascii.size() / 2)), "truncated");
}

TEST_CASE("read_mesh: face index out of range", "[geometry]") {
  check_error(fixture("out_of_range_index.off"), "face 1 refers to vertex 99 but the file has 4 vertices");
  check_error(fixture("negative_index.off"), "face 1 refers to vertex -1 but the file has 4 vertices");
  // OBJ counts from 1, and so do its messages.
  check_error(fixture("out_of_range_index.obj"), "face 2 refers to vertex 99 but the file has 3 vertices");
  const scratch_dir dir;
  check_error(dir.write("zero.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 0\n"),
              "face 1 refers to vertex 0 but the file has 3 vertices");
  check_error(dir.write("relative.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -1 -2 -3\nf 1 2 -9\n"),
              "face 2 refers to vertex -5 but the file has 3 vertices");
  const std::string ascii_head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                                 "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                                 "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n";
  check_error(dir.write("big.ply", ascii_head + "3 0 2 99\n"), "face 1 refers to vertex 99 but the file has 4 vertices");
  check_error(dir.write("neg.ply", ascii_head + "3 0 2 -1\n"), "face 1 refers to vertex -1 but the file has 4 vertices");
  polygon_soup bad = square;
  bad.faces[1] = {0, 2, 99};
  check_error(dir.write("big_bin.ply", binary_ply(bad)), "face 1 refers to vertex 99 but the file has 4 vertices");
  bad.faces[1] = {0, -7, 3};
  check_error(dir.write("neg_bin.ply", binary_ply(bad)), "face 1 refers to vertex -7 but the file has 4 vertices");
}

TEST_CASE("read_mesh: NaN and infinite coordinates name the vertex", "[geometry]") {
  check_error(fixture("nan_vertex.off"), "vertex 1 has a NaN coordinate");
  check_error(fixture("inf_vertex.ply"), "vertex 2 has an infinite coordinate");
  check_error(fixture("nan_vertex.obj"), "vertex 4 has a NaN coordinate"); // OBJ counts from 1
  const scratch_dir dir;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  polygon_soup bad = square;
  bad.vertices[3][1] = nan;
  check_error(dir.write("nan_bin.ply", binary_ply(bad)), "vertex 3 has a NaN coordinate");
  bad.vertices[3][1] = -inf;
  check_error(dir.write("inf_bin.ply", binary_ply(bad, true)), "vertex 3 has an infinite coordinate");
  check_error(dir.write("nan.stl", binary_stl({{{{0, 0, 0}, {1, 0, 0}, {1, nan, 0}}}})),
              "vertex 2 (triangle 0) has a NaN coordinate");
  check_error(dir.write("nan_ascii.stl", ascii_stl({{{{0, 0, 0}, {1, 0, 0}, {1, nan, 0}}}})),
              "vertex 2 has a NaN coordinate");
  // Text is read into double: beyond double range is an error naming the vertex; an extent
  // beyond what float rendering holds (1e30) is refused for the whole model.
  check_error(dir.write("huge.off", "OFF\n3 1 0\n0 0 0\n1e309 0 0\n0 1 0\n3 0 1 2\n"),
              "vertex 1 has a coordinate outside double range ('1e309')");
  check_error(dir.write("wide.off", "OFF\n3 1 0\n0 0 0\n1e39 0 0\n0 1 0\n3 0 1 2\n"),
              "the model's extent along x is 1e+39 units, beyond the largest ecove renders (1e30)");
  CHECK(read_mesh(dir.write("tiny.off", "OFF\n3 1 0\n0 0 0\n1e-400 0 0\n0 1e-300 1\n3 0 1 2\n")).vertices[1].x == 0.0);
}

TEST_CASE("read_mesh: no faces", "[geometry]") {
  const scratch_dir dir;
  polygon_soup none = square;
  none.faces.clear();
  check_error(dir.write("no_faces.ply", binary_ply(none)), "no faces");
  check_error(dir.write("all_degenerate.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 0 1\n2 1 2\n"), "no faces");
}

TEST_CASE("read_mesh: PLY layouts OpenMesh 9 misread are read as their headers say", "[geometry]") {
  const scratch_dir dir;
  const std::vector<glm::dvec3> three = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}};
  const std::vector<std::array<std::uint32_t, 3>> one = {{0, 1, 2}};
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                           "property float z\nelement face 1\n";
  const std::string body = "end_header\n0 0 0\n1 0 0\n1 1 0\n";
  for (const fs::path& file :
       {dir.write("flags_first.ply", head + "property uchar flags\nproperty list uchar int vertex_indices\n" + body +
                                        "7 3 0 1 2\n"),
        dir.write("face_first.ply", "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
                                    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                    "end_header\n3 0 1 2\n0 0 0\n1 0 0\n1 1 0\n"),
        dir.write("double_red.ply", head + "property list uchar int vertex_indices\nproperty double red\n" + body +
                                        "3 0 1 2 0.5\n"),
        dir.write("zyx.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float z\nproperty list uchar float uv\n"
                             "property double y\nproperty int x\nelement face 1\nproperty list uint uint vertex_indices\n"
                             "end_header\n0 2 0.5 0.5 0 0\n0 0 0 1\n0 1 0.5 1 1\n3 0 1 2\n")}) {
    INFO(file);
    const triangle_mesh m = read_mesh(file);
    CHECK(m.vertices == three);
    CHECK(m.faces == one);
  }
  std::string int_x = binary_ply(square);
  int_x.replace(int_x.find("float x"), 7, "int x  "); // same size, integer type: 1.0f is 0x3F800000
  CHECK(read_mesh(dir.write("int_x.ply", int_x)).vertices[1].x == 0x3F800000);
  check_error(dir.write("extra_value.ply", head + "property list uchar int vertex_indices\n" + body + "3 0 1 2 5\n"),
              "face 0 has more values than the header declares");
  check_error(dir.write("no_z.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                    "end_header\n0 0\n"),
              "PLY vertex element has no 'z' property");
  check_error(dir.write("big_uchar.ply", head + "property list uchar int vertex_indices\nproperty uchar red\n" + body +
                                          "3 0 1 2 300\n"),
              "face 0: 'red' value '300' does not fit its type, uchar");
  CHECK(read_mesh(dir.write("empty_element.ply", "ply\nformat ascii 1.0\nelement marker 2\nelement vertex 3\nproperty float x\n"
                                                 "property float y\nproperty float z\nelement face 1\n"
                                                 "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n3 0 1 2\n"))
            .faces == one);
  check_error(dir.write("float_corners.ply", head + "property list uchar float vertex_indices\n" + body + "3 0 1 2\n"),
              "PLY face property 'vertex_indices' holds float values, expected integers");
  check_error(dir.write("no_vertex.ply", "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\n"
                                         "end_header\n"),
              "PLY file has no 'vertex' element");
  check_error(dir.write("binary.off", std::string("OFF BINARY\n") + std::string(12, '\0')), "binary OFF is not supported");
  // OBJ corners without a vertex number made OpenMesh 9's reader assert (abort the process).
  check_error(dir.write("no_position.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf /1 2/1 3/1\n"),
              "face 1: bad corner '/1'");
  CHECK(read_mesh(dir.write("comment.obj", "v 0 0 0\nv 1 0 0 # x\nv 1 1 0\nf 1 2 3 # 2\n")).faces == one);
  check_error(dir.write("short_v.obj", "v 0 0 0\nv 1 0 # 0\nv 1 1 0\nf 1 2 3\n"), "vertex 2 has fewer than 3 coordinates");
  check_error(dir.write("overflow.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 99999999999\n"), "bad corner");
  check_error(dir.write("four_d.off", "4OFF\n1 0 0\n0 0 0 1\n"), "unsupported OFF variant");
}

TEST_CASE("read_mesh: PLY headers that make OpenMesh's reader loop for ever", "[geometry]") {
  // Its header loop reads words with >> and never checks failbit.
  const scratch_dir dir;
  std::string bad_version = binary_ply(square);
  const std::size_t at = bad_version.find("1.0");
  REQUIRE(at != std::string::npos);
  bad_version[at] = 'x'; // version "1.0" becomes "x.0"
  check_error(dir.write("version.ply", bad_version), "bad PLY format version 'x.0'");
  std::string huge_count = binary_ply(square);
  huge_count.replace(huge_count.find("vertex 4"), 8, "vertex 99999999999");
  check_error(dir.write("count.ply", huge_count), "bad PLY element count '99999999999'");
  // Ascii: "200-1" leaves "-1" for OpenMesh to read as the next face's corner count, 2^32 - 1.
  const std::string colored = read_file_text(fixture("square_and_triangle.ply"));
  std::string glued = colored;
  glued.replace(glued.find(" 200\n"), 5, " 200-1\n");
  check_error(dir.write("glued.ply", glued), "face 0: 'quality' value '200-1' is not an integer");
  std::string no_end = binary_ply(square);
  no_end.resize(no_end.find("end_header"));
  check_error(dir.write("no_end.ply", no_end), "no end_header");
}

TEST_CASE("read_mesh: binary PLY data starts right after the end_header line, whatever precedes it", "[geometry]") {
  // OpenMesh 9 put the data 12 bytes after the last word before end_header.
  const scratch_dir dir;
  const std::string plain = binary_ply(square);
  for (const std::string& before_end : {std::string("\ncomment last words\n"), std::string("  \n"), std::string("\n\n")}) {
    std::string s = plain;
    const std::size_t at = s.find("vertex_indices") + 14;
    s.replace(at, s.find("end_header") - at, before_end);
    CHECK(read_mesh(dir.write("layout.ply", s)).faces.size() == 2);
  }
  // CRLF throughout the header is fine.
  const std::size_t header_end = plain.find("end_header") + 11;
  std::string crlf;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    if (plain[i] == '\n' && i < header_end) crlf += '\r';
    crlf += plain[i];
  }
  CHECK(read_mesh(dir.write("crlf.ply", crlf)).faces.size() == 2);
}

/// `bytes` as one gzip member (zlib's deflate with a gzip header).
std::string gzipped(const std::string& bytes) {
  z_stream z{};
  REQUIRE(deflateInit2(&z, Z_BEST_SPEED, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) == Z_OK); // 15 + 16: gzip header
  std::string out(deflateBound(&z, static_cast<uLong>(bytes.size())) + 32, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  REQUIRE(deflate(&z, Z_FINISH) == Z_STREAM_END);
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

std::string file_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST_CASE("read_mesh: gzipped meshes read as their plain files do, in every format", "[geometry]") {
  const scratch_dir dir;
  const std::vector<stl_triangle> tris = {{{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}}, {{{1, 1, 0}, {0, 1, 0}, {0, 0, 0}}}};
  std::vector<std::pair<std::string, std::string>> files = {
      {"a.stl", ascii_stl(tris)}, {"b.stl", binary_stl(tris)},
      {"square.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"},
      {"square.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"}};
  files.push_back({"square_and_triangle.ply", file_text(fixture("square_and_triangle.ply"))});
  files.push_back({"le.ply", binary_ply(square)});
  files.push_back({"be.ply", binary_ply(square, true, "double")});
  for (const auto& [name, bytes] : files) {
    INFO(name);
    const triangle_mesh plain = read_mesh(dir.write(name, bytes));
    mesh_load_report report;
    const triangle_mesh packed = read_mesh(dir.write(name + ".gz", gzipped(bytes)), &report);
    CHECK(packed.vertices == plain.vertices);
    CHECK(packed.faces == plain.faces);
    CHECK(report.format == fs::path(name).extension().string().substr(1));
    // Upper-case extensions too.
    CHECK(read_mesh(dir.write("UPPER" + fs::path(name).extension().string() + ".GZ", gzipped(bytes))).faces == plain.faces);
  }
  // Two gzip members one after the other, as `cat a.gz b.gz` makes them: the halves of one file.
  const std::string obj = files[2].second;
  CHECK(read_mesh(dir.write("halves.obj.gz", gzipped(obj.substr(0, 20)) + gzipped(obj.substr(20)))).faces.size() == 2);
  // A real mesh, the bunny, gzipped here.
  if (const auto* bunny = ecove::testing::need_mesh("bunny.ply", "a gzipped real mesh reads as the plain one")) {
    const triangle_mesh m = read_mesh(dir.write("bunny.ply.gz", gzipped(file_text(*find_mesh("bunny.ply")))));
    CHECK(m.faces == bunny->faces);
    CHECK(m.vertices == bunny->vertices);
  }
}

TEST_CASE("read_mesh: a bad gzipped mesh is refused, naming the file and what is wrong", "[geometry]") {
  const scratch_dir dir;
  const std::string obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n";
  const std::string packed = gzipped(obj);
  check_error(dir.write("plain.obj.gz", obj), "plain.obj.gz: not valid gzip data (zlib: incorrect header check)");
  check_error(dir.write("cut.obj.gz", packed.substr(0, packed.size() / 2)), "cut.obj.gz: gzip data cut short");
  check_error(dir.write("empty.obj.gz", ""), "empty.obj.gz: empty file");
  check_error(dir.write("nothing.obj.gz", gzipped("")), "nothing.obj.gz: empty once inflated");
  check_error(dir.write("points.xyz.gz", packed), "points.xyz.gz: unknown mesh format '.xyz' inside .gz");
  check_error(dir.write("bare.gz", packed), "bare.gz: unknown mesh format no file extension inside .gz");
  check_error(dir.write("nul.obj.gz", gzipped("v 0 0 0\n" + std::string(4, '\0'))),
              "nul.obj.gz: not a text OBJ file (a NUL byte at offset 8 once inflated)");
  // The inner format's own errors name the .gz file.
  check_error(dir.write("bad_index.obj.gz", gzipped("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n")), "bad_index.obj.gz: ");
}

TEST_CASE("read_mesh: ascii STL is read by its grammar", "[geometry]") {
  // OpenMesh 9 took the three lines after any line containing "outer" as corners.
  const scratch_dir dir;
  const std::vector<stl_triangle> one = {{{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}}};
  std::string named = ascii_stl(one);
  named.replace(0, 10, "solid outer_shell");
  CHECK(read_mesh(dir.write("named.stl", named)).faces.size() == 1);
  std::string gap = ascii_stl(one);
  gap.insert(gap.find("outer loop\n") + 11, "\n");
  CHECK(read_mesh(dir.write("gap.stl", gap)).faces.size() == 1);
  // A bare "solid", upper-case keywords, two solids in one file, CRLF line ends.
  const std::string two = "solid\r\nFACET NORMAL 0 0 1\r\nOUTER LOOP\r\nVERTEX 0 0 0\r\nVERTEX 1 0 0\r\n"
                          "VERTEX 1 1 0\r\nENDLOOP\r\nENDFACET\r\nENDSOLID\r\n" +
                          ascii_stl({{{{1, 1, 0}, {0, 1, 0}, {0, 0, 0}}}});
  const triangle_mesh m = read_mesh(dir.write("two.stl", two));
  CHECK(m.faces.size() == 2);
  CHECK(m.vertices.size() == 4);
  // A bare "solid" line with each line end: LF (as several CAD and meshing tools write it: it
  // was refused, its spaces read as a binary triangle count), CRLF, CR alone. The 80 bytes of a
  // padded name make the binary size test read text as a count too.
  const std::string padded = ascii_stl({{{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}}, {{{1, 1, 0}, {0, 1, 0}, {0, 0, 0}}}});
  for (const char* end : {"\n", "\r\n", "\r"}) {
    std::string text = padded;
    text.replace(0, text.find('\n'), "solid");
    std::string with_end;
    for (char c : text) with_end += c == '\n' ? std::string(end) : std::string(1, c);
    INFO("line end " << (end[0] == '\r' ? (end[1] ? "CRLF" : "CR") : "LF"));
    const triangle_mesh bare = read_mesh(dir.write("bare.stl", with_end));
    CHECK(bare.faces.size() == 2);
    CHECK(bare.vertices.size() == 4);
    // A solid named by spaces: the first 84 bytes are all text.
    const std::string spaced = "solid" + std::string(90, ' ') + with_end.substr(5);
    CHECK(read_mesh(dir.write("spaced.stl", spaced)).faces.size() == 2);
  }
  // A binary STL whose 80-byte header starts with "solid" is binary (its size says so).
  std::string binary = binary_stl(one);
  binary.replace(0, 6, "solid ");
  CHECK(read_mesh(dir.write("solid_header.stl", binary)).faces.size() == 1);
  // Cut short, it is neither, and the error says why for both.
  check_error(dir.write("solid_header_cut.stl", binary.substr(0, binary.size() - 10)),
              "solid_header_cut.stl: not ascii STL (it holds NUL bytes), and as binary STL truncated: header declares 1 "
              "triangles, file holds 0 (124 bytes, needs 134)");
  // Text after "solid" that is not STL's grammar.
  check_error(dir.write("prose.stl", "solid modelling is fun\nreally it is\n" + std::string(100, 'x')),
              "prose.stl: not ascii STL ('solid' is followed by 'really', not 'facet' or 'endsolid'), and as binary STL");
  std::string missing = ascii_stl(one);
  missing.erase(missing.find("endloop"), 8);
  check_error(dir.write("no_endloop.stl", missing), "ascii STL line 7: expected 'endloop' after three vertices");
  std::string four = ascii_stl(one);
  four.insert(four.find("endloop"), "vertex 2 2 2\n");
  check_error(dir.write("four.stl", four), "ascii STL line 7: expected 'endloop' after three vertices");
}

TEST_CASE("read_mesh: reading prints nothing to std::cerr", "[geometry]") {
  const scratch_dir dir;
  // OpenMesh 9 refused `list uint` lengths and printed about 'edge' elements and COFF colors.
  const fs::path uint_list = dir.write("uint_list.ply",
                                       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                       "property float z\nelement face 1\nproperty list uint int vertex_indices\n"
                                       "end_header\n0 0 0\n1 0 0\n1 1 0\n3 0 1 2\n");
  const fs::path unknown_element = dir.write("edges.ply",
                                             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                             "property float y\nproperty float z\nelement face 1\n"
                                             "property list uchar int vertex_indices\nelement edge 1\n"
                                             "property int vertex1\nproperty int vertex2\nend_header\n"
                                             "0 0 0\n1 0 0\n1 1 0\n3 0 1 2\n0 1\n");
  std::ostringstream captured;
  std::streambuf* const old = std::cerr.rdbuf(captured.rdbuf());
  std::size_t faces = 0;
  try {
    faces += read_mesh(uint_list).faces.size();
    faces += read_mesh(unknown_element).faces.size();
    error_of(fixture("truncated_ascii.ply"));
    error_of(fixture("header_only.off"));
    faces += read_mesh(dir.write("colors.off", "COFF\n3 1 0\n0 0 0 1 2 3 4 5 6 7\n1 0 0\n0 1 0\n3 0 1 2 1 2 3 4 5 6 7\n")).faces.size();
    faces += read_mesh(dir.write("mtl.obj", "mtllib missing.mtl\nusemtl none\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")).faces.size();
  } catch (...) {
    std::cerr.rdbuf(old);
    throw;
  }
  std::cerr.rdbuf(old);
  CHECK(faces == 4);
  CHECK(captured.str().empty());
}

TEST_CASE("read_mesh: real-world oddities: a header line with no keyword, zero-filled text, elements without properties", "[geometry]") {
  const scratch_dir dir;
  // Blender 2.4x: "Created by ..." with no "comment" in front. Read, with a warning naming the line.
  const fs::path blender = dir.write("blender.ply", "ply\nformat ascii 1.0\nCreated by Blender3D 249 - www.blender.org\n"
                                                    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                                    "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                                    "0 0 0\n1 0 0\n1 1 0\n3 0 1 2\n");
  mesh_load_report r;
  CHECK(read_mesh(blender, &r).faces.size() == 1);
  REQUIRE(r.warnings.size() == 1);
  CHECK_THAT(r.warnings[0], Contains(blender.string()) && Contains("header line 3") && Contains("Created by Blender3D"));
  mesh_load_report clean;
  read_mesh(fixture("square_and_triangle.ply"), &clean);
  CHECK(clean.warnings.empty());
  // A zero-filled text file is refused from its first bytes (8 MB here; the whole file is never read).
  check_error(dir.write("zeros.obj", std::string(8 << 20, '\0')), "not a text OBJ file (a NUL byte at offset 0)");
  check_error(dir.write("zeros.off", "OFF\n" + std::string(1000, '\0')), "not a text OFF file (a NUL byte at offset 4)");
  // An element with no properties and a huge count holds no bytes and costs nothing, in
  // binary and in ascii; a vertex element without x y z is refused.
  const std::string tail = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\n"
                           "property list uchar int vertex_indices\nend_header\n";
  std::string binary = "ply\nformat binary_little_endian 1.0\nelement marker 4000000000\n" + tail;
  for (float v : {0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 1.0f, 1.0f, 0.0f}) put(binary, v);
  put(binary, std::uint8_t{3});
  for (std::int32_t i : {0, 1, 2}) put(binary, i);
  CHECK(read_mesh(dir.write("markers.ply", binary)).faces.size() == 1);
  CHECK(read_mesh(dir.write("markers_ascii.ply", "ply\nformat ascii 1.0\nelement marker 4000000000\n" + tail +
                                                     "0 0 0\n1 0 0\n1 1 0\n3 0 1 2\n"))
            .faces.size() == 1);
  check_error(dir.write("bare_vertices.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nelement face 1\n"
                                             "property list uchar int vertex_indices\nend_header\n\x03"),
              "PLY vertex element has no 'x' property");
}

TEST_CASE("read_mesh: progress rises from reading to parsing a binary PLY and ends at 1", "[geometry]") {
  const auto* dragon = ecove::testing::need_mesh("dragon.ply", "the reader's progress is checked on a binary PLY");
  if (!dragon) return;
  std::vector<double> heard;
  const auto mesh = read_mesh(*find_mesh("dragon.ply"), nullptr, [&](double f) { heard.push_back(f); });
  CHECK(mesh.faces.size() == dragon->faces.size());
  REQUIRE(heard.size() >= 10); // 437,645 vertices and 871,414 faces: a report every 65,536 records
  CHECK(std::is_sorted(heard.begin(), heard.end()));
  CHECK(heard.front() > 0.0);
  CHECK(heard.front() <= 0.5); // the file read first
  CHECK(std::count_if(heard.begin(), heard.end(), [](double f) { return f > 0.5 && f < 1.0; }) >= 8);
  CHECK(heard.back() == 1.0);
}

TEST_CASE("read_mesh: a PLY's colours, per vertex or per face, ascii or binary, uchar or float", "[geometry]") {
  scratch_dir dir;
  const std::string quad_header = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string quad = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n";
  using rgb = std::array<std::uint8_t, 3>;

  // Vertex colours, uchar: each vertex keeps its own; an unused vertex goes with its colour.
  const auto v = read_mesh(dir.write("v.ply", quad_header + "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                                                "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                                "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 9 9 9\n3 0 1 2\n"));
  REQUIRE(v.vertices.size() == 3);
  CHECK(v.colors == std::vector<rgb>{{255, 0, 0}, {0, 255, 0}, {0, 0, 255}});

  // Float channels are 0..1; a missing channel is 0; out of range is clamped.
  const auto f = read_mesh(dir.write("f.ply", quad_header + "property float red\nproperty float blue\n"
                                                "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                                "0 0 0 1 0.5\n1 0 0 0 2\n1 1 0 0.2 -1\n0 1 0 0 0\n3 0 1 2\n"));
  CHECK(f.colors == std::vector<rgb>{{255, 0, 128}, {0, 0, 255}, {51, 0, 0}});

  // Face colours (as ecove partition --colored-mesh writes them): a vertex shared by faces of two
  // colours is repeated once a colour, at the same position, so that each face keeps its own.
  const std::string faces = "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
                            "element face 2\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
                            "property uchar blue\nend_header\n" + quad + "3 0 1 2 200 10 10\n3 0 2 3 10 10 200\n";
  mesh_load_report report;
  const auto s = read_mesh(dir.write("faces.ply", faces), &report);
  REQUIRE(s.faces.size() == 2);
  CHECK(s.vertices.size() == 6); // 0 and 2 are shared by both faces: each twice
  CHECK(report.colour_split_vertices == 2);
  REQUIRE(s.colors.size() == 6);
  for (const auto& t : s.faces) {
    CHECK(s.colors[t[0]] == s.colors[t[1]]);
    CHECK(s.colors[t[1]] == s.colors[t[2]]);
  }
  CHECK(s.colors[s.faces[0][0]] == rgb{200, 10, 10});
  CHECK(s.colors[s.faces[1][0]] == rgb{10, 10, 200});
  CHECK(s.vertices[s.faces[0][0]] == s.vertices[s.faces[1][0]]); // the copies sit where vertex 0 was

  // The same file in binary (little and big endian): the same mesh, colours and all.
  for (const bool big : {false, true}) {
    std::string bin = "ply\nformat " + std::string(big ? "binary_big_endian" : "binary_little_endian") +
                      " 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
                      "element face 2\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
                      "property uchar blue\nend_header\n";
    const auto put = [&](const void* p, std::size_t n) {
      const auto* b = static_cast<const char*>(p);
      if (big) for (std::size_t k = n; k-- > 0;) bin.push_back(b[k]);
      else bin.append(b, n);
    };
    for (const auto& p : {glm::dvec3(0, 0, 0), glm::dvec3(1, 0, 0), glm::dvec3(1, 1, 0), glm::dvec3(0, 1, 0)})
      for (int k = 0; k < 3; ++k) put(&p[k], 8);
    for (const auto& [a, b, c, r, g, bl] : {std::array<int, 6>{0, 1, 2, 200, 10, 10}, std::array<int, 6>{0, 2, 3, 10, 10, 200}}) {
      bin.push_back(3);
      for (const std::int32_t i : {a, b, c}) put(&i, 4);
      for (const int ch : {r, g, bl}) bin.push_back(static_cast<char>(ch));
    }
    const auto m = read_mesh(dir.write(big ? "be.ply" : "le.ply", bin));
    CHECK(m.vertices == s.vertices);
    CHECK(m.faces == s.faces);
    CHECK(m.colors == s.colors);
  }
  // A binary file of fixed vertex records with colour channels (the fast path).
  std::string fixed = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                      "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
                      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (int k = 0; k < 3; ++k) {
    const float p[3] = {float(k == 1), float(k == 2), 0.0f};
    fixed.append(reinterpret_cast<const char*>(p), 12);
    for (const int ch : {10 * k, 20 * k, 30 * k, 255}) fixed.push_back(static_cast<char>(ch));
  }
  fixed.push_back(3);
  for (const std::int32_t i : {0, 1, 2}) fixed.append(reinterpret_cast<const char*>(&i), 4);
  CHECK(read_mesh(dir.write("fixed.ply", fixed)).colors == std::vector<rgb>{{0, 0, 0}, {10, 20, 30}, {20, 40, 60}});
  // No colour properties: no colours.
  CHECK(read_mesh(dir.write("plain.ply", quad_header + "element face 1\nproperty list uchar int vertex_indices\nend_header\n" +
                                             quad + "3 0 1 2\n")).colors.empty());
}
