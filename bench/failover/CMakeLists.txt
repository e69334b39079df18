ecove_add_bench(ecove_bench_failover failover.cpp)
# The bench runs deploy/scenario.sh with the ecove binary: build it first and bake in its path.
target_compile_definitions(ecove_bench_failover PRIVATE ECOVE_BINARY="$<TARGET_FILE:ecove>")
add_dependencies(ecove_bench_failover ecove)
