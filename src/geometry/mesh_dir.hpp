#pragma once
/// The one setting that tells tests and benchmarks where the real meshes are: the environment
/// variable ECOVE_MESH_DIR, else ECOVE_DEFAULT_MESH_DIR (set by CMake to ../shared/meshes beside
/// the checkout), else data/meshes in the checkout (filled by deploy/fetch-meshes.sh).

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace ecove::geometry {

/// Path of the named mesh file, or nullopt when no mesh folder holds it.
inline std::optional<std::filesystem::path> find_mesh(const std::string& name) {
  namespace fs = std::filesystem;
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("ECOVE_MESH_DIR"); env && *env) dirs.emplace_back(env);
#ifdef ECOVE_DEFAULT_MESH_DIR
  dirs.emplace_back(ECOVE_DEFAULT_MESH_DIR);
#endif
#ifdef ECOVE_SOURCE_DIR
  dirs.emplace_back(fs::path(ECOVE_SOURCE_DIR) / "data" / "meshes");
#endif
  for (const auto& d : dirs) {
    std::error_code ec;
    if (fs::is_regular_file(d / name, ec)) return d / name;
  }
  return std::nullopt;
}

} // namespace ecove::geometry
