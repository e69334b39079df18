// Discrete-event simulation of the gossip membership (src/actors/gossip): the same member_list
// code, N = 10 .. 10^4 members on one simulated LAN, for each message loss rate:
//   join     a new member joins through one random seed: time until every member knows it;
//   failure  one random member crashes (stops sending and receiving): time to the first
//            suspicion, the first "failed", and until every survivor holds it dead;
//   health   members declared suspect / dead while alive (false positives), over the whole run;
//   cost     bytes per member per second: steady state (before the join) and the whole run.
//
// Network model: every message takes an independent uniform delay in [--delay-min, --delay-max]
// ms (default 0.1 .. 5); UDP messages (ping, ack, ping-req, nack, gossip) are lost independently
// with the given probability; join/join_reply (push-pull, TCP in memberlist) are never lost.
// Bytes are encoded_size() plus a 28-byte IPv4+UDP header per message. Members start as a
// converged cluster (member_list::assume_alive) with random probe phases; each member's time is
// the simulated clock in whole milliseconds; it is ticked exactly at its next_deadline().
//
// A run stops early when over 1% of the members (at least 5) have been declared dead while alive
// (congestive collapse); larger N at the same loss rate are then skipped unless --no-skip.
//
//   build/bench/gossip_sim/ecove_bench_gossip [--nodes 10,30,...] [--loss 0,5,10,20]
//       [--profile lan|fast] [--repeats R] [--seed S] [--no-skip] [--json FILE]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <queue>
#include <random>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "actors/gossip/membership.hpp"
#include "bench_util.hpp"

using namespace ecove;
using namespace ecove::gossip;

namespace {

constexpr std::size_t ip_udp_header = 28;
constexpr double nan = std::numeric_limits<double>::quiet_NaN();

struct run_result {
  double join_ms = nan;            ///< until every member knows the joiner (nan: not within the cap)
  double joiner_knows_ms = nan;    ///< until the joiner knows every member
  double suspect_first_ms = nan, detect_first_ms = nan, detect_all_ms = nan;
  std::size_t false_suspicions = 0; ///< distinct (member, incarnation) suspected while alive
  std::size_t false_deaths = 0;     ///< distinct alive members declared dead by someone
  std::size_t false_death_events = 0;
  double bytes_steady = 0, bytes_run = 0; ///< per member per second
  double sim_s = 0, node_minutes = 0;
  bool collapsed = false; ///< stopped: over 1% of the members (at least 5) were declared dead while alive
};

class simulator {
public:
  simulator(std::size_t n, double loss, const options& opt, double delay_min_ms, double delay_max_ms, std::uint64_t seed)
      : n_(n), loss_(loss), opt_(opt), rng_(seed), delay_(delay_min_ms * 1000, delay_max_ms * 1000) {
    nodes_.reserve(n + 1);
    std::vector<node_id> ids(n);
    for (std::size_t i = 0; i < n; ++i) ids[i] = i + 1;
    for (std::size_t i = 0; i < n; ++i) {
      nodes_.push_back(std::make_unique<member_list>(ids[i], opt, rng_()));
      nodes_.back()->assume_alive(ids, 0);
    }
    down_.assign(n + 1, 0);
    tick_at_.assign(n + 1, -1);
    for (std::size_t i = 0; i < n; ++i) schedule(i, 0);
  }

