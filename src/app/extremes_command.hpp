#pragma once
/// `ecove extremes`: does this mesh partition, plan and render the same far from the origin and
/// at extreme scales? (issue 17; app/extremes_check.hpp does the work.)

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "app/extremes_check.hpp"

namespace ecove::app {

class extremes_command {
public:
  explicit extremes_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  int run();

private:
  CLI::App* cmd_;
  std::string input_, json_;
  bool no_close_ = false;
  extremes_options options_;
};

} // namespace ecove::app
