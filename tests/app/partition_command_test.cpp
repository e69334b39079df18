#include <catch2/catch.hpp>

#include "test_meshes.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/partition_file.hpp"
#include "run_ecove.hpp"

namespace fs = std::filesystem;

using ecove::testing::result;
using ecove::testing::run_ecove;
using ecove::testing::temp_dir;

TEST_CASE("ecove partition: prints the density table and writes JSON and a colored mesh", "[app]") {
  const fs::path dir = temp_dir();
  const auto r = run_ecove("partition gaea-sphere:5 --schema gaea-1 --schema gaea-3 --json \"" +
                           (dir / "s.json").string() + "\"");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("Highest Density (%)") && Catch::Contains("16.67") && Catch::Contains("2.67"));
  std::ifstream in(dir / "s.json");
  const auto j = nlohmann::json::parse(in);
  CHECK(j["faces"] == 300);
  CHECK(j["code_book_size"] == 6);
  CHECK(j["density_percent"]["highest"].get<double>() == Approx(100.0 / 6));
  for (const char* key : {"fragments", "largest_fragment", "orphans", "degenerate_faces"}) CHECK(j.contains(key));
  for (const char* key : {"load", "classify", "group"}) CHECK(j["timings_ms"].contains(key));
  CHECK(j["runs"].size() == 2);
  CHECK(j["runs"][1]["code_book_size"] == 54);

  const auto colored = run_ecove("partition gaea-sphere:5 --schema gaea-3 --colored-mesh \"" +
                                 (dir / "c.ply").string() + "\"");
  REQUIRE(colored.exit_code == 0);
  std::ifstream ply(dir / "c.ply", std::ios::binary);
  std::string header;
  std::getline(ply, header);
  CHECK(header == "ply");
  // 300 faces of 16 bytes and 152 vertices of 24 bytes (double x y z) after the header; it
  // reads back as the sphere it was made from, coordinates bit for bit, in its face colours (a
  // vertex is repeated once for each colour of its faces).
  const auto size = fs::file_size(dir / "c.ply");
  CHECK(size > 300u * 16 + 152u * 24);
  const auto back = ecove::geometry::read_mesh(dir / "c.ply");
  const auto sphere = ecove::geometry::gaea_sphere_mesh(5);
  REQUIRE(back.faces.size() == sphere.faces.size());
  REQUIRE(back.colors.size() == back.vertices.size());
  std::size_t corners_moved = 0, faces_in_two_colours = 0;
  std::set<std::array<std::uint8_t, 3>> colours;
  for (std::size_t f = 0; f < sphere.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) corners_moved += back.vertices[back.faces[f][k]] != sphere.vertices[sphere.faces[f][k]];
    faces_in_two_colours += back.colors[back.faces[f][0]] != back.colors[back.faces[f][1]] ||
                            back.colors[back.faces[f][0]] != back.colors[back.faces[f][2]];
    colours.insert(back.colors[back.faces[f][0]]);
  }
  CHECK(corners_moved == 0);
  CHECK(faces_in_two_colours == 0);
  CHECK(colours.size() > 10); // one a fragment (label_color)
  fs::remove_all(dir);
}

TEST_CASE("ecove partition: bad input is a clear error and a non-zero exit", "[app]") {
  const fs::path dir = temp_dir();
  // Exit 2: the command line is wrong (CLI11 checks); exit 1: the input or the work failed.
  struct bad_case {
    std::string args;
    std::string expected;
    int exit_code;
  };
  const bad_case cases[] = {
      {"partition /nonexistent/mesh.ply", "mesh.ply", 1},
      {"partition gaea-sphere:0", "gaea-sphere:N", 1},
      {"partition gaea-sphere:5 --schema gaea-0", "expected gaea-N", 1},
      {"partition gaea-sphere:5 --schema gaea-3,2", "expected gaea-N", 1},
      {"partition gaea-sphere:5 --adjacency face", "adjacency", 2},
      {"partition gaea-sphere:5 --json /nonexistent/dir/x.json", "x.json", 1},
      {"partition", "mesh", 2},
      {"partition gaea-sphere:5 --schema auto:3", "expected auto or best", 1},
      {"partition gaea-sphere:5 --weed-to 0", "weed-to", 2},
      {"partition gaea-sphere:5 --mask-tolerance -1", "mask-tolerance", 2},
      {"partition gaea-sphere:5 --weights 0.5", "weights", 2},
      {"partition gaea-sphere:5 --out /nonexistent/dir/p.ecp", "p.ecp", 1},
      {"partition gaea-sphere:5 --json \"" + dir.string() + "\"", "is a directory", 1},
  };
  for (const auto& c : cases) {
    const auto r = run_ecove(c.args);
    INFO(c.args << "\n" << r.output);
    CHECK(r.exit_code == c.exit_code);
    CHECK_THAT(r.output, Catch::Contains(c.expected));
  }
  // A failed run leaves no output behind: the good --json is not written when --out cannot be.
  const auto r = run_ecove("partition gaea-sphere:3 --json \"" + (dir / "ok.json").string() + "\" --out \"" +
                           (dir / "no/such/dir/p.ecp").string() + "\"");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("p.ecp: cannot write"));
  CHECK(!fs::exists(dir / "ok.json"));
  CHECK(fs::is_empty(dir));
  fs::remove_all(dir);
}

