# CAF-free decisions (config, token, assembly, scene slicing) and the CAF actors that call them.
add_library(ecove_actors STATIC
  packed_block.cpp
  cluster_config.cpp
  token_logic.cpp
  view_schedule.cpp
  frame_assembler.cpp
  scene_slicer.cpp
  ring_change.cpp
  check_received.cpp
  stop_signal.cpp
  messages.cpp
  bulk_transfer.cpp
  mesh_fetch.cpp
  data_server.cpp
  agent.cpp
  buddy_monitor.cpp
  compositor.cpp
  middleman_link.cpp
  peer_links.cpp
  progress_report.cpp
  runtime.cpp
  web/encode_image.cpp
  web/web_view.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/web_page.cpp
)
# The live view's page, built into the binary (web/web_page.hpp).
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_page.cpp
  COMMAND ${CMAKE_COMMAND} -DPAGE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/web/page -DOUT=${CMAKE_CURRENT_BINARY_DIR}/web_page.cpp
          -P ${CMAKE_CURRENT_SOURCE_DIR}/web/embed_page.cmake
  DEPENDS web/page/index.html web/page/view.js web/embed_page.cmake
  COMMENT "Embedding the live view's page")
target_include_directories(ecove_actors PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_actors PUBLIC ecove_geometry ecove_render ecove_gossip ecove_security caf::core caf::io
  PRIVATE PkgConfig::sodium tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json civetweb::civetweb PkgConfig::turbojpeg PNG::PNG)
# Where scene.mesh names are looked up (after ECOVE_MESH_DIR): see geometry/mesh_dir.hpp.
set_source_files_properties(cluster_config.cpp PROPERTIES COMPILE_DEFINITIONS
  "ECOVE_DEFAULT_MESH_DIR=\"${PROJECT_SOURCE_DIR}/../shared/meshes\";ECOVE_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")
