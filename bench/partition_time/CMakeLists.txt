add_executable(ecove_bench_partition partition_time.cpp)
target_link_libraries(ecove_bench_partition PRIVATE ecove_geometry CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(ecove_bench_partition PRIVATE
  ECOVE_DEFAULT_MESH_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes"
  ECOVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
