#include "actors/token_logic.hpp"

#include <stdexcept>

namespace ecove::actors {

token_logic::token_logic(token_mode mode, std::uint32_t position, std::uint32_t ring, std::uint64_t first_frame,
                         std::uint32_t tokens)
    : mode_(mode), position_(position), ring_(ring), tokens_in_flight_(tokens), next_render_(first_frame),
      next_send_(first_frame) {
  if (ring == 0 || position >= ring) throw std::invalid_argument("token_logic: position outside the ring");
  if (tokens == 0) throw std::invalid_argument("token_logic: no token in flight");
  if (first())
    for (std::uint32_t k = 0; k < tokens; ++k) {
      tokens_.insert(first_frame + k);
      turns_.insert(first_frame + k);
    }
}

std::vector<token_action> token_logic::on_viewpoint(std::uint64_t frame) {
  viewpoints_.insert(frame);
  return try_start();
}

std::vector<token_action> token_logic::on_token(std::uint64_t frame) {
  tokens_.insert(frame);
  return try_start();
}

std::vector<token_action> token_logic::on_turn(std::uint64_t frame) {
  turns_.insert(frame);
  return try_send();
}

std::vector<token_action> token_logic::on_rendered(std::uint64_t frame) {
  if (!rendering_ || frame != next_render_) throw std::logic_error("token_logic: rendered a frame it was not told to");
  rendering_ = false;
  rendered_.insert(frame);
  ++next_render_;
  std::vector<token_action> out;
  if (mode_ == token_mode::chain) {
    out.push_back({token_action::forward_token, next_frame_for_receiver(frame)});
    out.push_back({token_action::send_image, frame});
    rendered_.erase(frame);
    ++next_send_;
  } else {
    out = try_send();
  }
  auto more = try_start();
  out.insert(out.end(), more.begin(), more.end());
  return out;
}

std::vector<token_action> token_logic::try_start() {
  std::vector<token_action> out;
  const std::uint64_t f = next_render_;
  if (rendering_ || !tokens_.count(f) || (first() && !viewpoints_.count(f))) return out;
  tokens_.erase(f);
  viewpoints_.erase(f);
  rendering_ = true;
  if (mode_ == token_mode::overlap) out.push_back({token_action::forward_token, next_frame_for_receiver(f)});
  out.push_back({token_action::render, f});
  return out;
}

std::vector<token_action> token_logic::try_send() {
  std::vector<token_action> out;
  while (rendered_.count(next_send_) && turns_.count(next_send_)) {
    const std::uint64_t f = next_send_++;
    rendered_.erase(f);
    turns_.erase(f);
    out.push_back({token_action::send_image, f});
    out.push_back({token_action::pass_turn, next_frame_for_receiver(f)});
  }
  return out;
}

} // namespace ecove::actors
