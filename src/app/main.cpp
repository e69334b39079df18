// ecove: collaborative distributed rendering of large triangle meshes.
// Run `ecove --help` for the sub-commands.
#include <malloc.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>

#include <CLI/CLI.hpp>

#include "actors/stop_signal.hpp"
#include "app/cluster_command.hpp"
#include "app/extremes_command.hpp"
#include "app/keygen_command.hpp"
#include "app/partition_command.hpp"
#include "app/render_command.hpp"

namespace {

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define ECOVE_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define ECOVE_ASAN 1
#endif

/// Runs this same command again with glibc's malloc backing its memory by transparent huge
/// pages (GLIBC_TUNABLES=glibc.malloc.hugetlb=1), unless it already is, ECOVE_HUGE_PAGES=0 says
/// not to, or the exec fails (then it goes on as it is). The kernel here gives huge pages only
/// on request ("madvise"), and a large mesh touches gigabytes of fresh memory: page faults were
/// a third of loading dragon x16. Same pid, arguments and environment otherwise.
/// (x16, 4 agents, one process: 24.4 s to the last of 2 frames against 20.6 s; docs/large_meshes.md)
void exec_with_huge_pages(char** argv) {
#if defined(__GLIBC__) && !defined(ECOVE_ASAN)
  if (const char* off = std::getenv("ECOVE_HUGE_PAGES"); off && std::strcmp(off, "0") == 0) return;
  const char* had = std::getenv("GLIBC_TUNABLES");
  const std::string old = had ? had : "";
  if (old.find("glibc.malloc.hugetlb") != std::string::npos) return;
  const std::string tunables = old.empty() ? "glibc.malloc.hugetlb=1" : old + ":glibc.malloc.hugetlb=1";
  if (setenv("GLIBC_TUNABLES", tunables.c_str(), 1) != 0) return;
  // By the binary's own path when it is still there, so that the process keeps its name
  // ("ecove", not "exe") for ps, top and pgrep.
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  struct stat here {}, there {};
  if (n > 0) {
    self[n] = '\0';
    if (stat("/proc/self/exe", &here) == 0 && stat(self, &there) == 0 && here.st_dev == there.st_dev &&
        here.st_ino == there.st_ino)
      execv(self, argv);
  }
  execv("/proc/self/exe", argv);
  // Still here: the exec failed. Go on without huge pages, and leave the environment as it was.
  if (had) setenv("GLIBC_TUNABLES", old.c_str(), 1);
  else unsetenv("GLIBC_TUNABLES");
#else
  (void)argv;
#endif
}

} // namespace

int main(int argc, char** argv) {
  exec_with_huge_pages(argv);
  // Before any thread: SIGTERM/SIGINT/SIGHUP end a command at once unless it asks to finish
  // first (render, cluster and node write what they have).
  ecove::actors::stop_signal::install();
  // Keep freed memory for reuse instead of returning it to the kernel: every frame frees and
  // allocates images of megabytes, and llvmpipe's first draw after such frees paid page faults
  // (bunny, 2 agents, 1024x768, one thread: the first agent of each frame 35-60 ms against
  // 10-15 ms for the same draw repeated; with these settings 10-13 ms). Peak memory is unchanged.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  CLI::App app{"ecove: Ellipsoidal Mesh Partitioning and collaborative rendering"};
  app.set_version_flag("--version", "ecove " ECOVE_VERSION);
  app.require_subcommand(1);
  ecove::app::partition_command partition(app);
  ecove::app::render_command render(app);
  ecove::app::cluster_command cluster(app);
  ecove::app::node_command node(app);
  ecove::app::keygen_command keygen(app);
  ecove::app::extremes_command extremes(app);
  // Exit codes: 0 done (or --help), 1 the work failed (bad input named in the message), 2 the
  // command line was wrong (CLI11's own codes, 105 for a range, are folded into 2), 128 + N
  // stopped by signal N (130 SIGINT, 143 SIGTERM), results so far written.
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (partition.parsed()) return partition.run();
  if (render.parsed()) return render.run();
  if (cluster.parsed()) return cluster.run();
  if (node.parsed()) return node.run();
  if (keygen.parsed()) return keygen.run();
  if (extremes.parsed()) return extremes.run();
  return 0;
}
