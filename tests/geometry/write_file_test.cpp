#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <thread>

#include <sys/stat.h>

#include "geometry/write_file_atomically.hpp"
#include "run_ecove.hpp"

using ecove::testing::run_shell;

using ecove::geometry::write_file_atomically;
namespace fs = std::filesystem;

namespace {

fs::path fresh_dir() {
  std::random_device rd;
  const fs::path p = fs::temp_directory_path() / ("ecove-write-test-" + std::to_string(rd()) + std::to_string(rd()));
  fs::create_directories(p);
  return p;
}

std::string slurp(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

} // namespace

TEST_CASE("write_file_atomically: new and existing files, through symlinks, into FIFOs, never over a directory", "[geometry]") {
  const fs::path dir = fresh_dir();
  write_file_atomically(dir / "new.txt", "one");
  CHECK(slurp(dir / "new.txt") == "one");
  write_file_atomically(dir / "new.txt", "two");
  CHECK(slurp(dir / "new.txt") == "two");

  // A symlink is written through: it stays a link, its target gets the contents.
  std::ofstream(dir / "real.txt") << "old";
  fs::create_symlink("real.txt", dir / "link.txt");
  write_file_atomically(dir / "link.txt", "through");
  CHECK(fs::is_symlink(fs::symlink_status(dir / "link.txt")));
  CHECK(slurp(dir / "real.txt") == "through");
  // A dangling link names the file to create.
  fs::create_symlink("later.txt", dir / "dangling.txt");
  write_file_atomically(dir / "dangling.txt", "created");
  CHECK(fs::is_symlink(fs::symlink_status(dir / "dangling.txt")));
  CHECK(slurp(dir / "later.txt") == "created");

  // A FIFO is written in place, not replaced.
  const fs::path fifo = dir / "pipe";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  std::string read_back;
  std::thread reader([&] { read_back = slurp(fifo); });
  write_file_atomically(fifo, "into the pipe");
  reader.join();
  CHECK(read_back == "into the pipe");
  CHECK(fs::is_fifo(fs::symlink_status(fifo)));

  // A directory is refused by name; no temporary file is left behind anywhere.
  fs::create_directory(dir / "folder");
  CHECK_THROWS_WITH(write_file_atomically(dir / "folder", "x"), Catch::Contains("folder: is a directory"));
  CHECK_THROWS_WITH(write_file_atomically(dir / "no" / "such" / "f.txt", "x"),
                    Catch::Contains("f.txt: cannot write") && Catch::Contains("No such file"));
  for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().string().find(".tmp.") == std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("ecove partition --json -: standard output is the JSON alone", "[app]") {
  // `{ ...; } 2>/dev/null`: the table (standard error) is dropped, standard output is captured.
  const auto r = ecove::testing::run_shell("{ \"" ECOVE_BINARY "\" partition gaea-sphere:3 --json - 2>/dev/null; }");
  REQUIRE(r.exit_code == 0);
  CHECK(r.output.rfind("{", 0) == 0); // starts with the JSON object, no table before it
  CHECK(r.output.find("\"code_book_size\": 54") != std::string::npos);
  CHECK(r.output.find("Highest Density") == std::string::npos);
}
