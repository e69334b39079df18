# Every third-party dependency is found here, once. See ../shared/notes/STACK.md.
find_package(OpenMesh REQUIRED)            # targets OpenMeshCore, OpenMeshTools
find_package(glm REQUIRED)                 # glm::glm
find_package(CLI11 REQUIRED)               # CLI11::CLI11
find_package(nlohmann_json 3 REQUIRED)     # nlohmann_json::nlohmann_json
find_package(Threads REQUIRED)
find_package(meshoptimizer REQUIRED)       # meshoptimizer::meshoptimizer (Debian libmeshoptimizer-dev 0.18)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)   # OpenGL::OpenGL (no GLX), OpenGL::EGL
find_package(PNG REQUIRED)                             # PNG::PNG
find_package(ZLIB REQUIRED)                            # ZLIB::ZLIB (gzipped meshes: mesh.ply.gz)
find_package(PkgConfig REQUIRED)
pkg_check_modules(sodium REQUIRED IMPORTED_TARGET libsodium)   # PkgConfig::sodium
pkg_check_modules(turbojpeg REQUIRED IMPORTED_TARGET libturbojpeg) # PkgConfig::turbojpeg (libturbojpeg0-dev 2.1)
# civetweb (libcivetweb-dev 1.15, built with WebSocket): its CMake config names /usr/bin/civetweb,
# which only the separate `civetweb` package installs, so the library is wrapped here instead.
find_path(CIVETWEB_INCLUDE_DIR civetweb.h REQUIRED)
find_library(CIVETWEB_LIBRARY civetweb REQUIRED)
add_library(civetweb::civetweb UNKNOWN IMPORTED)
set_target_properties(civetweb::civetweb PROPERTIES IMPORTED_LOCATION "${CIVETWEB_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${CIVETWEB_INCLUDE_DIR}")
if(ECOVE_BUILD_BENCH)
  # Only the compositing benchmark compares against LZ4; without it that one is left out.
  pkg_check_modules(lz4 IMPORTED_TARGET liblz4)                  # PkgConfig::lz4
endif()
if(ECOVE_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED)          # Catch2::Catch2
  include(Catch)
endif()
find_package(tomlplusplus 3 REQUIRED)      # tomlplusplus::tomlplusplus
# CAF 0.17 ships no CMake config and no .pc file: wrap the Debian libraries as imported targets.
find_path(CAF_INCLUDE_DIR caf/all.hpp REQUIRED)
find_library(CAF_CORE_LIBRARY caf_core REQUIRED)
find_library(CAF_IO_LIBRARY caf_io REQUIRED)
add_library(caf::core UNKNOWN IMPORTED)
set_target_properties(caf::core PROPERTIES IMPORTED_LOCATION "${CAF_CORE_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${CAF_INCLUDE_DIR}" INTERFACE_LINK_LIBRARIES Threads::Threads)
add_library(caf::io UNKNOWN IMPORTED)
set_target_properties(caf::io PROPERTIES IMPORTED_LOCATION "${CAF_IO_LIBRARY}" INTERFACE_LINK_LIBRARIES caf::core)
