// ecove render as a newcomer meets it (issue 30): one command, one picture, in a fresh folder it
// names; --no-reference; an earlier run's frames removed, and nothing else; --version.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "render/compare_images.hpp"
#include "render/image.hpp"
#include "run_ecove.hpp"

namespace fs = std::filesystem;

using ecove::testing::run_ecove;
using ecove::testing::run_shell;
using ecove::testing::temp_dir;

namespace {

std::set<std::string> names_in(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

const std::string small = " --agents 2 --width 64 --height 48";

} // namespace

TEST_CASE("ecove --version names the version", "[app]") {
  const auto r = run_ecove("--version");
  INFO(r.output);
  CHECK(r.exit_code == 0);
  CHECK(std::regex_search(r.output, std::regex("^ecove [0-9]+\\.[0-9]+\\.[0-9]+\n$")));
}

TEST_CASE("ecove render without --out writes into a fresh folder it names, a new one each run", "[app]") {
  const fs::path dir = temp_dir();
  const std::string in_dir = "cd \"" + dir.string() + "\" && \"" + ECOVE_BINARY + "\" ";
  for (int run = 1; run <= 2; ++run) {
    const auto r = run_shell(in_dir + "render gaea-sphere:5 --frames 2" + small);
    INFO(r.output);
    REQUIRE(r.exit_code == 0);
    const std::string folder = "render-gaea-sphere-5-" + std::to_string(run);
    CHECK_THAT(r.output, Catch::Contains("ecove render: writing to " + folder + "/"));
    CHECK(names_in(dir / folder) == std::set<std::string>{"diff_0000.png", "diff_0001.png", "frame_0000.png", "frame_0001.png",
                                                          "reference_0000.png", "reference_0001.png", "timings.json"});
  }
  // A run that fails leaves no empty folder behind.
  const auto bad = run_shell(in_dir + "render /nonexistent/knot.obj --frames 1" + small);
  CHECK(bad.exit_code == 1);
  CHECK_THAT(bad.output, Catch::Contains("knot.obj"));
  CHECK(!fs::exists(dir / "render-knot-1"));
  fs::remove_all(dir);
}

TEST_CASE("ecove render --no-reference draws no reference: no reference or diff images, no accuracy figures", "[app]") {
  const fs::path dir = temp_dir();
  const auto r = run_ecove("render gaea-sphere:5 --frames 2 --no-reference -o \"" + dir.string() + "\"" + small);
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("no reference drawn (--no-reference)"));
  CHECK(names_in(dir) == std::set<std::string>{"frame_0000.png", "frame_0001.png", "timings.json"});
  std::ifstream in(dir / "timings.json");
  const auto doc = nlohmann::json::parse(in);
  REQUIRE(doc["frames"].size() == 2);
  for (const auto& f : doc["frames"]) {
    CHECK(f["mismatched_pixels"].is_null());
    CHECK(f["psnr_db"].is_null());
    CHECK(f["holes"].is_number()); // what needs no reference is still counted
  }
  fs::remove_all(dir);
}

TEST_CASE("ecove render -o: an earlier run's frame images are removed first, and nothing else", "[app]") {
  const fs::path dir = temp_dir();
  const std::string out = " -o \"" + dir.string() + "\"" + small;
  REQUIRE(run_ecove("render gaea-sphere:5 --frames 3" + out).exit_code == 0);
  for (const char* keep : {"notes.txt", "frame_final.png", "frame_0001.png.bak"}) std::ofstream(dir / keep) << "mine";
  const auto r = run_ecove("render gaea-sphere:5 --frames 1" + out);
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("ecove render: removed 9 frame images of an earlier run from " + dir.string() + "/"));
  CHECK(names_in(dir) == std::set<std::string>{"diff_0000.png", "frame_0000.png", "frame_0001.png.bak", "frame_final.png",
                                               "notes.txt", "reference_0000.png", "timings.json"});
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster --out: an earlier run's frame images are removed first", "[app]") {
  const fs::path dir = temp_dir();
  for (const char* old : {"frame_0005.png", "diff_0005.png", "notes.txt"}) std::ofstream(dir / old) << "old";
  const auto r = run_ecove("cluster --mesh gaea-sphere:5 --agents 2 --frames 1 --width 64 --height 48 --out \"" + dir.string() + "\"",
                           "timeout 120 ");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("ecove cluster: removed 2 frame images of an earlier run from " + dir.string() + "/"));
  CHECK(!fs::exists(dir / "frame_0005.png"));
  CHECK(!fs::exists(dir / "diff_0005.png"));
  CHECK(fs::exists(dir / "notes.txt"));
  CHECK(fs::exists(dir / "frame_0000.png"));
  fs::remove_all(dir);
}

