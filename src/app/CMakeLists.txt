add_executable(ecove
  main.cpp
  partition_command.cpp
)
target_link_libraries(ecove PRIVATE ecove_geometry CLI11::CLI11 nlohmann_json::nlohmann_json)
