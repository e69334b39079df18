# SWIM/Lifeguard membership as a CAF-free state machine driven by explicit time (issue 7).
add_library(ecove_gossip STATIC membership.cpp)
target_include_directories(ecove_gossip PUBLIC ${PROJECT_SOURCE_DIR}/src)
