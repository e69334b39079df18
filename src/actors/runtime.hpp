#pragma once
/// Running a cluster: every node as actors of one actor_system (the embedded default), or one
/// node of the config per process over CAF's middleman.

#include <string>

#include "actors/cluster_config.hpp"

namespace ecove::actors {

struct run_result {
  int rc = 1;          ///< 0: every frame written
  std::string message; ///< what ended the run, naming the node at fault
};

/// All nodes of `config` in this process; returns when the run ends.
run_result run_in_process(const cluster_config& config);

/// Node `name` of `config` in this process: the data server publishes itself at its port and
/// waits for the others; every other node publishes at its port and connects to the data server
/// (retrying until runtime.startup_timeout). When the node's actors have ended it prints the
/// outcome (errors prefixed with `who`) and ends the process with its status: CAF 0.17's
/// actor_system destructor waits forever for a detached actor that another node still holds a
/// proxy of, so the process exits without running it.
[[noreturn]] void run_node_and_exit(const cluster_config& config, const std::string& name, const std::string& who);

} // namespace ecove::actors
