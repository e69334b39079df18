#pragma once
/// Progress of the long stages before the first frame (loading, partitioning, mask proxies),
/// for whoever watches: on a terminal one line rewritten in place; in a log (stderr not a
/// terminal) a line once a stage has run for a second, then every 2 s, and for a run of short
/// stages a line whenever the log has been silent for 2 s; and, to the live view, every report
/// as JSON {"node", "stage", "done", "elapsed_s"} at most 4 times a second, and each stage's end.
/// Setup under 2 s in stages under a second each leaves nothing in a log.

#include <chrono>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

namespace ecove::actors {

class progress_report {
public:
  using forward_fn = std::function<void(std::string json)>;
  /// `who` starts every line ("data server"); `forward` may be empty. `terminal`: whether
  /// stderr is one (default: isatty).
  explicit progress_report(std::string who, forward_fn forward = {}, std::optional<bool> terminal = {});
  ~progress_report(); ///< clears the terminal's line
  /// `done` in [0, 1] of `stage` (a new name starts a new stage). Thread-safe.
  void operator()(std::string_view stage, double done);
  /// The terminal's line cleared (before other output); reports may follow.
  void clear();

private:
  using clock = std::chrono::steady_clock;
  void send(double done, double elapsed);
  std::mutex m_;
  std::string who_, stage_;
  forward_fn forward_;
  bool tty_;
  bool line_shown_ = false;
  bool logged_ = false; ///< this stage has a line in the log
  int logged_percent_ = -1;
  clock::time_point started_{}, last_logged_{}, last_sent_{};
  clock::time_point quiet_since_ = clock::now(); ///< the log's last line from this report, or its start
};

} // namespace ecove::actors
