#pragma once
/// Which viewpoint each frame is rendered from, CAF-free. Without a live view, frame f of N is
/// seen from yaw 360 f / N (the thesis's orbit). With one (web/web_view.hpp), viewers move the
/// camera: in shared mode there is one camera and whoever moves it last sets it; in own mode
/// every connected viewer has its camera and frames go to them in turn. The schedule turns live
/// at the first viewer_input: the compositor's node sends one (viewer 0) when its view starts.
/// Live, it still orbits until a viewer takes the camera: in shared mode the first move, in own
/// mode while a viewer is connected (issue 30: a demo nobody touches still turns).

#include <cstdint>
#include <map>
#include <string>

#include "actors/cluster_config.hpp"
#include "actors/messages.hpp"
#include "actors/modes.hpp"

namespace ecove::actors {

/// The ranges a view must lie in: yaw any finite angle (taken modulo 360), pitch within
/// +-89 degrees (the orbit's up vector flips at the poles), distance 0.5 to 100 radii.
inline constexpr double max_pitch = 89.0, min_distance = 0.5, max_distance = 100.0;

/// Empty when `v` is a view we render, else what is wrong with which field
/// ("pitch 95 is outside [-89, 89] degrees"). Not-a-number and infinities are refused.
std::string check_view(const view_spec& v);

/// The first frame's view of a run: render.yaw and pitch, at render.distance or zoomed to fit.
view_spec home_view(const cluster_config& c);

class view_schedule {
public:
  /// The orbit of `frames` frames from `home` (frames 0, a run until stopped: a degree a frame):
  /// frame f is seen from home.yaw + 360 f / frames.
  view_schedule(const view_spec& home, std::uint64_t frames) : frames_(frames), home_(home), shared_(home_) {}

  /// The view of frame `frame` (dispatched in increasing order).
  view_spec next(std::uint64_t frame);

  /// A viewer came, moved or left (viewer 0: the view started, no viewer yet). Turns the
  /// schedule live, in the input's camera mode. An input failing check_view is ignored (false).
  bool update(const viewer_input& in);

  /// A live view is served (frames then go ahead by the live window).
  bool live() const { return live_; }
  /// The viewers' cameras set the frames' views, no longer the orbit.
  bool following() const { return live_ && (mode_ == camera_mode::shared ? moved_ : !own_.empty()); }

  std::size_t viewers() const { return own_.size(); }
  const view_spec& home() const { return home_; }

private:
  bool live_ = false;
  bool moved_ = false; ///< shared mode: a viewer has moved the camera
  camera_mode mode_ = camera_mode::shared;
  std::uint64_t frames_;
  view_spec home_, shared_;
  std::map<std::uint32_t, view_spec> own_; ///< own mode: the connected viewers' cameras
  std::uint32_t last_ = 0;                 ///< own mode: the viewer the last frame was for
};

} // namespace ecove::actors
