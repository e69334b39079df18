#include "actors/mesh_fetch.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <sodium.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <optional>
#include <stdexcept>

#include "actors/bulk_transfer.hpp"
#include "geometry/mesh_source.hpp"

namespace ecove::actors {

namespace fs = std::filesystem;

namespace {

/// The most a fetched mesh may have (the primary holds it in memory too).
constexpr std::uint64_t max_mesh_bytes = std::uint64_t(4) << 30;

std::string megabytes(std::uint64_t b) {
  char s[32];
  std::snprintf(s, sizeof s, "%.1f MB", double(b) / 1e6);
  return s;
}

/// Writes `bytes` to `path` through a temporary file beside it, synced, then renamed: a reader
/// sees the whole file or none.
void write_atomically(const fs::path& path, const std::vector<std::uint8_t>& bytes) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec) throw std::runtime_error("cannot make the folder " + path.parent_path().string() + ": " + ec.message());
  const fs::path tmp = path.parent_path() / ("." + path.filename().string() + ".tmp." + std::to_string(::getpid()));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + tmp.string() + ": " + std::strerror(errno));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      fs::remove(tmp, ec);
      throw std::runtime_error("cannot write " + tmp.string() + ": " + why);
    }
    done += std::size_t(n);
  }
  const bool synced = ::fsync(fd) == 0;
  const std::string why = std::strerror(errno);
  ::close(fd);
  if (!synced) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot write " + tmp.string() + ": " + why);
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot rename " + tmp.string() + " to " + path.string() + ": " + ec.message());
  }
}

/// A copy this node holds: where, and its digest when already computed ("" : the folder's name
/// says it, checked before use).
struct held_copy {
  fs::path path;
  std::string digest;
  bool verified = false;
};

std::vector<held_copy> held_copies(const cluster_config& mine) {
  std::vector<held_copy> out;
  try {
    const std::string own = mine.resolved_mesh();
    if (!geometry::is_built_mesh(own)) out.push_back({own, mesh_digest(read_whole_file(own)), true});
  } catch (const std::exception&) {
    // No copy of its own (config_error), or one it cannot read: the cache or the primary's.
  }
  const std::string name = fs::path(mine.mesh).filename().string();
  std::error_code ec;
  if (name.empty() || !mesh_name_error(name).empty()) return out;
  for (const auto& d : fs::directory_iterator(mesh_cache_dir(mine), ec)) {
    const fs::path f = d.path() / name;
    const std::string digest = d.path().filename().string();
    if (digest.size() == 2 * crypto_generichash_BYTES && fs::is_regular_file(f, ec)) out.push_back({f, digest, false});
  }
  return out;
}

} // namespace

std::string mesh_digest(const std::vector<std::uint8_t>& bytes) {
  unsigned char h[crypto_generichash_BYTES];
  crypto_generichash(h, sizeof h, bytes.data(), bytes.size(), nullptr, 0);
  char hex[2 * sizeof h + 1];
  sodium_bin2hex(hex, sizeof hex, h, sizeof h);
  return hex;
}

std::vector<std::uint8_t> read_whole_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string() + ": " + std::strerror(errno));
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error("cannot read " + path.string() + ": " + std::strerror(errno));
  return bytes;
}

fs::path mesh_cache_dir(const cluster_config& c) {
  if (!c.cache_dir.empty()) {
    const fs::path p(c.cache_dir);
    if (p.is_absolute() || c.source.front() == '(') return p;
    return fs::path(c.source).parent_path() / p;
  }
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x == '/') return fs::path(x) / "ecove" / "meshes";
  if (const char* h = std::getenv("HOME"); h && *h == '/') return fs::path(h) / ".cache" / "ecove" / "meshes";
  return "/tmp/ecove-meshes";
}

fs::path cached_mesh_path(const cluster_config& c, const std::string& digest, const std::string& name) {
  return mesh_cache_dir(c) / digest / name;
}

std::string mesh_name_error(const std::string& name) {
  if (name.empty() || name.size() > 255) return "a file name of 1 to 255 characters was expected";
  if (name == "." || name == "..") return "\"" + name + "\" is not a file name";
  for (const char ch : name)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '.' || ch == '_' || ch == '-'))
      return "only A-Z, a-z, 0-9, '.', '_' and '-' may name a fetched mesh";
  return {};
}

