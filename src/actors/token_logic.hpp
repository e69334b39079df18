#pragma once
/// The chain-reaction frame token (thesis 3.4, step 3) as one agent sees it: CAF-free, so the
/// order it produces is tested without actors. Agents form a ring in running order; the token of
/// frame f goes 0 -> 1 -> ... -> P-1, and the last agent's token starts frame f+1 at agent 0,
/// which also needs frame f+1's viewpoint from the data server.
///
/// With K tokens in flight (runtime.tokens, 1 in the thesis) the first agent starts out holding
/// the tokens and send turns of K frames, and the last agent's token of f starts frame f+K: K
/// frames go round the ring at once, each still in ring order, so a ring whose hops are slow
/// links is not bound to one round of P hops per frame.
///
/// chain:   an agent renders when the token reaches it, then forwards the token, then sends its
///          sub-image (the thesis as written: renders are serialized).
/// overlap: the token is forwarded on receipt, so all agents render in parallel; a second
///          message, the send turn, still serializes the sends in ring order (Figure 3.5b).

#include <cstdint>
#include <set>
#include <vector>

#include "actors/modes.hpp"

namespace ecove::actors {

struct token_action {
  enum kind { render, forward_token, send_image, pass_turn } what;
  /// render / send_image: this agent's frame. forward_token / pass_turn: the frame the receiver
  /// gets (f, or f+1 when the last agent hands on to the first).
  std::uint64_t frame;
  bool operator==(const token_action&) const = default;
};

class token_logic {
public:
  /// position in [0, ring); frames start at first_frame (a ring re-formed mid-run starts at the
  /// first frame not yet written), whose token and send turn the first agent holds from the start,
  /// with those of the tokens - 1 frames after it (tokens >= 1).
  token_logic(token_mode mode, std::uint32_t position, std::uint32_t ring, std::uint64_t first_frame = 0,
              std::uint32_t tokens = 1);

  /// First agent only: the data server's viewpoint of `frame` arrived.
  std::vector<token_action> on_viewpoint(std::uint64_t frame);
  /// The token of `frame` arrived from the previous agent.
  std::vector<token_action> on_token(std::uint64_t frame);
  /// This agent finished rendering `frame` (the actor renders when told to).
  std::vector<token_action> on_rendered(std::uint64_t frame);
  /// Overlap mode: the previous agent sent `frame`'s sub-image.
  std::vector<token_action> on_turn(std::uint64_t frame);

  token_mode mode() const { return mode_; }
  bool first() const { return position_ == 0; }
  bool last() const { return position_ + 1 == ring_; }

private:
  std::vector<token_action> try_start();
  std::vector<token_action> try_send();
  std::uint64_t next_frame_for_receiver(std::uint64_t f) const { return last() ? f + tokens_in_flight_ : f; }

  token_mode mode_;
  std::uint32_t position_, ring_, tokens_in_flight_;
  std::uint64_t next_render_ = 0;     ///< the next frame this agent renders (frames go in order)
  std::uint64_t next_send_ = 0;       ///< the next frame this agent sends
  std::set<std::uint64_t> tokens_, viewpoints_, turns_, rendered_;
  bool rendering_ = false;
};

} // namespace ecove::actors
