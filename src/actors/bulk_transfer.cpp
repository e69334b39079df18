#include "actors/bulk_transfer.hpp"

#include <algorithm>
#include <chrono>
#include <utility>
#include <cstdlib>

#include <unistd.h>

#include "geometry/byte_io.hpp"
#include "geometry/release_memory.hpp"

namespace ecove::actors {

std::size_t transfer_limit_bytes() {
  if (const char* v = std::getenv("ECOVE_MAX_TRANSFER_BYTES"); v && *v) { // a node's own cap, and the tests'
    char* end = nullptr;
    const unsigned long long n = std::strtoull(v, &end, 10);
    if (*end == '\0' && n > 0) return static_cast<std::size_t>(n);
  }
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  const std::size_t floor = std::size_t{256} << 20;
  if (pages <= 0 || page <= 0) return floor;
  return std::max(floor, static_cast<std::size_t>(pages) / 4 * 3 * static_cast<std::size_t>(page));
}

bulk_out::bulk_out(std::function<double()> now_ms) : ids_(std::random_device{}()), now_(std::move(now_ms)) {
  if (!now_)
    now_ = [] {
      return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
    };
}

std::uint64_t bulk_out::add(std::uint64_t dest, send_chunk send, std::function<void(std::uint64_t)> finish) {
  std::uint64_t id = 0;
  while (id == 0 || open_.count(id)) id = ids_();
  auto& t = open_[id];
  t.dest = dest;
  t.send = std::move(send);
  t.finish = std::move(finish);
  waiting_[dest].push_back(id);
  return id;
}

std::uint64_t bulk_out::start(std::uint64_t dest, std::vector<std::uint8_t> bytes, send_chunk send,
                              std::function<void(std::uint64_t)> finish) {
  const std::uint64_t id = add(dest, std::move(send), std::move(finish));
  transfer& t = open_.at(id);
  t.bytes = std::move(bytes);
  t.total = t.bytes.size();
  pump();
  return id;
}

std::uint64_t bulk_out::start_made(std::uint64_t dest, std::function<std::vector<std::uint8_t>()> make, send_chunk send,
                                   std::function<void(std::uint64_t)> finish) {
  const std::uint64_t id = add(dest, std::move(send), std::move(finish));
  transfer& t = open_.at(id);
  t.make = std::move(make);
  t.made = false;
  made_order_.push_back(id);
  launch();
  pump();
  return id;
}

void bulk_out::launch() {
  for (std::size_t k = 0; k < std::min<std::size_t>(2, made_order_.size()); ++k) {
    transfer& t = open_.at(made_order_[k]);
    if (t.make) t.making = std::async(std::launch::async, std::exchange(t.make, {}));
  }
}

std::size_t bulk_out::in_flight() const {
  std::size_t n = 0;
  for (const auto& kv : open_) n += kv.second.sent - kv.second.acked;
  return n;
}

std::size_t bulk_out::chunk() const { return std::clamp(window_ / 4, min_chunk_bytes, chunk_bytes); }

// One chunk of each destination's oldest transfer not yet all sent, in turn, while the window
// has room (and always one when nothing is in flight, so a window smaller than a chunk still
// moves). A transfer's finish runs once its last chunk is out (an empty one's at its turn):
// one destination's messages leave in the order they were started.
void bulk_out::pump() {
  std::size_t flying = in_flight();
  const std::size_t size = chunk();
  std::vector<std::uint64_t> dests;
  for (bool progress = true; progress;) {
    progress = false;
    dests.clear();
    for (const auto& kv : waiting_) dests.push_back(kv.first);
    std::rotate(dests.begin(), std::upper_bound(dests.begin(), dests.end(), last_dest_), dests.end());
    for (const std::uint64_t dest : dests) {
      auto& queue = waiting_[dest];
      if (queue.empty()) continue;
      const std::uint64_t id = queue.front();
      transfer& t = open_.at(id);
      if (!t.made) { // start_made's go one at a time, in order: waits for its bytes at its turn
        if (made_order_.front() != id) continue;
        t.bytes = t.making.get(); // rethrows what make threw
        t.total = t.bytes.size();
        t.made = true;
      }
      if (t.sent < t.total) {
        const std::size_t n = std::min(size, t.total - t.sent);
        if (flying > 0 && flying + n > window_) continue;
        bulk_chunk c{id, t.total, {t.bytes.begin() + static_cast<std::ptrdiff_t>(t.sent),
                                   t.bytes.begin() + static_cast<std::ptrdiff_t>(t.sent + n)}};
        t.sent += n;
        flying += n;
        t.marks.emplace_back(t.sent, now_());
        t.send(std::move(c));
        last_dest_ = dest;
      }
      progress = true;
      if (t.sent == t.total) {
        queue.pop_front();
        geometry::release(t.bytes); // sent: only the acknowledgements are left
        if (!made_order_.empty() && made_order_.front() == id) {
          made_order_.pop_front();
          launch(); // the one after the next, made while the next sends
        }
        auto finish = std::move(t.finish);
        if (t.total == 0) open_.erase(id); // nothing to acknowledge
        if (finish) finish(id);            // may not touch this bulk_out
      }
    }
  }
  std::erase_if(waiting_, [](const auto& kv) { return kv.second.empty(); });
}

bool bulk_out::sending_to(std::uint64_t dest) const {
  const auto i = waiting_.find(dest);
  return i != waiting_.end() && !i->second.empty();
}

void bulk_out::on_ack(const bulk_ack& ack) {
  auto i = open_.find(ack.transfer);
  if (i == open_.end()) return;
  transfer& t = i->second;
  const std::size_t received = std::min<std::uint64_t>(ack.received, t.sent);
  if (received > t.acked) {
    const double now = now_();
    double sent_at = -1.0;
    while (!t.marks.empty() && t.marks.front().first <= received) {
      sent_at = t.marks.front().second;
      t.marks.pop_front();
    }
    const std::size_t newly = received - t.acked;
    t.acked = received;
    if (sent_at >= 0.0) {
      const double rtt = now - sent_at;
      if (min_rtt_ < 0.0 || rtt < min_rtt_) min_rtt_ = rtt;
      recent_.push_back(rtt);
      if (recent_.size() > delay_filter) recent_.pop_front();
      const double current = *std::min_element(recent_.begin(), recent_.end());
      const double queued = current - min_rtt_;
      // Allowed queueing: the target, or one base round trip where that is longer: a lost
      // segment holds its stream's acks up by about a round trip, not a queue to back off from
      // (at 50 ms each way and 0.5% loss, 20 ms cut the window all the time: 165 s to the
      // dragon's first frame instead of 49).
      const double target = std::max(target_delay_ms, min_rtt_);
      if (queued > target) {
        if (now - last_cut_ > current) { // once a round trip
          window_ = std::max(min_chunk_bytes, window_ / 2);
          last_cut_ = now;
          slow_start_ = false;
        }
      } else {
        // Doubling each round trip until the queue reaches half the target or the first cut,
        // then one chunk a round trip (LEDBAT's additive increase): doubling up to the target
        // overshoots it by a whole window.
        if (queued > target / 2) slow_start_ = false;
        const double gain = (target - queued) / target; // 1 when nothing queues
        const double step = slow_start_ ? double(newly) : double(newly) * double(chunk()) / double(window_);
        window_ = std::min(max_window_bytes, window_ + static_cast<std::size_t>(gain * step));
      }
    }
  }
  if (t.acked == t.total) open_.erase(i);
  pump();
}

void bulk_out::drop(std::uint64_t dest) {
  std::erase_if(made_order_, [&](std::uint64_t id) { return open_.at(id).dest == dest; });
  std::erase_if(open_, [&](const auto& kv) { return kv.second.dest == dest; }); // waits for one being made
  waiting_.erase(dest);
  launch();
  pump(); // the window they held is free
}

std::optional<bulk_ack> bulk_in::add(const bulk_chunk& c, std::string& why, std::uint64_t from) {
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
  if (fresh) t.total = c.total, t.from = from;
  if (c.transfer == 0) return forget("transfer id 0");
  if (t.from != from) return forget("its id is another sender's transfer");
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

void bulk_in::drop(std::uint64_t from) {
  std::erase_if(open_, [&](const auto& kv) {
    if (kv.second.from != from) return false;
    pending_ -= kv.second.bytes.size();
    return true;
  });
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

// Each block as a byte array (u64 count, then wire::pack's bytes), written in place: one
// allocation for the whole part, no block packed apart and copied in (x16: 130 MB a part).
template <class... Block> std::vector<std::uint8_t> pack_all(Block&... b) {
  std::vector<std::uint8_t> out;
  out.reserve(((sizeof(std::uint64_t) + wire::packed_size(b)) + ...));
  bytes::writer w(out);
  const auto one = [&](auto& block) {
    w.put(static_cast<std::uint64_t>(wire::packed_size(block)));
    wire::put(w, block);
    block = {}; // freed as soon as written
  };
  (one(b), ...);
  return out;
}

// Each block decoded from its span of `in` (no copy of the span first).
template <class... Block> bool unpack_all(const std::vector<std::uint8_t>& in, Block&... b) {
  bytes::reader r(in);
  const auto one = [&](auto& block) {
    const auto n = r.get<std::uint64_t>();
    if (!r.ok() || n > r.remaining()) return false;
    return wire::unpack(r.get_bytes(static_cast<std::size_t>(n)), block);
  };
  const bool ok = (one(b) && ...);
  return ok && r.remaining() == 0;
}

} // namespace

std::vector<std::uint8_t> take_blocks(scene_part& m) { return pack_all(m.own, m.exact_masks, m.masks); }
std::vector<std::uint8_t> take_blocks(ring_update& m) { return pack_all(m.extra, m.masks); }
std::vector<std::uint8_t> take_blocks(buddy_set& m) { return std::exchange(m.block.bytes, {}); } // already packed
bool restore_blocks(scene_part& m, const std::vector<std::uint8_t>& in) { return unpack_all(in, m.own, m.exact_masks, m.masks); }
bool restore_blocks(ring_update& m, const std::vector<std::uint8_t>& in) { return unpack_all(in, m.extra, m.masks); }
bool restore_blocks(buddy_set& m, const std::vector<std::uint8_t>& in) { return restore_blocks(m, std::vector(in)); }
// The streams are decoded (and checked) only when the set is taken over.
bool restore_blocks(buddy_set& m, std::vector<std::uint8_t>&& in) {
  m.block.bytes = std::move(in);
  return true;
}

} // namespace ecove::actors
