#pragma once
/// `ecove keygen`: a new cluster key in its text form (docs/security.md).

#include <string>

#include <CLI/CLI.hpp>

namespace ecove::app {

class keygen_command {
public:
  explicit keygen_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  int run() const;

private:
  CLI::App* cmd_;
  std::string out_;
};

} // namespace ecove::app
