add_executable(ecove_bench_vsa vsa_compare.cpp)
target_link_libraries(ecove_bench_vsa PRIVATE ecove_geometry CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(ecove_bench_vsa PRIVATE
  ECOVE_DEFAULT_MESH_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes"
  ECOVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
