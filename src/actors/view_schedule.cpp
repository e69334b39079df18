#include "actors/view_schedule.hpp"

#include <cmath>
#include <cstdio>

namespace ecove::actors {

std::string check_view(const view_spec& v) {
  char why[160];
  if (!std::isfinite(v.yaw) || std::abs(v.yaw) > 1e9) {
    std::snprintf(why, sizeof why, "yaw %g is not a finite angle within 1e9 degrees", v.yaw);
    return why;
  }
  if (!(v.pitch >= -max_pitch && v.pitch <= max_pitch)) {
    std::snprintf(why, sizeof why, "pitch %g is outside [%g, %g] degrees", v.pitch, -max_pitch, max_pitch);
    return why;
  }
  if (!(v.distance >= min_distance && v.distance <= max_distance)) {
    std::snprintf(why, sizeof why, "distance %g is outside [%g, %g] radii", v.distance, min_distance, max_distance);
    return why;
  }
  return {};
}

view_spec home_view(const cluster_config& c) {
  view_spec v;
  v.yaw = c.yaw;
  v.pitch = c.pitch;
  v.distance = c.view_distance();
  return v;
}

view_spec view_schedule::next(std::uint64_t frame) {
  if (!following()) {
    view_spec v = home_;
    v.yaw = home_.yaw + 360.0 * double(frame) / double(frames_ ? frames_ : 360);
    return v;
  }
  if (mode_ == camera_mode::shared) return shared_;
  // Round robin in viewer order: the first viewer after the last one served.
  auto it = own_.upper_bound(last_);
  if (it == own_.end()) it = own_.begin();
  last_ = it->first;
  return it->second;
}

bool view_schedule::update(const viewer_input& in) {
  live_ = true;
  mode_ = in.mode;
  if (in.view.viewer == 0) return true;
  if (!in.connected) {
    own_.erase(in.view.viewer);
    return true;
  }
  if (!check_view(in.view).empty()) return false;
  view_spec v = in.view;
  v.yaw = std::fmod(v.yaw, 360.0);
  if (mode_ == camera_mode::shared) {
    if (v.input > 0) { // a viewer that only connected does not move the others' view
      shared_ = v;
      moved_ = true;
    }
  } else {
    own_[v.viewer] = v;
  }
  return true;
}

} // namespace ecove::actors
