#pragma once
/// --yaw --pitch --distance --fov --up: the camera's command-line overrides, the same on every
/// command that renders (render, cluster, node), each naming the config key it overrides.

#include <optional>

#include <CLI/CLI.hpp>

#include "actors/cluster_config.hpp"
#include "app/enum_option.hpp"
#include "render/camera.hpp"

namespace ecove::app {

struct camera_overrides {
  std::optional<double> yaw, pitch, distance, fov;
  std::optional<render::up_axis> up;

  /// `defaults`: the values shown in --help (the config's, before any file).
  void add_to(CLI::App& cmd, const actors::cluster_config& defaults = {}) {
    const auto shown = [](double v) { return CLI::detail::to_string(v); };
    cmd.add_option("--yaw", yaw, "render.yaw: degrees about the up axis of the first frame (frame f of N: yaw + 360 f / N)")
        ->check(CLI::Range(-1e9, 1e9))
        ->default_str(shown(defaults.yaw));
    cmd.add_option("--pitch", pitch, "render.pitch: camera elevation towards the up axis, degrees")
        ->check(CLI::Range(-89.0, 89.0))
        ->default_str(shown(defaults.pitch));
    cmd.add_option("--distance", distance,
                   "render.distance: eye to the model's centre in radii of its bounding sphere (0: zoom to fit, the whole "
                   "sphere in view with 3% of the image free at each edge)")
        ->check(CLI::Validator(
            [](std::string& text) -> std::string {
              double v = -1.0;
              if (!CLI::detail::lexical_cast(text, v) || !(v == 0.0 || (v >= 0.5 && v <= 100.0)))
                return "expected radii in [0.5, 100], or 0 to zoom to fit, got " + text;
              return {};
            },
            "0 or 0.5..100"))
        ->default_str(shown(defaults.distance));
    cmd.add_option("--fov", fov, "render.fov: vertical field of view, degrees")
        ->check(CLI::Range(render::min_fov, render::max_fov))
        ->default_str(shown(defaults.fov));
    add_enum_option(&cmd, "--up", up, "render.up: the axis that points up in every frame (+z for most CAD parts)")
        ->default_str(std::string(name_of(defaults.up)));
  }

  void apply(actors::cluster_config& c) const {
    if (yaw) c.yaw = *yaw;
    if (pitch) c.pitch = *pitch;
    if (distance) c.distance = *distance;
    if (fov) c.fov = *fov;
    if (up) c.up = *up;
  }
};

} // namespace ecove::app
