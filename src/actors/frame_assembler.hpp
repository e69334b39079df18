#pragma once
/// The compositor's bookkeeping, CAF-free: sub-images may arrive in any order; frames leave in
/// order, each only when every owner set the data server assigned for it has delivered.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "render/encode_active_pixels.hpp"

namespace ecove::actors {

/// One agent's contribution as the assembler sees it.
struct arriving_part {
  std::uint64_t frame = 0;
  std::uint32_t peer = 0;
  std::uint32_t version = 0; ///< owner-set version the agent rendered under
  std::uint64_t digest = 0;  ///< of the owner set the agent rendered
  render::encoded_sub_image image;
  std::int64_t arrived_ns = 0;
};

enum class part_verdict { accepted, unplanned_frame, already_written, stale_version, unknown_peer, duplicate, wrong_owner_set, wrong_size };
const char* to_string(part_verdict v);

struct complete_frame {
  std::uint64_t frame = 0;
  std::vector<arriving_part> parts; ///< by peer
};

class frame_assembler {
public:
  frame_assembler(int width, int height) : width_(width), height_(height) {}

  /// Frames [first, first + count) expect one part from each peer, peer p with digests[p],
  /// rendered under owner-set `version`. A later plan overrides earlier ones where they overlap;
  /// parts already in for those frames under another version are dropped.
  void expect(std::uint64_t first, std::uint64_t count, std::vector<std::uint64_t> digests, std::uint32_t version = 0);

  part_verdict add(arriving_part part);

  /// The next frame in order once all of its parts are in; nullopt otherwise.
  std::optional<complete_frame> pop_ready();

  /// The oldest unwritten planned frame, when it has waited more than timeout_ns: its number and
  /// the peers still missing. Its wait starts at the earlier of two moments: when it became the
  /// next to write (the first call of overdue() that found it so), and its first part's arrival
  /// (which may come before, while earlier frames are still open: parts are pipelined, and a
  /// peer whose part of the frame is that late is late).
  struct overdue_frame {
    std::uint64_t frame;
    std::vector<std::uint32_t> missing;
  };
  std::optional<overdue_frame> overdue(std::int64_t now_ns, std::int64_t timeout_ns);

  std::uint64_t next_frame() const { return next_; }
  /// Frames before `frame` are written elsewhere (a standby compositor taking over, issue 16):
  /// the next to write is `frame` (never goes back).
  void start_at(std::uint64_t frame) {
    if (frame <= next_) return;
    next_ = frame;
    pending_.erase(pending_.begin(), pending_.lower_bound(frame));
    waiting_since_ = -1;
  }

private:
  struct plan {
    std::uint64_t first, count;
    std::vector<std::uint64_t> digests;
    std::uint32_t version;
  };
  const plan* plan_of(std::uint64_t frame) const;
  int width_, height_;
  std::vector<plan> plans_;
  std::map<std::uint64_t, std::map<std::uint32_t, arriving_part>> pending_;
  std::uint64_t next_ = 0;
  std::int64_t waiting_since_ = -1; ///< when next_ became the frame to write
};

/// 64-bit FNV-1a of an owner set's fragment ids (ascending): names the set in plans and parts.
std::uint64_t owner_set_digest(const std::vector<std::uint32_t>& fragments);

} // namespace ecove::actors
