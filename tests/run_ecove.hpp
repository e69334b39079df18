#pragma once
// Running the built `ecove` binary (and deploy scripts) from tests, with unique temporary names.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

namespace ecove::testing {

// Unique across the test processes ctest runs in parallel (each would start std::rand alike).
inline std::string unique_suffix() {
  static int counter = 0;
  return std::to_string(::getpid()) + "_" + std::to_string(++counter);
}

struct result {
  int exit_code;
  std::string output; // stdout and stderr together
};

// Runs a shell command line; its output is captured.
inline result run_shell(const std::string& command) {
  namespace fs = std::filesystem;
  const fs::path out = fs::temp_directory_path() / ("ecove_cli_" + unique_suffix() + ".txt");
  const std::string cmd = command + " > \"" + out.string() + "\" 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(out);
  std::stringstream s;
  s << in.rdbuf();
  fs::remove(out);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str()};
}

// Runs the built `ecove` binary with `args` (a shell-quoted string).
inline result run_ecove(const std::string& args, const std::string& env = "") {
  return run_shell(env + "\"" + ECOVE_BINARY + "\" " + args);
}

inline std::filesystem::path temp_dir() {
  const auto d = std::filesystem::temp_directory_path() / ("ecove_cli_test_" + unique_suffix());
  std::filesystem::create_directories(d);
  return d;
}

} // namespace ecove::testing
