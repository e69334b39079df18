#include "geometry/write_file_atomically.hpp"

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>

#include <fcntl.h>
#include <unistd.h>

namespace ecove::geometry {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const fs::path& file, const std::string& what) {
  throw std::runtime_error((file == "-" ? std::string("standard output") : file.string()) + ": " + what);
}

/// All of `contents` to `fd`; false with errno set on failure.
bool write_all(int fd, std::string_view contents) {
  std::size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

} // namespace

void write_file_atomically(const fs::path& file, std::string_view contents) {
  if (file == "-") {
    if (!write_all(STDOUT_FILENO, contents)) fail(file, std::string("cannot write (") + std::strerror(errno) + ")");
    return;
  }
  std::error_code ec;
  const fs::file_status st = fs::status(file, ec); // follows symlinks
  if (fs::is_directory(st)) fail(file, "is a directory, expected a file name");
  if (fs::exists(st) && !fs::is_regular_file(st)) {
    // A FIFO or a device: replacing it would break it (as root, /dev/stdout itself).
    const int fd = ::open(file.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) fail(file, std::string("cannot open (") + std::strerror(errno) + ")");
    const bool ok = write_all(fd, contents);
    const int err = errno;
    ::close(fd);
    if (!ok) fail(file, std::string("cannot write (") + std::strerror(err) + ")");
    return;
  }
  // Through symlinks: the temporary file goes beside the file the link names, and replaces it.
  // A dangling link names the file to create. Link by link, at most 40 (as the kernel does).
  fs::path target = file;
  for (int hops = 0; fs::is_symlink(fs::symlink_status(target, ec)); ++hops) {
    if (hops == 40) fail(file, "too many levels of symbolic links");
    const fs::path next = fs::read_symlink(target, ec);
    if (ec) fail(file, "cannot follow the symlink (" + ec.message() + ")");
    target = next.is_absolute() ? next : target.parent_path() / next;
  }
  const fs::path tmp = target.string() + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(file, std::string("cannot write (") + std::strerror(errno) + ")");
  const bool ok = write_all(fd, contents);
  const int err = errno;
  const bool closed = ::close(fd) == 0;
  if (!ok || !closed) {
    fs::remove(tmp, ec);
    fail(file, std::string("write failed (") + std::strerror(ok ? errno : err) + ")");
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    fail(file, "cannot replace (" + why + ")");
  }
}

} // namespace ecove::geometry
