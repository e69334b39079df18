#pragma once
// Real meshes for tests, loaded once per test process. A test that needs one specific model
// calls need_mesh(name, why); when the mesh folder lacks it the test fails under CI (or with
// ECOVE_REQUIRE_MESHES=1), and elsewhere says so and checks nothing.

#include <catch2/catch.hpp>

#include <cstdlib>
#include <map>
#include <optional>
#include <string>

#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_io.hpp"

namespace ecove::testing {

/// True when a missing mesh must fail the test instead of skipping it: under CI (CI=true) or
/// with ECOVE_REQUIRE_MESHES=1.
inline bool meshes_required() {
  const char* ci = std::getenv("CI");
  const char* required = std::getenv("ECOVE_REQUIRE_MESHES");
  return (ci && std::string(ci) == "true") || (required && std::string(required) == "1");
}

/// Says that `name` is missing: fails the test where meshes are required, else warns (the caller
/// then returns, checking nothing).
inline void mesh_missing(const std::string& name, const std::string& why) {
  if (meshes_required())
    FAIL(name << " is not in the mesh folder (set ECOVE_MESH_DIR or run deploy/fetch-meshes.sh); " << why);
  WARN("skipped: " << name << " is not in the mesh folder (set ECOVE_MESH_DIR or run deploy/fetch-meshes.sh); " << why);
}

inline const geometry::triangle_mesh* need_mesh(const std::string& name, const std::string& why) {
  static std::map<std::string, geometry::triangle_mesh> cache;
  if (auto it = cache.find(name); it != cache.end()) return &it->second;
  const auto path = geometry::find_mesh(name);
  if (!path) {
    mesh_missing(name, why);
    return nullptr;
  }
  return &cache.emplace(name, geometry::read_mesh(*path)).first->second;
}

} // namespace ecove::testing
