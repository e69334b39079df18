#pragma once
// Real meshes for tests, loaded once per test process. A test that needs one specific model
// calls need_mesh(name, why); when the mesh folder lacks it the test says so and passes nothing.

#include <catch2/catch.hpp>

#include <map>
#include <optional>
#include <string>

#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"

namespace ecove::testing {

inline const geometry::triangle_mesh* need_mesh(const std::string& name, const std::string& why) {
  static std::map<std::string, geometry::triangle_mesh> cache;
  if (auto it = cache.find(name); it != cache.end()) return &it->second;
  const auto path = geometry::find_mesh(name);
  if (!path) {
    WARN("skipped: " << name << " is not in the mesh folder (set ECOVE_MESH_DIR or run deploy/fetch-meshes.sh); "
                     << why);
    return nullptr;
  }
  return &cache.emplace(name, geometry::read_mesh(*path)).first->second;
}

} // namespace ecove::testing
