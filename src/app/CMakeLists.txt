# What ecove's checks share with the test suite.
add_library(ecove_checks STATIC extremes_check.cpp)
target_include_directories(ecove_checks PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_checks PUBLIC ecove_geometry ecove_render ecove_actors)

add_executable(ecove
  main.cpp
  extremes_command.cpp
  partition_command.cpp
  render_command.cpp
  owner_sets_report.cpp
  cluster_command.cpp
  keygen_command.cpp
)
target_link_libraries(ecove PRIVATE ecove_checks ecove_geometry ecove_render ecove_actors ecove_security CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(ecove PRIVATE ECOVE_VERSION="${PROJECT_VERSION}")