mesh_offer offer_mesh(const cluster_config& config, const std::vector<std::string>& have) {
  mesh_offer o;
  if (geometry::is_built_mesh(config.mesh)) {
    o.file.name = config.mesh;
    return o;
  }
  try {
    const fs::path path = config.resolved_mesh();
    o.file.name = path.filename().string();
    auto bytes = read_whole_file(path);
    o.file.digest = mesh_digest(bytes);
    o.file.size = bytes.size();
    if (std::find(have.begin(), have.end(), o.file.digest) == have.end()) o.bytes = std::move(bytes);
  } catch (const std::exception& e) {
    o.file.error = e.what();
  }
  return o;
}

std::string standby_mesh(caf::actor_system& sys, const data_server_actor& primary, const cluster_config& mine,
                         const std::string& who, double timeout_s) {
  auto copies = held_copies(mine);
  const auto timeout = std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
  caf::scoped_actor self{sys};
  self->monitor(primary);
  // Twice at most: a cached copy whose bytes no longer match its folder's digest is removed and
  // the primary asked again without it.
  for (int round = 0; round < 2; ++round) {
    mesh_request req{caf::actor_cast<mesh_receiver_actor>(self), {}};
    for (const auto& h : copies) req.have.push_back(h.digest);
    self->send(primary, req);
    bulk_in in(max_mesh_bytes);
    std::optional<mesh_file> answer;
    std::string failure;
    int shown_tenth = -1;
    const auto t0 = std::chrono::steady_clock::now();
    while (!answer && failure.empty())
      self->receive(
          [&](bulk_chunk& c) {
            std::string why;
            auto ack = in.add(c, why);
            if (!ack) {
              failure = "the primary's mesh transfer was refused: " + why;
              return;
            }
            self->send(primary, *ack);
            if (const int tenth = int(10 * ack->received / std::max<std::uint64_t>(1, c.total)); tenth != shown_tenth) {
              shown_tenth = tenth;
              std::cerr << who << ": fetching the mesh from the primary data server: " << 10 * tenth << "% ("
                        << megabytes(ack->received) << " of " << megabytes(c.total) << ")" << std::endl;
            }
          },
          [&](mesh_file& f) { answer = std::move(f); },
          [&](caf::down_msg& d) {
            if (d.source == primary.address())
              failure = "the primary data server went down before the mesh arrived (" + caf::to_string(d.reason) + ")";
          },
          caf::after(timeout) >> [&] {
            failure = "no word from the primary data server about the mesh for " + std::to_string(int(timeout_s)) +
                      " s (runtime.startup_timeout)";
          });
    if (!failure.empty()) throw std::runtime_error(failure);
    const mesh_file& f = *answer;
    if (!f.error.empty()) throw std::runtime_error("the primary data server cannot give its mesh: " + f.error);
    if (f.digest.empty()) return f.name; // built from its name (gaea-sphere:N)
    if (const std::string bad = mesh_name_error(f.name); !bad.empty())
      throw std::runtime_error("the primary data server's mesh is named \"" + printable(f.name) + "\": " + bad);
    if (f.bulk == 0) { // one of ours
      const auto i = std::find_if(copies.begin(), copies.end(), [&](const held_copy& h) { return h.digest == f.digest; });
      if (i == copies.end()) throw std::runtime_error("the primary data server sent no mesh and none of ours is " + f.digest);
      if (i->verified) return i->path.string();
      try {
        if (mesh_digest(read_whole_file(i->path)) == f.digest) return i->path.string();
      } catch (const std::exception&) {
      }
      std::cerr << who << ": the cached " << i->path.string() << " is not what its folder's digest says; removed" << std::endl;
      std::error_code ec;
      fs::remove_all(i->path.parent_path(), ec);
      copies.erase(i);
      continue;
    }
    std::string why;
    auto bytes = in.take(f.bulk, why);
    if (!bytes) throw std::runtime_error("the primary's mesh did not arrive whole: " + why);
    if (bytes->size() != f.size || mesh_digest(*bytes) != f.digest)
      throw std::runtime_error("the primary's mesh arrived with other bytes than it announced (" + std::to_string(bytes->size()) +
                               " of " + std::to_string(f.size) + ", digest differs)");
    for (const auto& h : copies)
      if (h.verified)
        std::cerr << who << ": its own " << h.path.string() << " is not the primary's " << f.name << " (digests differ); using the primary's" << std::endl;
    const fs::path path = cached_mesh_path(mine, f.digest, f.name);
    write_atomically(path, *bytes);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char line[96];
    std::snprintf(line, sizeof line, " (%s in %.2f s) into ", megabytes(bytes->size()).c_str(), s);
    std::cerr << who << ": fetched " << f.name << " from the primary data server" << line << path.string() << std::endl;
    return path.string();
  }
  throw std::runtime_error("no copy of the primary's mesh could be used");
}

} // namespace ecove::actors
