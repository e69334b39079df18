# CAF-free decisions (config, token, assembly, scene slicing) and the CAF actors that call them.
add_library(ecove_actors STATIC
  packed_block.cpp
  cluster_config.cpp
  token_logic.cpp
  frame_assembler.cpp
  scene_slicer.cpp
  ring_change.cpp
  check_received.cpp
  stop_signal.cpp
  messages.cpp
  bulk_transfer.cpp
  data_server.cpp
  agent.cpp
  buddy_monitor.cpp
  compositor.cpp
  middleman_link.cpp
  peer_links.cpp
  runtime.cpp
)
target_include_directories(ecove_actors PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_actors PUBLIC ecove_geometry ecove_render ecove_gossip ecove_security caf::core caf::io
  PRIVATE tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
# Where scene.mesh names are looked up (after ECOVE_MESH_DIR): see geometry/mesh_dir.hpp.
set_source_files_properties(cluster_config.cpp PROPERTIES COMPILE_DEFINITIONS
  "ECOVE_DEFAULT_MESH_DIR=\"${PROJECT_SOURCE_DIR}/../shared/meshes\";ECOVE_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")