  run_result run() {
    run_result r;
    const time_ms period = opt_.probe_interval;
    // Warm-up, then a steady-state window for the idle cost.
    auto finish = [&] {
      r.false_suspicions = false_suspicions_.size();
      r.false_deaths = false_dead_.size();
      r.false_death_events = false_death_events_;
      r.sim_s = seconds(now_);
      r.bytes_run = static_cast<double>(bytes_) / static_cast<double>(n_) / r.sim_s;
      r.node_minutes = static_cast<double>(n_) * r.sim_s / 60.0;
      r.collapsed = collapsed();
      return r;
    };
    run_until(us(3 * period), [&] { return collapsed(); });
    const std::size_t b0 = bytes_;
    const std::int64_t steady_from = now_;
    run_until(us(8 * period), [&] { return collapsed(); });
    r.bytes_steady = static_cast<double>(bytes_ - b0) / static_cast<double>(n_) / seconds(now_ - steady_from);
    if (collapsed()) return finish();

    // Join: member n + 1 through a random seed.
    const std::int64_t t_join = now_;
    joiner_ = static_cast<node_id>(n_ + 1);
    nodes_.push_back(std::make_unique<member_list>(joiner_, opt_, rng_()));
    nodes_.back()->join(1 + rng_() % n_, ms(now_));
    schedule(n_, now_);
    const std::int64_t join_cap = t_join + us(60 * period + push_pull_scale(opt_.push_pull_interval, n_));
    run_until(join_cap, [&] { return (knows_joiner_.size() == n_ && joiner_knows_ == n_) || collapsed(); });
    if (knows_joiner_.size() == n_) r.join_ms = (t_knows_all_ - t_join) / 1000.0;
    if (joiner_knows_ == n_) r.joiner_knows_ms = (t_joiner_knows_ - t_join) / 1000.0;
    if (collapsed()) return finish();

    // Failure: a random member other than the joiner crashes.
    run_until(now_ + us(2 * period));
    victim_ = 1 + rng_() % n_;
    down_[victim_ - 1] = 1;
    t_crash_ = now_;
    const std::size_t survivors = n_; // n + 1 members, one down
    const time_ms max_suspicion = opt_.suspicion_max_timeout_mult * suspicion_timeout(opt_.suspicion_mult, n_ + 1, period);
    run_until(t_crash_ + us(max_suspicion + 60 * period), [&] { return sees_dead_.size() == survivors || collapsed(); });
    if (!collapsed()) {
      if (first_suspect_ >= 0) r.suspect_first_ms = (first_suspect_ - t_crash_) / 1000.0;
      if (first_dead_ >= 0) r.detect_first_ms = (first_dead_ - t_crash_) / 1000.0;
      if (sees_dead_.size() == survivors) r.detect_all_ms = (t_all_dead_ - t_crash_) / 1000.0;
    }
    return finish();
  }

  /// Congestive collapse: false suspicions outrun the gossip capacity, refutations come too late,
  /// and deaths feed more gossip. Measuring times in that state says nothing, so the run stops.
  bool collapsed() const { return false_dead_.size() > std::max<std::size_t>(5, n_ / 100); }

  std::size_t deliveries() const { return deliveries_; }

private:
  struct ev {
    std::int64_t t;      ///< microseconds
    std::uint64_t order; ///< FIFO among equal times
    std::uint32_t node;  ///< index of the receiver / ticked member
    std::uint32_t slot;  ///< message slot, or tick_slot
    bool operator>(const ev& o) const { return t != o.t ? t > o.t : order > o.order; }
  };
  static constexpr std::uint32_t tick_slot = UINT32_MAX;

  static std::int64_t us(time_ms t) { return t * 1000; }
  static time_ms ms(std::int64_t t_us) { return t_us / 1000; }
  static double seconds(std::int64_t t_us) { return static_cast<double>(t_us) / 1e6; }

  void schedule(std::size_t i, std::int64_t t) {
    if (tick_at_[i] >= now_ && tick_at_[i] <= t) return; // an earlier tick is already due
    tick_at_[i] = t;
    queue_.push({t, order_++, static_cast<std::uint32_t>(i), tick_slot});
  }
  void reschedule(std::size_t i) {
    const time_ms d = nodes_[i]->next_deadline();
    if (d == std::numeric_limits<time_ms>::max()) return;
    schedule(i, std::max(us(d), now_ + (us(d) <= now_ ? 1000 : 0)));
  }

  void post(std::vector<outgoing>&& outs) {
    for (auto& o : outs) {
      bytes_ += encoded_size(o.msg) + ip_udp_header;
      const bool tcp = o.msg.type == message_type::join || o.msg.type == message_type::join_reply;
      if (!tcp && loss_ > 0 && unit_(rng_) < loss_) continue;
      if (o.to == 0 || o.to > nodes_.size()) continue;
      std::uint32_t slot;
      if (!free_.empty()) {
        slot = free_.back();
        free_.pop_back();
        slots_[slot] = std::move(o.msg);
      } else {
        slot = static_cast<std::uint32_t>(slots_.size());
        slots_.push_back(std::move(o.msg));
      }
      const auto d = static_cast<std::int64_t>(delay_(rng_));
      queue_.push({now_ + std::max<std::int64_t>(1, d), order_++, static_cast<std::uint32_t>(o.to - 1), slot});
    }
  }

