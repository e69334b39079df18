#pragma once
/// Memory back to the system, two ways.
///
/// release_free_memory gives the memory malloc holds free back to the system (glibc: malloc_trim over every arena;
/// elsewhere nothing). A stage that freed hundreds of MB across worker threads' arenas leaves
/// them resident otherwise, and the next stage's peak stacks on them. Takes milliseconds.

#include <vector>

#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace ecove::geometry {

inline void release_free_memory() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

/// Frees v's memory now. (`v = {}` does not: it assigns an empty initializer list and keeps the
/// capacity; a struct holding vectors, assigned `{}`, is freed.)
template <class T> void release(std::vector<T>& v) { std::vector<T>().swap(v); }

} // namespace ecove::geometry
