# libFuzzer targets for every parser of outside input (issue 13). Only with -DECOVE_FUZZ=ON and
# clang (the top-level CMakeLists.txt checks); deploy/fuzz.sh configures build-fuzz, builds the
# `ecove_fuzz` target and runs each fuzzer on a copy of corpus/<target>/ and over
# regressions/<target>/. README.md says what each target feeds and checks.
#
# The libraries are compiled with -fsanitize=fuzzer-no-link,address,undefined (coverage for the
# fuzzer, ASan and UBSan); whatever links them links the sanitizer runtimes too, so the rest of
# the project still builds in the same folder. -UNDEBUG: the libraries' assert()s stay on.
set(ECOVE_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -UNDEBUG)

foreach(lib ecove_geometry ecove_render ecove_security ecove_gossip ecove_actors)
  target_compile_options(${lib} PRIVATE ${ECOVE_FUZZ_SANITIZE} -fsanitize=fuzzer-no-link)
  target_link_options(${lib} INTERFACE -fsanitize=address,undefined)
endforeach()

add_custom_target(ecove_fuzz)

# ecove_fuzz_target(<name> <source> <libraries...>): the executable fuzz_<name>.
function(ecove_fuzz_target name source)
  add_executable(fuzz_${name} ${source})
  target_compile_options(fuzz_${name} PRIVATE ${ECOVE_FUZZ_SANITIZE} -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_include_directories(fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN})
  add_dependencies(ecove_fuzz fuzz_${name})
endfunction()

foreach(format ply obj off stl)
  ecove_fuzz_target(mesh_${format} fuzz_mesh.cpp ecove_geometry)
  target_compile_definitions(fuzz_mesh_${format} PRIVATE ECOVE_FUZZ_EXT=".${format}")
endforeach()
# Gzipped meshes: zlib's inflate, then the readers (the corpus: gzipped PLY, ascii and binary).
ecove_fuzz_target(mesh_ply_gz fuzz_mesh.cpp ecove_geometry)
target_compile_definitions(fuzz_mesh_ply_gz PRIVATE ECOVE_FUZZ_EXT=".ply.gz")
ecove_fuzz_target(partition_file fuzz_partition_file.cpp ecove_geometry PkgConfig::sodium)
ecove_fuzz_target(cluster_config fuzz_cluster_config.cpp ecove_actors)
ecove_fuzz_target(wire_blocks fuzz_wire_blocks.cpp ecove_actors)
ecove_fuzz_target(gossip_decode fuzz_gossip_decode.cpp ecove_gossip)
ecove_fuzz_target(sealed_open fuzz_sealed_open.cpp ecove_security PkgConfig::sodium)
ecove_fuzz_target(active_pixels fuzz_active_pixels.cpp ecove_render)

# Writes the generated part of the seed corpus (valid encoded inputs); run once by hand, its
# output is checked in under corpus/: fuzz_make_corpus tests/fuzz/corpus
add_executable(fuzz_make_corpus EXCLUDE_FROM_ALL make_corpus.cpp)
target_compile_options(fuzz_make_corpus PRIVATE ${ECOVE_FUZZ_SANITIZE})
target_link_libraries(fuzz_make_corpus PRIVATE ecove_geometry ecove_gossip ecove_security ecove_render caf::core PkgConfig::sodium)
