#include <catch2/catch.hpp>

#include <chrono>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "actors/progress_report.hpp"

using ecove::actors::progress_report;

namespace {

/// std::cerr into a string while in scope.
struct captured_stderr {
  std::ostringstream text;
  std::streambuf* old = std::cerr.rdbuf(text.rdbuf());
  ~captured_stderr() { std::cerr.rdbuf(old); }
};

std::size_t lines_in(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

} // namespace

TEST_CASE("progress report in a log: quiet for short setup, a line once a stage runs a second, and for a run of short stages",
          "[actors]") {
  using namespace std::chrono_literals;
  {
    captured_stderr err;
    progress_report r("ds", {}, false);
    r("load", 0.0), r("load", 1.0), r("partition", 0.5), r("partition", 1.0);
    CHECK(err.text.str().empty()); // under a second in all: nothing
  }
  {
    captured_stderr err;
    progress_report r("ds", {}, false);
    r("proxies", 0.0);
    std::this_thread::sleep_for(1100ms);
    r("proxies", 0.4);
    CHECK_THAT(err.text.str(), Catch::Matches("ds: proxies 40% \\([0-9]+\\.[0-9] s\\)\n")); // 1.1 s, more on a busy machine
  }
  {
    // Five stages of 0.6 s each: none runs a second, but the log is not silent for long.
    captured_stderr err;
    progress_report r("ecove render", {}, false);
    for (const char* stage : {"a", "b", "c", "d", "e"}) {
      r(stage, 0.0);
      std::this_thread::sleep_for(600ms);
      r(stage, 1.0);
    }
    const std::string out = err.text.str();
    INFO(out);
    CHECK(lines_in(out) >= 1);
    CHECK(lines_in(out) <= 3); // one per 2 s of a 3 s run (longer on a busy machine)
    CHECK(out.rfind("ecove render: ", 0) == 0);
  }
  {
    // On a terminal: one line rewritten in place, cleared at the end; forwarded as JSON.
    captured_stderr err;
    std::string last;
    {
      progress_report r("agent-1", [&](std::string j) { last = std::move(j); }, true);
      r("scene", 0.5);
      r("scene", 1.0);
    }
    CHECK(err.text.str() == "\ragent-1: scene 50%\033[K\ragent-1: scene 100%\033[K\r\033[K");
    const auto j = nlohmann::json::parse(last);
    CHECK(j["node"] == "agent-1");
    CHECK(j["stage"] == "scene");
    CHECK(j["done"] == 1.0);
  }
}
