#pragma once
/// A loop over indices on worker threads, for the preprocessing steps that split into
/// independent pieces (owner-set proxies, clusters of a large triangle list).

#include <cstddef>
#include <functional>

namespace ecove::geometry {

/// Runs fn(i) for i in [0, n) on `threads` threads (0: the machine's cores), each i once; an
/// exception thrown by fn is rethrown here after every thread stopped.
void parallel_for(std::size_t n, unsigned threads, const std::function<void(std::size_t)>& fn);

} // namespace ecove::geometry
