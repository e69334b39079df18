# Every third-party dependency is found here, once. See ../shared/notes/STACK.md.
find_package(OpenMesh REQUIRED)            # targets OpenMeshCore, OpenMeshTools
find_package(glm REQUIRED)                 # glm::glm
find_package(CLI11 REQUIRED)               # CLI11::CLI11
find_package(nlohmann_json 3 REQUIRED)     # nlohmann_json::nlohmann_json
find_package(Threads REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)   # OpenGL::OpenGL (no GLX), OpenGL::EGL
find_package(PNG REQUIRED)                             # PNG::PNG
find_package(PkgConfig REQUIRED)
pkg_check_modules(sodium REQUIRED IMPORTED_TARGET libsodium)   # PkgConfig::sodium
pkg_check_modules(lz4 REQUIRED IMPORTED_TARGET liblz4)         # PkgConfig::lz4
if(ECOVE_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED)          # Catch2::Catch2
  include(Catch)
endif()
