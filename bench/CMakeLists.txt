# Benchmarks: one folder per question. Built by default (cheap), never run by the tests.
add_subdirectory(partition_time)
add_subdirectory(vsa_compare)
