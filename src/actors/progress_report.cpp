#include "actors/progress_report.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

namespace ecove::actors {

progress_report::progress_report(std::string who, forward_fn forward, std::optional<bool> terminal)
    : who_(std::move(who)), forward_(std::move(forward)), tty_(terminal.value_or(::isatty(STDERR_FILENO) == 1)) {}

progress_report::~progress_report() { clear(); }

void progress_report::clear() {
  std::lock_guard lock(m_);
  if (line_shown_) std::cerr << "\r\033[K" << std::flush;
  line_shown_ = false;
}

void progress_report::send(double done, double elapsed) {
  if (!forward_) return;
  nlohmann::json j = {{"node", who_}, {"stage", stage_}, {"done", done}, {"elapsed_s", std::round(elapsed * 10) / 10}};
  forward_(j.dump());
}

void progress_report::operator()(std::string_view stage, double done) {
  std::lock_guard lock(m_);
  const auto now = clock::now();
  if (stage != stage_) {
    stage_ = stage;
    started_ = last_sent_ = now;
    logged_ = false;
    logged_percent_ = -1;
  }
  const double elapsed = std::chrono::duration<double>(now - started_).count();
  const int percent = static_cast<int>(std::floor(100.0 * std::clamp(done, 0.0, 1.0)));
  if (tty_) {
    std::cerr << "\r" << who_ << ": " << stage_ << " " << percent << "%\033[K" << std::flush;
    line_shown_ = true;
  } else if ((elapsed >= 1.0 || now - quiet_since_ >= std::chrono::seconds(2)) && percent != logged_percent_ &&
             (!logged_ || now - last_logged_ >= std::chrono::seconds(2) || done >= 1.0)) {
    char text[64];
    std::snprintf(text, sizeof text, " %d%% (%.1f s)", percent, elapsed);
    std::cerr << who_ << ": " << stage_ << text << std::endl;
    last_logged_ = quiet_since_ = now;
    logged_ = true;
    logged_percent_ = percent;
  }
  if (done >= 1.0 || now - last_sent_ >= std::chrono::milliseconds(250)) {
    send(done, elapsed);
    last_sent_ = now;
  }
}

} // namespace ecove::actors
