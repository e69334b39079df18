# Benchmarks: one folder per question. Built with -DECOVE_BUILD_BENCH=ON (deploy/build.sh --bench),
# never run by the tests.
function(ecove_add_bench target source)
  add_executable(${target} ${source})
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/bench)
  target_link_libraries(${target} PRIVATE ecove_geometry CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(${target} PRIVATE
    ECOVE_DEFAULT_MESH_DIR="${PROJECT_SOURCE_DIR}/../shared/meshes"
    ECOVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

add_subdirectory(partition_time)
add_subdirectory(vsa_compare)
if(lz4_FOUND)
  add_subdirectory(compositing)
else()
  message(STATUS "liblz4 not found: bench/compositing (which compares against LZ4) is not built")
endif()
add_subdirectory(camp_baselines)
add_subdirectory(cluster)
add_subdirectory(gossip_sim)
add_subdirectory(failover)
add_subdirectory(large_mesh)
# Embree 3 (libembree-dev): the CPU ray caster weighed against the GL renderer (docs/raycast.md).
find_package(embree 3 QUIET)
if(embree_FOUND)
  add_subdirectory(raycast)
else()
  message(STATUS "Embree 3 not found (apt-get install libembree-dev): bench/raycast is not built")
endif()
