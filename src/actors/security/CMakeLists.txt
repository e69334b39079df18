# Sealed messages between cluster nodes (libsodium, CAF-free): see docs/security.md.
find_package(Threads REQUIRED)
add_library(ecove_security STATIC
  sealed_channel.cpp
  sealed_tunnel.cpp
)
target_include_directories(ecove_security PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_security PRIVATE PkgConfig::sodium PUBLIC Threads::Threads)