TEST_CASE("ecove partition: the bunny table matches the thesis through the command", "[app]") {
  const auto bunny = ecove::geometry::find_mesh("bunny.ply");
  if (!bunny) {
    ecove::testing::mesh_missing("bunny.ply", "this test reads the thesis's bunny");
    return;
  }
  const auto r = run_ecove("partition \"" + bunny->string() + "\" -s gaea-1 -s gaea-3 -s gaea-4 -s gaea-3,2,4");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("21.05") && Catch::Contains("6.89") && Catch::Contains("3.14") &&
                           Catch::Contains("4.66") && Catch::Contains("13.84") && Catch::Contains("0.58") &&
                           Catch::Contains("0.20") && Catch::Contains("0.51"));
}

TEST_CASE("ecove partition: --out writes a partition file that reads back", "[app]") {
  const fs::path dir = temp_dir();
  const auto r = run_ecove("partition gaea-sphere:6 -s auto:60 --weed --masks --out \"" + (dir / "s.ecp").string() +
                           "\" --mask-mesh \"" + (dir / "m.ply").string() + "\"");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("schema search (auto:60)") && Catch::Contains("masks flattened"));
  const auto data = ecove::geometry::read_partition_file(dir / "s.ecp");
  CHECK(data.source_faces == 432);
  std::size_t faces = 0;
  for (const auto& f : data.fragments) faces += f.faces.size();
  CHECK(faces == 432);
  CHECK(fs::file_size(dir / "m.ply") > 0);
  fs::remove_all(dir);
}

TEST_CASE("ecove render: exact jigsaw frames equal the reference, bad sizes and inputs are refused", "[app][render]") {
  const fs::path dir = temp_dir();
  const auto r = run_ecove("render gaea-sphere:10 -p 3 -n 2 --masks exact --width 200 --height 150 -o \"" +
                           (dir / "exact").string() + "\"");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("0 mismatched pixels") && Catch::Contains("0 pixels of the model left empty (no hole wider than a pixel); conflicts 0, masked but unshaded 0"));
  for (const char* f : {"frame_0000.png", "reference_0001.png", "diff_0001.png", "timings.json"})
    CHECK(fs::exists(dir / "exact" / f));
  std::ifstream in(dir / "exact" / "timings.json");
  const auto j = nlohmann::json::parse(in);
  REQUIRE(j["frames"].size() == 2);
  for (const char* key : {"DS", "RT_max", "CLT_encode", "CMP"}) CHECK(j["frames"][0]["timings_ms"].contains(key));

  // A partition file renders against its own mesh, and refuses another one.
  REQUIRE(run_ecove("partition gaea-sphere:10 --weed --out \"" + (dir / "s.ecp").string() + "\"").exit_code == 0);
  const auto from_file = run_ecove("render \"" + (dir / "s.ecp").string() + "\" --mesh gaea-sphere:10 -p 2 -n 1 --no-png "
                                   "--width 64 --height 48 -o \"" + (dir / "f").string() + "\"");
  CHECK(from_file.exit_code == 0);
  const auto wrong = run_ecove("render \"" + (dir / "s.ecp").string() + "\" --mesh gaea-sphere:9 -p 2 -n 1 -o \"" +
                               (dir / "g").string() + "\"");
  CHECK(wrong.exit_code != 0);
  CHECK_THAT(wrong.output, Catch::Contains("s.ecp") && Catch::Contains("not this one"));
  for (const char* size : {"--width 0", "--height 0", "--width 100000"}) {
    const auto bad = run_ecove(std::string("render gaea-sphere:3 -n 1 ") + size + " -o \"" + (dir / "b").string() + "\"");
    INFO(size << "\n" << bad.output);
    CHECK(bad.exit_code != 0);
    CHECK_THAT(bad.output, Catch::Contains("image size"));
  }
  fs::remove_all(dir);
}

TEST_CASE("ecove render: no EGL display is a clear error", "[app][render]") {
  // glvnd with no vendor library: as on a machine without Mesa's EGL or a GPU driver.
  const auto r = run_ecove("render gaea-sphere:3 -n 1 -o \"" + (fs::temp_directory_path() / "ecove_no_egl").string() + "\"",
                           "__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent/vendor.json ");
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Catch::Contains("no EGL display"));
}

TEST_CASE("ecove partition --owners: prints owner sets and colors the mesh by them", "[app][render]") {
  const fs::path dir = temp_dir();
  const auto r = run_ecove("partition gaea-sphere:12 --weed --owners 3 --owners-png \"" + (dir / "o.png").string() + "\"");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("owner sets (CAMP, 3 nodes") && Catch::Contains("k-means alone") &&
                           Catch::Contains("expected frame (eq. 3.2)"));
  CHECK(fs::file_size(dir / "o.png") > 1000);
  const auto bad = run_ecove("partition gaea-sphere:3 --owners-png \"" + (dir / "x.png").string() + "\"");
  CHECK(bad.exit_code != 0);
  CHECK_THAT(bad.output, Catch::Contains("--owners-png needs --owners"));
  fs::remove_all(dir);
}
