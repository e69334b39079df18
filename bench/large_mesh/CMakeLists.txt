# tests/CMakeLists.txt builds the maker already when the tests are built (the [slow] x4 test uses it).
if(NOT TARGET ecove_make_large_mesh)
  ecove_add_bench(ecove_make_large_mesh make_large_mesh.cpp)
  target_link_libraries(ecove_make_large_mesh PRIVATE OpenMeshCore OpenMeshTools)
endif()
