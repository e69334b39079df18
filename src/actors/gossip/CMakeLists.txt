# SWIM/Lifeguard membership as a CAF-free state machine driven by explicit time (issue 7), and
# udp_node, which runs it over sealed UDP datagrams on a thread of its own.
add_library(ecove_gossip STATIC membership.cpp wire.cpp broadcast_queue.cpp suspicion.cpp probe.cpp udp_node.cpp clock_offset.cpp)
target_include_directories(ecove_gossip PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(ecove_gossip PUBLIC ecove_security Threads::Threads)
