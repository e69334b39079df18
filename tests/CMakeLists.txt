add_executable(ecove_tests
  main.cpp
  geometry/mesh_io_test.cpp
  geometry/cad_shapes_test.cpp
  geometry/mesh_io_openmesh_test.cpp
  geometry/write_file_test.cpp
  geometry/face_normals_test.cpp
  geometry/code_book_test.cpp
  geometry/classify_normal_test.cpp
  geometry/group_polygons_test.cpp
  geometry/partition_stats_test.cpp
  geometry/refine_schema_test.cpp
  geometry/weed_orphans_test.cpp
  geometry/flatten_fragment_test.cpp
  geometry/partition_file_test.cpp
  geometry/emp_invariants_test.cpp
  geometry/merge_fragments_test.cpp
  geometry/choose_owner_sets_test.cpp
  geometry/numerical_extremes_test.cpp
  geometry/complement_mask_test.cpp
  geometry/set_proxy_test.cpp
  geometry/build_clusters_test.cpp
  geometry/build_lod_test.cpp
  geometry/mesh_closure_test.cpp
  render/jigsaw_test.cpp
  render/cull_clusters_test.cpp
  render/occlusion_test.cpp
  render/lod_render_test.cpp
  render/egl_context_test.cpp
  render/camera_test.cpp
  app/partition_command_test.cpp
  app/render_command_test.cpp
  app/extremes_test.cpp
  app/enum_names_test.cpp
  app/mask_accuracy_test.cpp
  actors/token_logic_test.cpp
  actors/frame_assembler_test.cpp
  actors/cluster_config_test.cpp
  actors/scene_slicer_test.cpp
  actors/runtime_test.cpp
  actors/actor_roles_test.cpp
  actors/failover_test.cpp
  actors/lan_test.cpp
  actors/ring_change_test.cpp
  actors/gossip_membership_test.cpp
  actors/gossip_udp_test.cpp
  actors/clock_offset_test.cpp
  actors/sealed_channel_test.cpp
  actors/sealed_tunnel_test.cpp
  actors/bulk_transfer_test.cpp
  actors/mesh_fetch_test.cpp
  actors/view_schedule_test.cpp
  actors/progress_report_test.cpp
  actors/web_view_test.cpp
  actors/large_mesh_test.cpp
)
target_include_directories(ecove_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ecove_tests PRIVATE ecove_checks ecove_geometry ecove_render ecove_actors ecove_security PkgConfig::sodium Catch2::Catch2 nlohmann_json::nlohmann_json)
target_link_libraries(ecove_tests PRIVATE ecove_gossip OpenMeshCore PkgConfig::turbojpeg PNG::PNG ZLIB::ZLIB)
target_compile_definitions(ecove_tests PRIVATE
  ECOVE_DEFAULT_MESH_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes"
  ECOVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ECOVE_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  ECOVE_BINARY="$<TARGET_FILE:ecove>"
  ECOVE_MAKE_LARGE_MESH="$<TARGET_FILE:ecove_make_large_mesh>")
add_dependencies(ecove_tests ecove ecove_make_large_mesh)
# bench/large_mesh's maker of Loop-subdivided meshes, built here too: the [slow] x4 test makes its
# mesh with it, and CI builds no benchmarks.
add_executable(ecove_make_large_mesh ${PROJECT_SOURCE_DIR}/bench/large_mesh/make_large_mesh.cpp)
target_link_libraries(ecove_make_large_mesh PRIVATE ecove_geometry CLI11::CLI11 OpenMeshCore OpenMeshTools)
# Fast tests under their own names; [slow] ones with the prefix "slow:" so that ctest can run
# them as a second pass (deploy/run-tests.sh).
# --warn NoAssertions: a test case that checked nothing (a mesh it skipped, say) fails. (Catch2 2
# takes one --warn: a name ctest cannot pass whole, split at a ";", matches nothing and fails by
# FAIL_REGULAR_EXPRESSION instead of --warn NoTests.)
catch_discover_tests(ecove_tests TEST_SPEC "~[slow]" EXTRA_ARGS --warn NoAssertions PROPERTIES TIMEOUT 600 FAIL_REGULAR_EXPRESSION "No test cases matched")
# The slow pass runs one test at a time: its failover scenarios start whole clusters of processes.
catch_discover_tests(ecove_tests TEST_SPEC "[slow]" TEST_PREFIX "slow:" EXTRA_ARGS --warn NoAssertions PROPERTIES TIMEOUT 1200 RUN_SERIAL TRUE FAIL_REGULAR_EXPRESSION "No test cases matched")

# The live view in a real browser (tests/web/live_view_test.py: headless chromium, selenium;
# deploy/install-deps.sh --browser). In the slow pass, one at a time: "stuck" compares frame rates.
foreach(case load drag shared own stuck lost bad-input token layout)
  add_test(NAME "slow:web: live view ${case}"
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web/live_view_test.py ${case}
                   --ecove $<TARGET_FILE:ecove> --out ${CMAKE_BINARY_DIR}/test-out/web)
  set_tests_properties("slow:web: live view ${case}" PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
endforeach()
