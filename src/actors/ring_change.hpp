#pragma once
/// What the data server decides when agents die (thesis 3.4, step 4), CAF-free: each dead
/// agent's owner set goes to the nearest live agent before it in running order. That agent
/// watched it and holds its set as its buddy set, so it renders it from the next frame on with no
/// data from the data server; only when that watcher died too (two adjacent agents lost) does the
/// data server send the set from its own copy.

#include <cstdint>
#include <vector>

#include "actors/scene_slicer.hpp"

namespace ecove::actors {

struct takeover {
  std::vector<std::uint32_t> survivors; ///< old positions, in running order: new position i is survivors[i]
  std::vector<std::uint8_t> takes_buddy; ///< per new position: merge the buddy set it holds into its own
  std::vector<std::vector<std::uint32_t>> from_data_server; ///< per new position: old positions whose sets the data server sends
};

/// alive: per old position. buddy_sets_current: every agent holds its buddy's set of the current
/// version (false while a ring is still forming: then every set moves from the data server).
/// Empty survivors when nobody is left.
takeover plan_takeover(const std::vector<std::uint8_t>& alive, bool buddy_sets_current);

/// The owner plan after a takeover: each survivor's set joined with the sets it takes (faces and
/// fragments ascending), digests recomputed.
owner_plan plan_after_takeover(const owner_plan& before, const takeover& t);

/// A block holding the faces of both (ascending global order), vertices shared where both have
/// them. Normals are kept when both blocks carry them.
face_block merge_blocks(const face_block& a, const face_block& b);

/// `b` without the given faces (ascending) and the vertices only they used.
face_block remove_faces(const face_block& b, const std::vector<std::uint32_t>& faces);

/// `m` without the masks of the given fragments.
mask_block remove_fragments(const mask_block& m, const std::vector<std::uint32_t>& fragments);

} // namespace ecove::actors
