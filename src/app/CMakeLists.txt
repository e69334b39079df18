add_executable(ecove
  main.cpp
  partition_command.cpp
  render_command.cpp
  owner_sets_report.cpp
  cluster_command.cpp
  keygen_command.cpp
)
target_link_libraries(ecove PRIVATE ecove_geometry ecove_render ecove_actors ecove_security CLI11::CLI11 nlohmann_json::nlohmann_json)
