#include "actors/bulk_transfer.hpp"

#include <algorithm>

#include "geometry/byte_io.hpp"

namespace ecove::actors {

bulk_out::bulk_out() : ids_(std::random_device{}()) {}

std::uint64_t bulk_out::start(std::uint64_t dest, std::vector<std::uint8_t> bytes, send_chunk send,
                              std::function<void(std::uint64_t)> finish) {
  std::uint64_t id = 0;
  while (id == 0 || open_.count(id)) id = ids_();
  auto& t = open_[id];
  t.dest = dest;
  t.bytes = std::move(bytes);
  t.send = std::move(send);
  t.finish = std::move(finish);
  pump(id, t);
  return id;
}

void bulk_out::pump(std::uint64_t id, transfer& t) {
  const bool was_done = t.sent == t.bytes.size() && t.sent > 0;
  while (t.sent < t.bytes.size() && t.sent - t.acked < window_bytes) {
    const std::size_t n = std::min(chunk_bytes, t.bytes.size() - t.sent);
    bulk_chunk c{id, t.bytes.size(), {t.bytes.begin() + static_cast<std::ptrdiff_t>(t.sent),
                                      t.bytes.begin() + static_cast<std::ptrdiff_t>(t.sent + n)}};
    t.sent += n;
    t.send(std::move(c));
  }
  if (!was_done && t.sent == t.bytes.size() && t.finish) {
    auto finish = std::move(t.finish);
    t.finish = nullptr;
    finish(id); // may not touch open_: the caller's reference stays valid
  }
}

void bulk_out::on_ack(const bulk_ack& ack) {
  auto i = open_.find(ack.transfer);
  if (i == open_.end()) return;
  transfer& t = i->second;
  t.acked = std::max<std::size_t>(t.acked, std::min<std::uint64_t>(ack.received, t.sent));
  if (t.acked == t.bytes.size()) {
    open_.erase(i);
    return;
  }
  pump(i->first, t);
}

void bulk_out::drop(std::uint64_t dest) {
  std::erase_if(open_, [&](const auto& kv) { return kv.second.dest == dest; });
}

std::optional<bulk_ack> bulk_in::add(const bulk_chunk& c, std::string& why) {
  const auto placed = open_.try_emplace(c.transfer); // no structured binding: clang 14 cannot capture one
  const auto i = placed.first;
  const bool fresh = placed.second;
  transfer& t = i->second;
  const auto forget = [&](std::string reason) {
    pending_ -= t.bytes.size();
    open_.erase(i);
    why = "bulk transfer " + std::to_string(c.transfer) + ": " + std::move(reason);
    return std::nullopt;
  };
  if (fresh) t.total = c.total;
  if (c.transfer == 0) return forget("transfer id 0");
  if (c.total != t.total) return forget("its total changed from " + std::to_string(t.total) + " to " + std::to_string(c.total) + " bytes");
  if (c.bytes.empty() || c.bytes.size() > bulk_out::chunk_bytes)
    return forget("a chunk of " + std::to_string(c.bytes.size()) + " bytes (expected 1.." + std::to_string(bulk_out::chunk_bytes) + ")");
  if (t.bytes.size() + c.bytes.size() > t.total)
    return forget("bytes beyond its total of " + std::to_string(t.total));
  if (pending_ + c.bytes.size() > max_pending_)
    return forget("more than " + std::to_string(max_pending_) + " bytes pending from all transfers");
  if (fresh) t.bytes.reserve(static_cast<std::size_t>(t.total));
  t.bytes.insert(t.bytes.end(), c.bytes.begin(), c.bytes.end());
  pending_ += c.bytes.size();
  return bulk_ack{c.transfer, t.bytes.size()};
}

std::optional<std::vector<std::uint8_t>> bulk_in::take(std::uint64_t id, std::string& why) {
  auto i = open_.find(id);
  if (i == open_.end()) {
    why = "bulk transfer " + std::to_string(id) + " never arrived";
    return std::nullopt;
  }
  if (i->second.bytes.size() != i->second.total) {
    why = "bulk transfer " + std::to_string(id) + " is incomplete: " + std::to_string(i->second.bytes.size()) + " of " +
          std::to_string(i->second.total) + " bytes";
    pending_ -= i->second.bytes.size();
    open_.erase(i);
    return std::nullopt;
  }
  auto out = std::move(i->second.bytes);
  pending_ -= out.size();
  open_.erase(i);
  return out;
}

namespace {

template <class... Block> std::vector<std::uint8_t> pack_all(Block&... b) {
  std::vector<std::uint8_t> out;
  bytes::writer w(out);
  (w.put_array(std::span<const std::uint8_t>(wire::pack(b))), ...);
  ((b = Block{}), ...);
  return out;
}

template <class... Block> bool unpack_all(const std::vector<std::uint8_t>& in, Block&... b) {
  bytes::reader r(in);
  std::vector<std::uint8_t> one;
  const bool ok = ((r.get_array(one) && wire::unpack(one, b)) && ...);
  return ok && r.remaining() == 0;
}

} // namespace

std::vector<std::uint8_t> take_blocks(scene_part& m) { return pack_all(m.own, m.exact_masks, m.masks); }
std::vector<std::uint8_t> take_blocks(ring_update& m) { return pack_all(m.extra, m.masks); }
std::vector<std::uint8_t> take_blocks(buddy_set& m) { return pack_all(m.block); }
bool restore_blocks(scene_part& m, const std::vector<std::uint8_t>& in) { return unpack_all(in, m.own, m.exact_masks, m.masks); }
bool restore_blocks(ring_update& m, const std::vector<std::uint8_t>& in) { return unpack_all(in, m.extra, m.masks); }
bool restore_blocks(buddy_set& m, const std::vector<std::uint8_t>& in) { return unpack_all(in, m.block); }

} // namespace ecove::actors
