add_library(ecove_render STATIC
  egl_context.cpp
  gl_renderer.cpp
  camera.cpp
  write_png.cpp
  composite.cpp
  compare_images.cpp
  encode_active_pixels.cpp
  footprint.cpp
  cull_clusters.cpp
  depth_pyramid.cpp
  agent_scene.cpp
)
target_include_directories(ecove_render PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_render PUBLIC ecove_geometry glm::glm PRIVATE OpenGL::OpenGL OpenGL::EGL PNG::PNG)
