#pragma once
/// A face block held for later, compressed without loss (issue 12): the buddy set a node keeps
/// only to take it over if its buddy dies. Each array is one meshoptimizer vertex-codec stream
/// (byte-wise deltas: positions whose low bytes repeat, ascending face ids and first-use vertex
/// numbers shrink well); unpacking gives back the identical block. CAF-free.

#include <cstdint>
#include <vector>

#include "actors/messages.hpp"

namespace ecove::actors {

// packed_block itself is in messages.hpp: a buddy set carries one.

packed_block pack_block(const face_block& b);
/// Throws std::runtime_error when a stream is truncated, does not decode, or bytes are left over.
/// (meshoptimizer's decoder does not notice a count larger than what was encoded: a block's
/// counts are checked by its owner-set digest after a takeover, not here.)
face_block unpack_block(const packed_block& p);
/// The bytes unpack_block would make (from the counts alone).
std::uint64_t unpacked_bytes(const packed_block& p);
/// What a packed block holds in memory (its bytes and counts).
std::uint64_t block_bytes(const packed_block& p);

} // namespace ecove::actors
