#pragma once
// One allocator of TCP ports for tests that listen at a configured port (a cluster config names
// each node's port, so binding port 0 is not an option). The protocol, shared with
// deploy/port-block.sh and tests/web/live_view_test.py: 600 blocks of 20 ports, 20000 + 20 k for
// k in [0, 600), all below the ephemeral range (32768-60999); a process owns block k while it
// holds an exclusive flock on $TMPDIR/ecove-port-blocks/<first port>.lock, and takes one only
// when none of its ports can be seen bound. The lock goes with the process, so a crashed test
// frees its block.

#include <cstdint>
#include <filesystem>
#include <random>
#include <stdexcept>
#include <string>

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

namespace ecove::testing {

inline constexpr int port_block_first = 20000, port_block_size = 20, port_block_count = 600;

// True when nothing is bound to `port` (TCP or UDP: nodes gossip over UDP at their port) on any
// IPv4 address. No SO_REUSEADDR: a port in TIME_WAIT counts as bound.
inline bool port_free(int port, int type) {
  const int fd = ::socket(AF_INET, type, 0);
  if (fd < 0) return false;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_ANY);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  const bool ok = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

// The first port of this process's block, the same on every call; the block is held until exit.
inline int port_block() {
  static const int base = [] {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / "ecove-port-blocks";
    std::error_code ec;
    fs::create_directories(dir, ec);
    const int start = static_cast<int>(std::random_device{}() % port_block_count); // where the search starts
    for (int i = 0; i < port_block_count; ++i) {
      const int b = port_block_first + ((start + i) % port_block_count) * port_block_size;
      const int fd = ::open((dir / (std::to_string(b) + ".lock")).c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
      if (fd < 0) continue;
      if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
        ::close(fd);
        continue;
      }
      bool free = true;
      for (int p = b; p < b + port_block_size && free; ++p) free = port_free(p, SOCK_STREAM) && port_free(p, SOCK_DGRAM);
      if (free) return b; // fd stays open: the lock is this process's until it exits
      ::close(fd);
    }
    throw std::runtime_error("no free block of " + std::to_string(port_block_size) + " ports in " +
                             std::to_string(port_block_first) + "-" +
                             std::to_string(port_block_first + port_block_count * port_block_size - 1) + " (locks in " +
                             dir.string() + ")");
  }();
  return base;
}

} // namespace ecove::testing