TEST_CASE("ecove cluster --pitch sets the camera's elevation, and out of range is a command-line error", "[app]") {
  const fs::path dir = temp_dir();
  const std::string run = "cluster --mesh gaea-sphere:5 --agents 2 --frames 1 --width 64 --height 48 --out \"";
  std::string frame[2];
  for (int k = 0; k < 2; ++k) {
    const fs::path out = dir / (k ? "down" : "up");
    const auto r = run_ecove(run + out.string() + "\" --pitch " + (k ? "-40" : "40"), "timeout 120 ");
    INFO(r.output);
    REQUIRE(r.exit_code == 0);
    std::ifstream in(out / "frame_0000.png", std::ios::binary);
    frame[k].assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    std::ifstream stats(out / "stats.json");
    CHECK(nlohmann::json::parse(stats)["frames"][0]["mismatched_pixels"] == 0); // its reference is seen from there too
  }
  CHECK(!frame[0].empty());
  CHECK(frame[0] != frame[1]);
  const auto bad = run_ecove(run + (dir / "bad").string() + "\" --pitch 95");
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.output, Catch::Contains("--pitch"));
  fs::remove_all(dir);
}

TEST_CASE("ecove render and ecove cluster: the same camera from the same options (--yaw --pitch --distance --fov --up), "
          "bad values refused by name",
          "[app]") {
  const fs::path dir = temp_dir();
  const std::string size = " --frames 1 --width 96 --height 72 --masks exact";
  const auto picture = [&](const std::string& command, const std::string& camera, const char* file) {
    const fs::path out = dir / std::to_string(std::hash<std::string>{}(command + camera));
    const auto r = run_ecove(command + " --agents 2" + size + camera + " --out \"" + out.string() + "\"", "timeout 120 ");
    INFO(command << camera << "\n" << r.output);
    REQUIRE(r.exit_code == 0);
    std::ifstream in(out / file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  // Exact masks: the cluster's frame is its reference, pixel for pixel, so it is the picture
  // `ecove render` draws as its reference from the same camera.
  std::set<std::string> seen;
  for (const std::string camera : {"", " --up +z", " --yaw 90 --pitch -30", " --distance 6", " --fov 25 --up -x"}) {
    const std::string rendered = picture("render torus-knot:300", camera, "reference_0000.png");
    const std::string clustered = picture("cluster --mesh torus-knot:300", camera, "frame_0000.png");
    INFO("camera:" << camera);
    CHECK(!rendered.empty());
    CHECK(rendered == clustered);
    seen.insert(rendered);
  }
  CHECK(seen.size() == 5); // each option changes the picture
  for (const std::string bad : {" --fov 200", " --distance 0.3", " --up up", " --yaw inf", " --pitch 90"}) {
    for (const char* command : {"render torus-knot:300", "cluster --mesh torus-knot:300"}) {
      const auto r = run_ecove(std::string(command) + size + bad + " --out \"" + (dir / "bad").string() + "\"");
      INFO(command << bad << "\n" << r.output);
      CHECK(r.exit_code == 2);
      CHECK_THAT(r.output, Catch::Contains(bad.substr(1, bad.find(' ', 1) - 1)));
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("a colour PLY is drawn in its colours: ecove partition's fragment-coloured mesh, by ecove render and by the cluster's "
          "agents",
          "[app]") {
  const fs::path dir = temp_dir();
  const fs::path coloured = dir / "coloured.ply";
  REQUIRE(run_ecove("partition torus-knot:300 --colored-mesh \"" + coloured.string() + "\"").exit_code == 0);
  const std::string size = " --frames 1 --width 96 --height 72 --masks exact --agents 3";
  const auto run = [&](const std::string& command, const char* out) {
    const auto r = run_ecove(command + size + " --out \"" + (dir / out).string() + "\"", "timeout 120 ");
    INFO(command << "\n" << r.output);
    REQUIRE(r.exit_code == 0);
    return ecove::render::read_png(dir / out / (std::string(out) == "cluster" ? "frame_0000.png" : "reference_0000.png"));
  };
  const auto plain = run("render torus-knot:300", "plain");
  const auto reference = run("render \"" + coloured.string() + "\"", "render");
  const auto agents = run("cluster --mesh \"" + coloured.string() + "\"", "cluster");
  // The cluster's agents got the colours over the wire (face_block): their frame is the reference.
  CHECK(ecove::render::compare_images(reference, agents).mismatched == 0);
  // And there are colours: hues (coarse RGB cells) of the model's pixels, against the one
  // material the same knot has without them.
  const auto hues = [](const ecove::render::rgba_image& img) {
    std::set<int> cells;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        if (const auto* p = img.at(x, y); p[3] == ecove::render::alpha_owned) {
          const int m = std::max({p[0], p[1], p[2]});
          if (m > 40) cells.insert((p[0] * 4 / (m + 1)) * 16 + (p[1] * 4 / (m + 1)) * 4 + p[2] * 4 / (m + 1)); // shading cancels out
        }
    return cells.size();
  };
  CHECK(hues(plain) <= 2);
  CHECK(hues(reference) >= 6);
  fs::remove_all(dir);
}
