add_library(ecove_geometry STATIC
  mesh_io.cpp
  face_normals.cpp
  code_book.cpp
  classify_normal.cpp
  group_polygons.cpp
  partition_stats.cpp
  partition_mesh.cpp
  classify_faces.cpp
  vertex_faces.cpp
  mesh_source.cpp
  cad_shapes.cpp
  refine_schema.cpp
  weed_orphans.cpp
  merge_fragments.cpp
  flatten_fragment.cpp
  partition_file.cpp
  slice_owners.cpp
  choose_owner_sets.cpp
  gaea_sphere_mesh.cpp
  write_colored_ply.cpp
  write_file_atomically.cpp
  complement_mask.cpp
  parallel_for.cpp
  set_proxy.cpp
  decimate_openmesh.cpp
  build_clusters.cpp
  build_lod.cpp
  mesh_closure.cpp
)
target_include_directories(ecove_geometry PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_geometry PUBLIC glm::glm PRIVATE OpenMeshCore OpenMeshTools meshoptimizer::meshoptimizer PkgConfig::sodium ZLIB::ZLIB)