  void observe(std::size_t i) {
    const node_id observer = i + 1;
    for (const event& e : nodes_[i]->take_events()) {
      const bool subject_down = e.node == victim_ && now_ >= t_crash_ && victim_ != 0;
      switch (e.what) {
      case event::joined:
      case event::alive:
        if (e.node == joiner_ && observer != joiner_ && knows_joiner_.insert(observer).second && knows_joiner_.size() == n_)
          t_knows_all_ = now_;
        if (observer == joiner_ && e.what == event::joined && ++joiner_knows_ == n_) t_joiner_knows_ = now_;
        break;
      case event::suspected:
        if (subject_down) {
          if (first_suspect_ < 0) first_suspect_ = now_;
        } else {
          false_suspicions_.insert(e.node * 0x100000000ull + e.incarnation);
        }
        break;
      case event::failed:
        if (subject_down) {
          if (first_dead_ < 0) first_dead_ = now_;
          if (sees_dead_.insert(observer).second && sees_dead_.size() == n_) t_all_dead_ = now_;
        } else {
          false_dead_.insert(e.node);
          ++false_death_events_;
        }
        break;
      default: break;
      }
    }
  }

  template <class Stop> void run_until(std::int64_t t_end, Stop stop) {
    while (!queue_.empty() && queue_.top().t <= t_end) {
      const ev e = queue_.top();
      queue_.pop();
      now_ = e.t;
      const std::size_t i = e.node;
      if (e.slot == tick_slot) {
        if (tick_at_[i] != e.t || down_[i]) continue; // superseded, or crashed
        tick_at_[i] = -1;
        post(nodes_[i]->tick(ms(now_)));
      } else {
        message m = std::move(slots_[e.slot]);
        free_.push_back(e.slot);
        if (down_[i]) continue;
        ++deliveries_;
        post(nodes_[i]->receive(m, ms(now_)));
      }
      observe(i);
      reschedule(i);
      if (stop()) return;
    }
    now_ = std::max(now_, t_end);
  }
  void run_until(std::int64_t t_end) {
    run_until(t_end, [] { return false; });
  }

  std::size_t n_;
  double loss_;
  options opt_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> delay_, unit_{0.0, 1.0};
  std::vector<std::unique_ptr<member_list>> nodes_;
  std::vector<char> down_;
  std::vector<std::int64_t> tick_at_; ///< the tick event that counts, per member (-1: none)
  std::priority_queue<ev, std::vector<ev>, std::greater<>> queue_;
  std::vector<message> slots_;
  std::vector<std::uint32_t> free_;
  std::uint64_t order_ = 0;
  std::int64_t now_ = 0;
  std::size_t bytes_ = 0, deliveries_ = 0;

