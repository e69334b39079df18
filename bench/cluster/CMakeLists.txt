ecove_add_bench(ecove_bench_cluster cluster.cpp)
# The bench runs the ecove binary as child processes: build it first and bake in its path.
target_compile_definitions(ecove_bench_cluster PRIVATE ECOVE_BINARY="$<TARGET_FILE:ecove>")
add_dependencies(ecove_bench_cluster ecove)
