#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "actors/view_schedule.hpp"

using namespace ecove::actors;

namespace {

viewer_input moved(std::uint32_t viewer, double yaw, std::uint64_t input, camera_mode mode = camera_mode::shared) {
  viewer_input in;
  in.mode = mode;
  in.view = {yaw, 10.0, 3.0, viewer, input};
  return in;
}

const view_spec home{0.0, 20.0, 3.1, 0, 0};

} // namespace

TEST_CASE("check_view: finite angles, pitch within 89 degrees, distance 0.5 to 100 radii", "[actors][web]") {
  CHECK(check_view({0, 0, 2.5, 0, 0}).empty());
  CHECK(check_view({-720.5, 89, 0.5, 1, 1}).empty());
  CHECK(check_view({1e9, -89, 100, 1, 1}).empty());
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  CHECK_THAT(check_view({nan, 0, 2.5, 0, 0}), Catch::Contains("yaw nan"));
  CHECK_THAT(check_view({inf, 0, 2.5, 0, 0}), Catch::Contains("yaw inf"));
  CHECK_THAT(check_view({0, 89.01, 2.5, 0, 0}), Catch::Contains("pitch 89.01 is outside [-89, 89]"));
  CHECK_THAT(check_view({0, nan, 2.5, 0, 0}), Catch::Contains("pitch nan"));
  CHECK_THAT(check_view({0, 0, 0.49, 0, 0}), Catch::Contains("distance 0.49 is outside [0.5, 100]"));
  CHECK_THAT(check_view({0, 0, -inf, 0, 0}), Catch::Contains("distance -inf"));
  CHECK_THAT(check_view({0, 0, nan, 0, 0}), Catch::Contains("distance nan"));
}

TEST_CASE("view schedule: the thesis's orbit until a viewer takes the camera", "[actors][web]") {
  view_schedule s(home, 36);
  CHECK_FALSE(s.live());
  for (std::uint64_t f : {0u, 1u, 9u, 35u}) {
    const auto v = s.next(f);
    CHECK(v.yaw == Approx(10.0 * double(f)));
    CHECK(v.pitch == 20.0);
    CHECK(v.distance == 3.1);
    CHECK(v.viewer == 0);
  }
  view_schedule until_stopped(home, 0); // a degree a frame
  CHECK(until_stopped.next(90).yaw == Approx(90.0));
  // render.yaw turns the whole orbit; render.distance 0 zooms to fit at the run's lens.
  cluster_config c;
  c.yaw = 45.0;
  c.pitch = -30.0;
  c.width = 480;
  c.height = 640; // portrait: the width limits the fit
  view_schedule turned(home_view(c), 36);
  CHECK(turned.next(0).yaw == Approx(45.0));
  CHECK(turned.next(9).yaw == Approx(135.0));
  CHECK(turned.next(9).pitch == -30.0);
  CHECK(turned.next(0).distance == Approx(ecove::render::fit_distance(40.0, 0.75)));
  c.distance = 7.0;
  CHECK(home_view(c).distance == 7.0);
}

TEST_CASE("view schedule, shared camera: the last viewer to move sets everyone's view", "[actors][web]") {
  view_schedule s(home, 36);
  viewer_input start;
  start.mode = camera_mode::shared;
  CHECK(s.update(start)); // viewer 0: the view started
  CHECK(s.live());
  // Still the orbit, until a viewer moves the camera: a viewer that only connects does not stop it.
  CHECK_FALSE(s.following());
  CHECK(s.next(5).yaw == Approx(50.0));
  CHECK(s.next(5).pitch == 20.0);
  CHECK(s.update(moved(5, 10, 0)));
  CHECK(s.next(6).yaw == Approx(60.0));
  CHECK(s.update(moved(1, 30, 1)));
  CHECK(s.following());
  CHECK(s.update(moved(2, 400, 7))); // taken modulo 360
  for (int f = 0; f < 3; ++f) {
    const auto v = s.next(f);
    CHECK(v.yaw == Approx(40.0));
    CHECK(v.viewer == 2);
    CHECK(v.input == 7);
  }
  // A refused input changes nothing; one that only connects does not move the others' view.
  auto bad = moved(1, 0, 2);
  bad.view.pitch = 120;
  CHECK_FALSE(s.update(bad));
  CHECK(s.update(moved(3, 90, 0)));
  CHECK(s.next(9).viewer == 2);
}

TEST_CASE("view schedule, own cameras: each connected viewer's view in turn, a leaver's no more", "[actors][web]") {
  view_schedule s(home, 36);
  const auto own = camera_mode::own;
  viewer_input start;
  start.mode = own;
  s.update(start);
  CHECK(s.next(3).viewer == 0); // nobody yet: the orbit
  CHECK(s.next(3).yaw == Approx(30.0));
  s.update(moved(4, 40, 1, own));
  s.update(moved(2, 20, 1, own));
  s.update(moved(9, 90, 3, own));
  std::vector<std::uint32_t> order;
  for (int f = 0; f < 6; ++f) order.push_back(s.next(f).viewer);
  CHECK(order == std::vector<std::uint32_t>{2, 4, 9, 2, 4, 9});
  s.update(moved(4, 45, 2, own)); // a move replaces its camera, its turn stays
  viewer_input gone;
  gone.mode = own;
  gone.connected = false;
  gone.view.viewer = 9;
  s.update(gone);
  CHECK(s.viewers() == 2);
  std::vector<double> yaws;
  for (int f = 0; f < 4; ++f) yaws.push_back(s.next(f).yaw);
  CHECK(yaws == std::vector<double>{20, 45, 20, 45});
  // Everyone gone: the orbit again.
  for (std::uint32_t v : {2u, 4u}) {
    gone.view.viewer = v;
    s.update(gone);
  }
  CHECK_FALSE(s.following());
  CHECK(s.next(12).yaw == Approx(120.0));
}