  node_id joiner_ = 0, victim_ = 0;
  std::unordered_set<node_id> knows_joiner_, sees_dead_, false_dead_;
  std::unordered_set<std::uint64_t> false_suspicions_;
  std::size_t joiner_knows_ = 0, false_death_events_ = 0;
  std::int64_t t_knows_all_ = -1, t_joiner_knows_ = -1, t_crash_ = -1, first_suspect_ = -1, first_dead_ = -1, t_all_dead_ = -1;
};

double median_of(const std::vector<run_result>& rs, double run_result::*f) {
  std::vector<double> v;
  for (const auto& r : rs)
    if (!std::isnan(r.*f)) v.push_back(r.*f);
  return v.empty() ? nan : bench::median(v);
}
double max_of(const std::vector<run_result>& rs, double run_result::*f) {
  double m = nan;
  for (const auto& r : rs)
    if (!std::isnan(r.*f)) m = std::isnan(m) ? r.*f : std::max(m, r.*f);
  return m;
}
nlohmann::json num(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(std::round(v * 1000) / 1000); }

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"Discrete-event simulation of the SWIM/Lifeguard membership (src/actors/gossip)"};
  std::string nodes_list = "10,30,100,300,1000,3000,10000", loss_list = "0,5,10,20", profile = "lan", json_file;
  std::uint64_t seed = 1;
  int repeats = 0;
  bool no_skip = false;
  double delay_min = 0.1, delay_max = 5.0;
  app.add_option("--nodes", nodes_list, "cluster sizes, comma-separated");
  app.add_option("--loss", loss_list, "message loss rates in percent, comma-separated");
  app.add_option("--profile", profile, "lan (memberlist's defaults) or fast")->check(CLI::IsMember({"lan", "fast"}));
  app.add_option("--repeats", repeats, "runs per point (default: 5 up to N = 100, 3 at 300, 2 at 1000, then 1)");
  app.add_option("--seed", seed, "base seed");
  app.add_option("--delay-min", delay_min, "per-message delay, uniform from (ms)");
  app.add_option("--delay-max", delay_max, "per-message delay, uniform to (ms)");
  int confirmations = -2;
  app.add_option("--confirmations", confirmations,
                 "Lifeguard's k, independent accusers that bring a suspicion to its minimum (default: the profile's; -1: "
                 "suspicion_mult - 2)");
  app.add_option("--json", json_file, "write the results here");
  app.add_flag("--no-skip", no_skip, "also run sizes above one that collapsed at the same loss rate (minutes each at N = 10^4)");
  CLI11_PARSE(app, argc, argv);

  options opt = profile == "fast" ? options::fast() : options::lan();
  if (confirmations >= -1) opt.suspicion_confirmations = confirmations;
  std::vector<std::size_t> sizes;
  std::vector<double> losses;
  for (const auto& s : bench::split_list(nodes_list)) sizes.push_back(std::stoul(s));
  std::sort(sizes.begin(), sizes.end());
  // The gossip a false suspicion costs grows with N, a member's capacity to send it does not: a
  // loss rate that collapsed at some N collapses at every larger N, so by default those are skipped.
  std::vector<std::size_t> collapsed_at(bench::split_list(loss_list).size(), 0);
  for (const auto& s : bench::split_list(loss_list)) losses.push_back(std::stod(s) / 100.0);

  nlohmann::json rows = nlohmann::json::array();
  std::printf("profile %s: probe %lld ms (timeout %lld), suspicion mult %d (max x%d, k %d), retransmit mult %d, gossip %lld ms x %d; "
              "delay U(%.2f, %.2f) ms\n",
              profile.c_str(), static_cast<long long>(opt.probe_interval), static_cast<long long>(opt.probe_timeout), opt.suspicion_mult,
              opt.suspicion_max_timeout_mult, opt.suspicion_confirmations >= 0 ? opt.suspicion_confirmations : opt.suspicion_mult - 2,
              opt.retransmit_mult, static_cast<long long>(opt.gossip_interval), opt.gossip_nodes, delay_min,
              delay_max);
  std::printf("%6s %5s %4s | %9s %7s %7s | %9s %9s %9s | %8s %6s %5s | %9s %9s | %6s\n", "N", "loss", "runs", "join ms", "periods",
              "rounds", "suspect s", "detect s", "all s", "false/nm", "deaths", "coll.", "B/node/s", "B/n/s run", "wall s");
  for (std::size_t n : sizes) {
    const int reps = repeats > 0 ? repeats : n <= 100 ? 5 : n <= 300 ? 3 : n <= 1000 ? 2 : 1;
    for (std::size_t li = 0; li < losses.size(); ++li) {
      const double loss = losses[li];
      if (collapsed_at[li] && !no_skip) {
        std::printf("%6zu %4.0f%%    - | skipped: collapsed at N = %zu (--no-skip runs it)\n", n, loss * 100, collapsed_at[li]);
        rows.push_back({{"nodes", n}, {"loss", loss}, {"runs", 0}, {"skipped_collapsed_at", collapsed_at[li]}});
        continue;
      }
      const auto t0 = std::chrono::steady_clock::now();
      std::vector<run_result> rs;
      for (int rep = 0; rep < reps; ++rep) {
        simulator sim(n, loss, opt, delay_min, delay_max, seed * 1000003 + n * 101 + static_cast<std::uint64_t>(loss * 1000) * 7 + rep);
        rs.push_back(sim.run());
      }
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::size_t false_susp = 0, false_deaths = 0, false_death_events = 0, joined = 0, detected = 0, collapsed = 0;
      double node_minutes = 0;
      for (const auto& r : rs) {
        false_susp += r.false_suspicions;
        false_deaths += r.false_deaths;
        false_death_events += r.false_death_events;
        node_minutes += r.node_minutes;
        joined += !std::isnan(r.join_ms);
        detected += !std::isnan(r.detect_all_ms);
        collapsed += r.collapsed;
      }
      if (collapsed > 0 && !collapsed_at[li]) collapsed_at[li] = n;
      const double join_ms = median_of(rs, &run_result::join_ms);
      const double per_nm = static_cast<double>(false_susp) / node_minutes;
      std::printf("%6zu %4.0f%% %4d | %9.0f %7.2f %7.1f | %9.2f %9.2f %9.2f | %8.4f %6zu %5zu | %9.0f %9.0f | %6.1f\n", n, loss * 100, reps,
                  join_ms, join_ms / static_cast<double>(opt.probe_interval), join_ms / static_cast<double>(opt.gossip_interval),
                  median_of(rs, &run_result::suspect_first_ms) / 1000, median_of(rs, &run_result::detect_first_ms) / 1000,
                  median_of(rs, &run_result::detect_all_ms) / 1000, per_nm, false_deaths, collapsed, median_of(rs, &run_result::bytes_steady),
                  median_of(rs, &run_result::bytes_run), wall);
      std::fflush(stdout);
      rows.push_back({
          {"nodes", n},
          {"loss", loss},
          {"runs", reps},
          {"collapsed_runs", collapsed},
          {"join_converged_runs", joined},
          {"join_ms", num(join_ms)},
          {"join_ms_max", num(max_of(rs, &run_result::join_ms))},
          {"join_periods", num(join_ms / static_cast<double>(opt.probe_interval))},
          {"join_gossip_rounds", num(join_ms / static_cast<double>(opt.gossip_interval))},
          {"joiner_knows_all_ms", num(median_of(rs, &run_result::joiner_knows_ms))},
          {"detected_runs", detected},
          {"suspect_first_ms", num(median_of(rs, &run_result::suspect_first_ms))},
          {"detect_first_ms", num(median_of(rs, &run_result::detect_first_ms))},
          {"detect_all_ms", num(median_of(rs, &run_result::detect_all_ms))},
          {"detect_all_ms_max", num(max_of(rs, &run_result::detect_all_ms))},
          {"min_suspicion_ms", suspicion_timeout(opt.suspicion_mult, n + 1, opt.probe_interval)},
          {"false_suspicions", false_susp},
          {"false_suspicions_per_node_minute", num(per_nm)},
          {"false_deaths", false_deaths},
          {"false_death_events", false_death_events},
          {"bytes_per_node_s_steady", num(median_of(rs, &run_result::bytes_steady))},
          {"bytes_per_node_s_run", num(median_of(rs, &run_result::bytes_run))},
          {"sim_s", num(median_of(rs, &run_result::sim_s))},
          {"wall_s", num(wall)},
      });
    }
  }
  if (!json_file.empty()) {
    nlohmann::json out = {
        {"profile", profile},
        {"delay_ms", {delay_min, delay_max}},
        {"options",
         {{"probe_interval_ms", opt.probe_interval},
          {"probe_timeout_ms", opt.probe_timeout},
          {"indirect_checks", opt.indirect_checks},
          {"suspicion_mult", opt.suspicion_mult},
          {"suspicion_max_timeout_mult", opt.suspicion_max_timeout_mult},
          {"retransmit_mult", opt.retransmit_mult},
          {"gossip_interval_ms", opt.gossip_interval},
          {"gossip_nodes", opt.gossip_nodes},
          {"push_pull_interval_ms", opt.push_pull_interval}}},
        {"seed", seed},
        {"rows", rows},
    };
    if (!bench::write_json(json_file, out)) return 1;
    std::printf("wrote %s\n", json_file.c_str());
  }
  return 0;
}
