#pragma once
/// `ecove render`: every role in one process (data server, P agents, compositor), jigsaw or
/// classical sort-last, PNG frames, accuracy against the single-node reference, timings.

#include <string>

#include <CLI/CLI.hpp>

namespace ecove::app {

class render_command {
public:
  explicit render_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  int run() const;

private:
  CLI::App* cmd_;
  std::string input_, mesh_, out_, mode_ = "jigsaw", masks_ = "complement", split_ = "random", schema_ = "gaea-3", owners_ = "camp";
  std::string cull_ = "auto", simplifier_ = "meshopt", index_order_ = "none", depth_cull_ = "off";
  unsigned agents_ = 4, frames_ = 8;
  int width_ = 1024, height_ = 768;
  double mask_tolerance_ = 0.005, mask_budget_ = 0.1, mask_error_ = 0.01, pitch_ = 15.0;
  bool no_png_ = false, no_scissor_ = false, no_clusters_ = false;
};

} // namespace ecove::app
