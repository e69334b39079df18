# Sealed messages between cluster nodes (libsodium, CAF-free): see docs/security.md.
add_library(ecove_security STATIC
  sealed_channel.cpp
)
target_include_directories(ecove_security PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_security PRIVATE PkgConfig::sodium)
