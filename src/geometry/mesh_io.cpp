/// read_mesh: our own one-pass readers for PLY (ascii and binary), OBJ, OFF and STL, and the
/// clean-up every format shares (triangulation, welding, dropping unused vertices).
///
/// Coordinates are parsed straight into double: a model in survey coordinates (1e6 from the
/// origin, stored as PLY double or as text) keeps its shape. OpenMesh 9's readers parse
/// every position into a float (its PLY, OBJ and OFF readers fill a Vec3f), which at 1e6
/// rounds to 1/16 unit and turned the bunny into boxes; they also ran on after a failed `>>`.
/// So none of them is used; OpenMesh remains ecove's decimater (decimate_openmesh.cpp).
///
/// Every reader checks as it goes and throws mesh_error naming the file and the element:
/// element numbers count from 0 in file order (PLY, OFF, STL); OBJ numbers vertices and
/// faces from 1, as OBJ itself does. No reader reserves more than the file's size can hold.

#include "geometry/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <vector>

#include <glm/common.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include "geometry/release_memory.hpp"

namespace ecove::geometry {
namespace {

namespace fs = std::filesystem;

enum class mesh_format { ply, obj, off, stl };

const char* format_name(mesh_format f) {
  switch (f) {
  case mesh_format::ply: return "ply";
  case mesh_format::obj: return "obj";
  case mesh_format::off: return "off";
  case mesh_format::stl: return "stl";
  }
  return "?";
}

[[noreturn]] void fail(const fs::path& file, const std::string& problem) {
  throw mesh_error(file.string() + ": " + problem);
}

std::string quoted(std::string_view s) {
  constexpr std::size_t max_shown = 40;
  std::string out = "'";
  for (char c : s.substr(0, max_shown)) out += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  if (s.size() > max_shown) out += "...";
  return out + "'";
}

// ---- bytes and text --------------------------------------------------------------------

std::string lowercase(std::string_view w) {
  std::string s(w);
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string lower_extension(const fs::path& file) { return lowercase(file.extension().string()); }

/// "mesh.ply.gz" and the like: gzip around one of the formats.
bool is_gzipped(const fs::path& file) { return lower_extension(file) == ".gz"; }

mesh_format format_of(const fs::path& file) {
  const fs::path inner = is_gzipped(file) ? file.stem() : file;
  const std::string ext = lower_extension(inner);
  if (ext == ".ply") return mesh_format::ply;
  if (ext == ".obj") return mesh_format::obj;
  if (ext == ".off") return mesh_format::off;
  if (ext == ".stl") return mesh_format::stl;
  const std::string shown = ext.empty() ? "no file extension" : "'" + inner.extension().string() + "'";
  fail(file, "unknown mesh format " + shown + (is_gzipped(file) ? " inside .gz" : "") +
                 " (expected .ply, .obj, .off or .stl, each maybe gzipped: .ply.gz)");
}

/// The most a gzipped mesh may inflate to: beyond it the file is refused, not read into memory
/// (a gzip bomb inflates about 1000-fold).
constexpr std::size_t max_inflated_bytes = std::size_t{64} << 30;

/// The gzip (or zlib) stream in `packed`, inflated; concatenated gzip members are read one after
/// another, as gunzip does. Throws naming the file for data that is not gzip, a stream cut
/// short, or more than max_inflated_bytes.
std::string inflate_all(const fs::path& file, std::string_view packed) {
  z_stream z{};
  if (inflateInit2(&z, 15 + 32) != Z_OK) fail(file, "cannot start zlib"); // 15 + 32: gzip or zlib header, found by itself
  // A gzip member ends with its inflated size mod 2^32: exact for one member under 4 GiB, so the
  // buffer is allocated once; otherwise it grows.
  std::size_t guess = packed.size() * 4;
  if (packed.size() >= 18 && static_cast<unsigned char>(packed[0]) == 0x1f && static_cast<unsigned char>(packed[1]) == 0x8b) {
    std::uint32_t isize = 0; // little-endian
    for (std::size_t k = 4; k-- > 0;) isize = isize << 8 | static_cast<unsigned char>(packed[packed.size() - 4 + k]);
    // + 1: the end is seen without growing. The trailer is only a hint: deflate inflates at most
    // 1032-fold, so a trailer claiming more is a lie and is not allocated.
    if (isize > 0) guess = std::min<std::size_t>(std::size_t{isize} + 1, packed.size() * 1032);
  }
  std::string out;
  out.resize(std::min<std::size_t>(std::max<std::size_t>(guess, 1 << 16), max_inflated_bytes));
  std::size_t in_done = 0, out_done = 0;
  int rc = Z_OK;
  const auto give_up = [&](const std::string& why) {
    inflateEnd(&z);
    fail(file, why);
  };
  while (true) {
    if (out_done == out.size()) {
      if (out.size() >= max_inflated_bytes)
        give_up("inflates to more than " + std::to_string(max_inflated_bytes >> 30) + " GiB: refused");
      out.resize(std::min(out.size() * 2, max_inflated_bytes));
    }
    const std::size_t in_piece = std::min<std::size_t>(packed.size() - in_done, 1u << 30);
    const std::size_t out_piece = std::min<std::size_t>(out.size() - out_done, 1u << 30);
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(packed.data() + in_done));
    z.avail_in = static_cast<uInt>(in_piece);
    z.next_out = reinterpret_cast<Bytef*>(out.data() + out_done);
    z.avail_out = static_cast<uInt>(out_piece);
    rc = inflate(&z, Z_NO_FLUSH);
    in_done += in_piece - z.avail_in;
    out_done += out_piece - z.avail_out;
    if (rc == Z_STREAM_END) {
      if (in_done == packed.size()) break;
      inflateReset(&z); // another gzip member follows
      continue;
    }
    if (rc == Z_BUF_ERROR && in_done == packed.size() && z.avail_out > 0)
      give_up("gzip data cut short (" + std::to_string(packed.size()) + " bytes read, " + std::to_string(out_done) +
              " inflated)");
    if (rc != Z_OK && rc != Z_BUF_ERROR)
      give_up(std::string("not valid gzip data (zlib: ") + (z.msg ? z.msg : "error " + std::to_string(rc)) + ")");
  }
  inflateEnd(&z);
  out.resize(out_done);
  out.shrink_to_fit();
  return out;
}

/// The whole file in memory (read, not mapped: a file truncated while mapped would kill us
/// with SIGBUS). Throws naming the file when it is missing, unreadable or empty.
/// read_mesh's progress: the bytes read and the bytes parsed, each half of the whole.
struct load_progress {
  const std::function<void(double)>* hear = nullptr;
  std::size_t total = 1;
  void read(std::size_t done) const {
    if (hear && *hear) (*hear)(0.5 * double(done) / double(total));
  }
  void parsed(std::size_t done) const {
    if (hear && *hear) (*hear)(0.5 + 0.5 * double(done) / double(total));
  }
};

class file_bytes {
public:
  /// Read in pieces of 64 MiB, each reported to `progress` (its total set here).
  explicit file_bytes(const fs::path& file, load_progress* progress = nullptr) {
    std::error_code ec;
    const fs::file_status st = fs::status(file, ec);
    if (st.type() == fs::file_type::not_found) fail(file, "cannot open: no such file");
    if (ec) fail(file, "cannot open: " + ec.message());
    if (fs::is_directory(st)) fail(file, "cannot open: is a directory");
    if (!fs::is_regular_file(st)) fail(file, "cannot open: not a regular file");
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) fail(file, std::string("cannot open: ") + std::strerror(errno));
    struct stat info {};
    if (::fstat(fd, &info) == 0) {
      size_ = static_cast<std::size_t>(info.st_size);
      data_ = std::make_unique_for_overwrite<char[]>(size_); // no zero-fill
      if (progress) progress->total = std::max<std::size_t>(size_, 1);
      std::size_t done = 0;
      while (done < size_) {
        const ssize_t n = ::read(fd, data_.get() + done, std::min<std::size_t>(size_ - done, std::size_t{64} << 20));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        done += static_cast<std::size_t>(n);
        if (progress) progress->read(done);
      }
      size_ = done; // shorter if the file shrank meanwhile
    }
    const int err = errno;
    ::close(fd);
    if (!data_) fail(file, std::string("cannot read: ") + std::strerror(err));
    if (size_ == 0) fail(file, "empty file");
  }
  std::string_view view() const { return {data_.get(), size_}; }

private:
  std::unique_ptr<char[]> data_;
  std::size_t size_ = 0;
};

/// Offset of the first NUL byte in the start of a text file, if any; none for "OFF BINARY",
/// which read_off names.
std::optional<std::size_t> nul_in_text(std::string_view text) {
  const std::size_t at = text.find('\0');
  if (at == std::string_view::npos) return std::nullopt;
  if (text.substr(0, std::min(text.find('\n'), at)).find("BINARY") != std::string_view::npos) return std::nullopt;
  return at;
}

/// Offset of the first NUL byte among the file's first `limit` bytes, if any: text formats hold
/// none, so a binary or zero-filled file is refused before the whole of it is read.
std::optional<std::size_t> early_nul(const fs::path& file, std::size_t limit) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt; // file_bytes says why
  std::string head(limit, '\0');
  std::size_t done = 0;
  while (done < limit) {
    const ssize_t n = ::read(fd, head.data() + done, limit - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  return nul_in_text(std::string_view(head.data(), done));
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/// Splits text into lines ('\n'; a trailing '\r' is whitespace), counting from 1.
class line_cursor {
public:
  explicit line_cursor(std::string_view text) : rest_(text) {}
  bool next(std::string_view& line) {
    if (done_) return false;
    const std::size_t nl = rest_.find('\n');
    line = rest_.substr(0, nl);
    if (nl == std::string_view::npos) done_ = true; else rest_.remove_prefix(nl + 1);
    ++number_;
    return true;
  }
  std::size_t number() const { return number_; }
  bool at_end() const { return done_; } ///< the last line has been handed out
  std::size_t offset_in(std::string_view text) const {
    return done_ ? text.size() : static_cast<std::size_t>(rest_.data() - text.data());
  }
private:
  std::string_view rest_;
  std::size_t number_ = 0;
  bool done_ = false;
};

/// Next whitespace-separated token of s (removed from s); empty when none is left.
std::string_view next_token(std::string_view& s) {
  std::size_t b = 0;
  while (b < s.size() && is_space(s[b])) ++b;
  std::size_t e = b;
  while (e < s.size() && !is_space(s[e])) ++e;
  const std::string_view t = s.substr(b, e - b);
  s.remove_prefix(e);
  return t;
}

bool blank(std::string_view s) { return std::all_of(s.begin(), s.end(), is_space); }

std::optional<long long> parse_integer(std::string_view t) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  long long v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec != std::errc() || end != t.data() + t.size() || t.empty()) return std::nullopt;
  return v;
}

/// A text coordinate as a double. Throws naming the vertex for anything but a finite number;
/// an underflow (1e-400) reads as the nearest double, near zero.
double parse_coordinate(const fs::path& file, std::size_t vertex, std::string_view t) {
  std::string_view digits = t;
  if (!digits.empty() && digits[0] == '+') digits.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  const auto who = [&] { return "vertex " + std::to_string(vertex); };
  if (digits.empty() || end != digits.data() + digits.size() ||
      (ec != std::errc() && ec != std::errc::result_out_of_range))
    fail(file, who() + ": coordinate " + quoted(t) + " is not a number");
  if (ec == std::errc::result_out_of_range) { // from_chars leaves v alone: ask strtod which way
    const double r = std::strtod(std::string(digits).c_str(), nullptr);
    if (std::abs(r) < 1.0) return r;
    fail(file, who() + " has a coordinate outside double range (" + quoted(t) + ")");
  }
  if (std::isnan(v)) fail(file, who() + " has a NaN coordinate");
  if (std::isinf(v)) fail(file, who() + " has an infinite coordinate");
  return v;
}

/// Whether t is a number in any floating-point notation (out of range counts: it is skipped).
bool is_number(std::string_view t) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return !t.empty() && end == t.data() + t.size() && (ec == std::errc() || ec == std::errc::result_out_of_range);
}

/// A double in the shortest form that reads back exactly.
std::string shown(double v) {
  char text[32];
  const auto [end, ec] = std::to_chars(text, text + sizeof text, v);
  return ec == std::errc() ? std::string(text, end) : std::string("?");
}

/// Throws naming the vertex (`who()` builds its name, only on failure) unless v is finite.
template <class Name> void check_finite(const fs::path& file, const Name& who, double v) {
  if (std::isfinite(v)) [[likely]]
    return;
  fail(file, who() + (std::isnan(v) ? " has a NaN coordinate" : " has an infinite coordinate"));
}

std::string face_index_error(std::size_t face, long long vertex, std::size_t vertices) {
  return "face " + std::to_string(face) + " refers to vertex " + std::to_string(vertex) +
         " but the file has " + std::to_string(vertices) + " vertices";
}

std::string truncated(std::uint64_t declared, std::uint64_t held, const std::string& what) {
  return "truncated: header declares " + std::to_string(declared) + " " + what + ", file holds " +
         std::to_string(held);
}

/// Little- or big-endian load of an unaligned scalar.
template <class T> T load(const char* p, bool big_endian) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

/// Points and polygons as the file gives them. Corners are checked against the vertex count
/// by each reader (OBJ: once its last 'v' line is known).
struct raw_mesh {
  std::vector<glm::dvec3> vertices;
  std::vector<std::array<std::uint8_t, 3>> vertex_colors; ///< one a vertex, or none (PLY red, green, blue)
  std::vector<std::array<std::uint8_t, 3>> face_colors;   ///< one a polygon, or none
  std::vector<std::uint32_t> corners;
  std::vector<std::size_t> polygon_end; ///< polygon p is corners[end[p-1], end[p])
  /// A binary PLY's faces while every one so far is a triangle (then corners and polygon_end
  /// stay empty: 20 bytes a face less at the peak); moved into them at the first other polygon.
  std::vector<std::array<std::uint32_t, 3>> triangles;
  /// triangles into corners and polygon_end, in file order (before a polygon of other size).
  void spill_triangles() {
    corners.reserve(corners.size() + 3 * triangles.size());
    for (const auto& t : triangles) {
      corners.insert(corners.end(), t.begin(), t.end());
      polygon_end.push_back(corners.size());
    }
    release(triangles);
  }
};

/// Counts above this cannot be indexed by triangle_mesh's 32-bit corners.
/// Largest extent along an axis, in model units, that read_mesh accepts.
constexpr double max_extent = 1e30;

constexpr std::uint64_t max_vertices = std::numeric_limits<std::uint32_t>::max() - 1;

/// A reserve that a lying header cannot turn into an allocation failure: at most one element
/// per `min_bytes` of the file.
std::size_t bounded(std::uint64_t declared, std::size_t file_bytes, std::size_t min_bytes) {
  return static_cast<std::size_t>(std::min<std::uint64_t>(declared, file_bytes / std::max<std::size_t>(min_bytes, 1)));
}

// ---- PLY -------------------------------------------------------------------------------

enum class ply_type : std::uint8_t { i8, u8, i16, u16, i32, u32, f32, f64 };

struct ply_property {
  std::string name;
  std::string type_name;        ///< as the header spells it
  ply_type type = ply_type::f32;
  std::optional<ply_type> count; ///< set for a list: the type of its length
  bool integer() const { return type != ply_type::f32 && type != ply_type::f64; }
};

struct ply_element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<ply_property> properties;
};

struct ply_header {
  enum { ascii, binary_le, binary_be } encoding = ascii;
  std::vector<ply_element> elements;
  std::size_t data_offset = 0; ///< first byte after the end_header line
};

std::optional<ply_type> ply_type_of(std::string_view t) {
  struct entry { std::string_view name; ply_type type; };
  static constexpr entry types[] = {
      {"char", ply_type::i8},    {"int8", ply_type::i8},     {"uchar", ply_type::u8},    {"uint8", ply_type::u8},
      {"short", ply_type::i16},  {"int16", ply_type::i16},   {"ushort", ply_type::u16},  {"uint16", ply_type::u16},
      {"int", ply_type::i32},    {"int32", ply_type::i32},   {"uint", ply_type::u32},    {"uint32", ply_type::u32},
      {"float", ply_type::f32},  {"float32", ply_type::f32}, {"double", ply_type::f64},  {"float64", ply_type::f64}};
  for (const entry& e : types)
    if (e.name == t) return e.type;
  return std::nullopt;
}

std::size_t ply_size(ply_type t) {
  switch (t) {
  case ply_type::i8: case ply_type::u8: return 1;
  case ply_type::i16: case ply_type::u16: return 2;
  case ply_type::i32: case ply_type::u32: case ply_type::f32: return 4;
  case ply_type::f64: return 8;
  }
  return 0;
}

/// Whether an ascii integer fits the PLY type it is declared as.
bool fits(ply_type t, long long v) {
  switch (t) {
  case ply_type::i8: return v >= -128 && v <= 127;
  case ply_type::u8: return v >= 0 && v <= 255;
  case ply_type::i16: return v >= -32768 && v <= 32767;
  case ply_type::u16: return v >= 0 && v <= 65535;
  case ply_type::i32: return v >= std::numeric_limits<std::int32_t>::min() && v <= std::numeric_limits<std::int32_t>::max();
  case ply_type::u32: return v >= 0 && v <= std::numeric_limits<std::uint32_t>::max();
  default: return true;
  }
}

/// A binary integer of an integer PLY type.
std::int64_t ply_load_integer(const char* p, ply_type t, bool big) {
  switch (t) {
  case ply_type::i8: return load<std::int8_t>(p, big);
  case ply_type::u8: return load<std::uint8_t>(p, big);
  case ply_type::i16: return load<std::int16_t>(p, big);
  case ply_type::u16: return load<std::uint16_t>(p, big);
  case ply_type::i32: return load<std::int32_t>(p, big);
  case ply_type::u32: return load<std::uint32_t>(p, big);
  default: return 0; // floating types never reach here (the header check refuses them)
  }
}

/// A binary scalar of any PLY type, as double (exact for every type).
double ply_load_double(const char* p, ply_type t, bool big) {
  if (t == ply_type::f32) return load<float>(p, big);
  if (t == ply_type::f64) return load<double>(p, big);
  return static_cast<double>(ply_load_integer(p, t, big));
}

/// Parses the header line by line: every line has the words its keyword takes, every type
/// and count is valid. Any property layout is accepted; only `vertex` (x, y, z) and `face`
/// (vertex_indices or vertex_index) are read, everything else is skipped.
ply_header parse_ply_header(const fs::path& file, std::string_view bytes, std::vector<std::string>& warnings) {
  ply_header h;
  line_cursor lines(bytes);
  std::string_view line;
  lines.next(line);
  if (std::string_view l = line, magic = next_token(l); (magic != "ply" && magic != "PLY") || !blank(l))
    fail(file, "not a PLY file (first line is not 'ply')");
  bool have_format = false;
  while (true) {
    if (!lines.next(line)) fail(file, "PLY header has no end_header line");
    std::vector<std::string_view> words;
    for (std::string_view rest = line, w = next_token(rest); !w.empty(); w = next_token(rest)) words.push_back(w);
    if (words.empty()) continue;
    const std::string_view key = words[0];
    const std::string at = " (header line " + std::to_string(lines.number()) + ")";
    auto expect_words = [&](std::initializer_list<std::size_t> sizes) {
      if (std::find(sizes.begin(), sizes.end(), words.size()) == sizes.end())
        fail(file, "malformed PLY header line " + quoted(line) + at);
    };
    if (key == "end_header") {
      expect_words({1});
      break;
    }
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      expect_words({3});
      const std::string_view enc = words[1];
      if (enc == "ascii") h.encoding = ply_header::ascii;
      else if (enc == "binary_little_endian") h.encoding = ply_header::binary_le;
      else if (enc == "binary_big_endian") h.encoding = ply_header::binary_be;
      else fail(file, "unknown PLY format " + quoted(enc) + at);
      double version = 0;
      const auto [end, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), version);
      if (ec != std::errc() || end != words[2].data() + words[2].size())
        fail(file, "bad PLY format version " + quoted(words[2]) + at);
      have_format = true;
    } else if (key == "element") {
      expect_words({3});
      ply_element e;
      e.name = std::string(words[1]);
      const auto count = parse_integer(words[2]);
      if (!count || *count < 0 || *count > std::numeric_limits<unsigned>::max())
        fail(file, "bad PLY element count " + quoted(words[2]) + at);
      e.count = static_cast<std::uint64_t>(*count);
      h.elements.push_back(std::move(e));
    } else if (key == "property") {
      expect_words({3, 5});
      if (h.elements.empty()) fail(file, "PLY property before any element" + at);
      ply_property p;
      std::string_view type = words[1];
      if (words.size() == 5) {
        if (type != "list") fail(file, "malformed PLY header line " + quoted(line) + at);
        p.count = ply_type_of(words[2]);
        if (!p.count || *p.count == ply_type::f32 || *p.count == ply_type::f64)
          fail(file, "unsupported PLY list length type " + quoted(words[2]) + at);
        type = words[3];
      } else if (type == "list") {
        fail(file, "malformed PLY header line " + quoted(line) + at);
      }
      const auto t = ply_type_of(type);
      if (!t) fail(file, "unsupported PLY property type " + quoted(type) + at);
      p.type = *t;
      p.type_name = std::string(type);
      p.name = std::string(words.back());
      h.elements.back().properties.push_back(std::move(p));
    } else {
      // Blender 2.4x wrote "Created by Blender3D ..." with no "comment" in front: a line with no
      // keyword says nothing a reader needs, so it is skipped, and said.
      warnings.push_back(file.string() + ": PLY header line " + std::to_string(lines.number()) + " (" + quoted(line) +
                         ") starts with no keyword; read as a comment");
    }
  }
  if (!have_format) fail(file, "PLY header has no format line");
  h.data_offset = lines.offset_in(bytes);
  return h;
}

std::string ply_element_noun(const ply_element& e, bool plural) {
  if (e.name == "vertex") return plural ? "vertices" : "vertex";
  if (e.name == "face") return plural ? "faces" : "face";
  return "'" + e.name + (plural ? "' elements" : "' element");
}

/// What each property of each element is for. Positions: -1 or the axis 0..2.
struct ply_layout {
  std::size_t vertex_element = SIZE_MAX, face_element = SIZE_MAX;
  std::vector<std::vector<int>> axis;      ///< per element, per property: axis or -1
  std::vector<std::vector<bool>> corners;  ///< per element, per property: the face's corner list
  std::vector<std::vector<int>> colour;    ///< per element, per property: red 0, green 1, blue 2, or -1
  bool vertex_colours = false, face_colours = false;
  std::uint64_t vertex_count = 0;
};

/// The colour channel a vertex or face property holds: red, green, blue (or diffuse_red ...).
int colour_channel(const std::string& name) {
  const std::string_view n = std::string_view(name).substr(name.rfind("diffuse_", 0) == 0 ? 8 : 0);
  return n == "red" ? 0 : n == "green" ? 1 : n == "blue" ? 2 : -1;
}

/// A channel's value as a byte: integers as they are (clamped to 0..255), floats as 0..1.
std::uint8_t colour_byte(double v, bool integer) {
  if (!integer) v *= 255.0;
  if (!(v > 0.0)) return 0; // NaN too
  return static_cast<std::uint8_t>(std::min(std::round(v), 255.0));
}

ply_layout ply_layout_of(const fs::path& file, const ply_header& h) {
  ply_layout l;
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const ply_element& e = h.elements[ei];
    const bool vertex = e.name == "vertex" && l.vertex_element == SIZE_MAX;
    const bool face = e.name == "face" && l.face_element == SIZE_MAX;
    if (vertex) l.vertex_element = ei;
    if (face) l.face_element = ei;
    l.axis.emplace_back(e.properties.size(), -1);
    l.corners.emplace_back(e.properties.size(), false);
    l.colour.emplace_back(e.properties.size(), -1);
    bool seen[3] = {false, false, false}, list_seen = false;
    for (std::size_t pi = 0; pi < e.properties.size(); ++pi) {
      const ply_property& p = e.properties[pi];
      if (vertex && (p.name == "x" || p.name == "y" || p.name == "z")) {
        const int k = p.name[0] - 'x';
        if (p.count) fail(file, "PLY vertex property '" + p.name + "' is a list, expected a number");
        if (seen[k]) fail(file, "PLY vertex property '" + p.name + "' is declared twice");
        seen[k] = true;
        l.axis[ei][pi] = k;
      }
      if ((vertex || face) && !p.count && colour_channel(p.name) >= 0) {
        l.colour[ei][pi] = colour_channel(p.name);
        (vertex ? l.vertex_colours : l.face_colours) = true;
      }
      if (face && !list_seen && (p.name == "vertex_indices" || p.name == "vertex_index")) {
        if (!p.count) fail(file, "PLY face property '" + p.name + "' is not a list");
        if (!p.integer())
          fail(file, "PLY face property '" + p.name + "' holds " + p.type_name + " values, expected integers");
        l.corners[ei][pi] = list_seen = true;
      }
    }
    if (vertex)
      for (int k = 0; k < 3; ++k)
        if (!seen[k]) fail(file, std::string("PLY vertex element has no '") + char('x' + k) + "' property");
    if (face && !list_seen) fail(file, "PLY face element has no 'vertex_indices' list");
  }
  if (l.vertex_element == SIZE_MAX) fail(file, "PLY file has no 'vertex' element");
  l.vertex_count = h.elements[l.vertex_element].count;
  if (l.vertex_count > max_vertices) fail(file, "too many vertices (" + std::to_string(l.vertex_count) + ")");
  return l;
}

/// Ascii PLY: one element per line, each with exactly the values its header declares, each
/// a number of its declared kind. Positions must be finite, corners valid vertex numbers.
void read_ply_ascii(const fs::path& file, std::string_view bytes, const ply_header& h, const ply_layout& l,
                    raw_mesh& raw) {
  line_cursor lines(bytes.substr(h.data_offset));
  std::string_view line;
  const std::size_t data_bytes = bytes.size() - h.data_offset;
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const ply_element& e = h.elements[ei];
    const bool vertex = ei == l.vertex_element, face = ei == l.face_element;
    if (vertex) raw.vertices.reserve(bounded(e.count, data_bytes, 6)); // "0 0 0\n"
    if (face) {
      raw.polygon_end.reserve(bounded(e.count, data_bytes, 8)); // "3 0 1 2\n"
      raw.corners.reserve(3 * raw.polygon_end.capacity());
    }
    if (e.properties.empty()) continue; // no values: no lines
    for (std::uint64_t i = 0; i < e.count; ++i) {
      do {
        if (!lines.next(line)) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
      } while (blank(line));
      std::string_view rest = line;
      bool short_line = false;
      glm::dvec3 position(0.0);
      std::array<std::uint8_t, 3> rgb{0, 0, 0};
      for (std::size_t pi = 0; pi < e.properties.size() && !short_line; ++pi) {
        const ply_property& p = e.properties[pi];
        std::uint64_t values = 1;
        if (p.count) {
          const std::string_view n = next_token(rest);
          if (n.empty()) { short_line = true; break; }
          const auto len = parse_integer(n);
          if (!len || *len < 0)
            fail(file, ply_element_noun(e, false) + " " + std::to_string(i) + ": bad list length " + quoted(n));
          values = static_cast<std::uint64_t>(*len);
        }
        for (std::uint64_t k = 0; k < values; ++k) {
          const std::string_view t = next_token(rest);
          if (t.empty()) { short_line = true; break; }
          if (l.axis[ei][pi] >= 0) {
            position[l.axis[ei][pi]] = parse_coordinate(file, i, t);
            continue;
          }
          const auto where = [&] {
            return ply_element_noun(e, false) + " " + std::to_string(i) + ": '" + p.name + "' value " + quoted(t);
          };
          if (!p.integer()) {
            if (!is_number(t)) fail(file, where() + " is not a number");
            if (const int ch = l.colour[ei][pi]; ch >= 0) rgb[ch] = colour_byte(std::strtod(std::string(t).c_str(), nullptr), false);
            continue;
          }
          const auto v = parse_integer(t);
          if (!v) fail(file, where() + " is not an integer");
          if (!fits(p.type, *v)) fail(file, where() + " does not fit its type, " + p.type_name);
          if (const int ch = l.colour[ei][pi]; ch >= 0) rgb[ch] = colour_byte(double(*v), true);
          if (l.corners[ei][pi]) {
            if (*v < 0 || static_cast<std::uint64_t>(*v) >= l.vertex_count)
              fail(file, face_index_error(i, *v, l.vertex_count));
            raw.corners.push_back(static_cast<std::uint32_t>(*v));
          }
        }
      }
      if (short_line) {
        std::string_view later;
        bool more = false;
        while (!more && lines.next(later)) more = !blank(later);
        if (!more) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
        fail(file, ply_element_noun(e, false) + " " + std::to_string(i) + " has fewer values than the header declares");
      }
      if (!blank(rest))
        fail(file, ply_element_noun(e, false) + " " + std::to_string(i) + " has more values than the header declares");
      if (vertex) raw.vertices.push_back(position);
      if (face) raw.polygon_end.push_back(raw.corners.size());
      if ((vertex && l.vertex_colours) || (face && l.face_colours)) (vertex ? raw.vertex_colors : raw.face_colors).push_back(rgb);
    }
  }
}

/// Binary PLY: walks every record, reading positions and corners and checking each against
/// the bytes left, so a short file fails naming the element it ends in.
void read_ply_binary(const fs::path& file, std::string_view bytes, const ply_header& h, const ply_layout& l,
                     raw_mesh& raw, const load_progress& progress) {
  // Every 65,536 records: a few calls a second at most, none on a small file.
  const auto tick = [&](std::uint64_t i, const char* at) {
    if ((i & 0xffff) == 0xffff) progress.parsed(static_cast<std::size_t>(at - bytes.data()));
  };
  const bool big = h.encoding == ply_header::binary_be;
  const char* p = bytes.data() + h.data_offset;
  const char* const end = bytes.data() + bytes.size();
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const ply_element& e = h.elements[ei];
    const bool vertex = ei == l.vertex_element, face = ei == l.face_element;
    std::uint64_t fixed = 0; // bytes per record when no property is a list
    bool has_list = false;
    for (const ply_property& q : e.properties) {
      has_list |= q.count.has_value();
      fixed += q.count ? ply_size(*q.count) : ply_size(q.type);
    }
    const auto left = static_cast<std::uint64_t>(end - p);
    if (!has_list && fixed != 0 && left / fixed < e.count)
      fail(file, truncated(e.count, left / fixed, ply_element_noun(e, true)));
    if (!vertex && !face && !has_list) {
      p += fixed * e.count;
      continue;
    }
    if (vertex) raw.vertices.reserve(bounded(e.count, left, std::max<std::uint64_t>(fixed, 1)));
    if (vertex && !has_list) { // fixed records: each axis (and colour channel) at a known offset
      std::size_t offset[3] = {0, 0, 0}, colour_offset[3] = {0, 0, 0}, at = 0;
      ply_type type[3] = {}, colour_type[3] = {};
      bool channel[3] = {false, false, false}, colour_integer[3] = {false, false, false};
      for (std::size_t pi = 0; pi < e.properties.size(); ++pi) {
        if (const int k = l.axis[ei][pi]; k >= 0) {
          offset[k] = at;
          type[k] = e.properties[pi].type;
        }
        if (const int k = l.colour[ei][pi]; k >= 0) {
          colour_offset[k] = at;
          colour_type[k] = e.properties[pi].type;
          colour_integer[k] = e.properties[pi].integer();
          channel[k] = true;
        }
        at += ply_size(e.properties[pi].type);
      }
      if (l.vertex_colours) raw.vertex_colors.reserve(raw.vertices.capacity());
      for (std::uint64_t i = 0; i < e.count; ++i, p += fixed) {
        tick(i, p);
        glm::dvec3 position;
        for (int k = 0; k < 3; ++k) {
          position[k] = ply_load_double(p + offset[k], type[k], big);
          check_finite(file, [&] { return "vertex " + std::to_string(i); }, position[k]);
        }
        raw.vertices.push_back(position);
        if (l.vertex_colours) {
          std::array<std::uint8_t, 3> rgb{0, 0, 0};
          for (int k = 0; k < 3; ++k)
            if (channel[k])
              rgb[k] = colour_byte(ply_load_double(p + colour_offset[k], colour_type[k], big), colour_integer[k]);
          raw.vertex_colors.push_back(rgb);
        }
      }
      continue;
    }
    const bool tight = face && e.properties.size() == 1 && !big && *e.properties[0].count == ply_type::u8 &&
                       (e.properties[0].type == ply_type::i32 || e.properties[0].type == ply_type::u32);
    if (tight) {
      raw.triangles.reserve(bounded(e.count, left, 13)); // "3 a b c": 13 bytes
    } else if (face) {
      raw.polygon_end.reserve(bounded(e.count, left, 4));
      raw.corners.reserve(3 * raw.polygon_end.capacity());
    }
    if (tight) {
      // The common layout (`list uchar int vertex_indices` alone, little-endian), in one tight
      // loop, triangles straight into raw.triangles until another polygon comes; the general
      // loop below gives the same result for it.
      const bool is_signed = e.properties[0].type == ply_type::i32;
      const auto corner = [&](std::uint64_t i, const char* at) {
        std::uint32_t u;
        std::memcpy(&u, at, 4);
        const std::int64_t v = is_signed ? std::int64_t{static_cast<std::int32_t>(u)} : std::int64_t{u};
        if (v < 0 || static_cast<std::uint64_t>(v) >= l.vertex_count) fail(file, face_index_error(i, v, l.vertex_count));
        return static_cast<std::uint32_t>(v);
      };
      bool all_triangles = true;
      for (std::uint64_t i = 0; i < e.count; ++i) {
        tick(i, p);
        if (p == end) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
        const std::size_t n = static_cast<unsigned char>(*p++);
        if (static_cast<std::size_t>(end - p) / 4 < n) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
        if (n == 3 && all_triangles) {
          raw.triangles.push_back({corner(i, p), corner(i, p + 4), corner(i, p + 8)});
          p += 12;
          continue;
        }
        if (all_triangles) {
          raw.spill_triangles();
          all_triangles = false;
        }
        for (std::size_t k = 0; k < n; ++k, p += 4) raw.corners.push_back(corner(i, p));
        raw.polygon_end.push_back(raw.corners.size());
      }
      continue;
    }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      tick(i, p);
      glm::dvec3 position(0.0);
      std::array<std::uint8_t, 3> rgb{0, 0, 0};
      for (std::size_t pi = 0; pi < e.properties.size(); ++pi) {
        const ply_property& q = e.properties[pi];
        const std::size_t size = ply_size(q.type);
        std::uint64_t n = 1;
        if (q.count) {
          const std::size_t count_size = ply_size(*q.count);
          if (static_cast<std::size_t>(end - p) < count_size) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
          const std::int64_t len = ply_load_integer(p, *q.count, big);
          if (len < 0) fail(file, ply_element_noun(e, false) + " " + std::to_string(i) + ": negative list length");
          p += count_size;
          n = static_cast<std::uint64_t>(len);
        }
        if (static_cast<std::uint64_t>(end - p) / size < n) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
        if (l.axis[ei][pi] >= 0) {
          position[l.axis[ei][pi]] = ply_load_double(p, q.type, big);
        } else if (l.colour[ei][pi] >= 0) {
          rgb[l.colour[ei][pi]] = colour_byte(ply_load_double(p, q.type, big), q.integer());
        } else if (l.corners[ei][pi]) {
          for (std::uint64_t k = 0; k < n; ++k) {
            const std::int64_t v = ply_load_integer(p + k * size, q.type, big);
            if (v < 0 || static_cast<std::uint64_t>(v) >= l.vertex_count)
              fail(file, face_index_error(i, v, l.vertex_count));
            raw.corners.push_back(static_cast<std::uint32_t>(v));
          }
        }
        p += n * size;
      }
      if (vertex) {
        for (int k = 0; k < 3; ++k) check_finite(file, [&] { return "vertex " + std::to_string(i); }, position[k]);
        raw.vertices.push_back(position);
      }
      if (face) raw.polygon_end.push_back(raw.corners.size());
      if ((vertex && l.vertex_colours) || (face && l.face_colours)) (vertex ? raw.vertex_colors : raw.face_colors).push_back(rgb);
    }
  }
}

void read_ply(const fs::path& file, std::string_view bytes, raw_mesh& raw, std::vector<std::string>& warnings,
              const load_progress& progress) {
  const ply_header h = parse_ply_header(file, bytes, warnings);
  const ply_layout l = ply_layout_of(file, h);
  if (h.encoding == ply_header::ascii) read_ply_ascii(file, bytes, h, l, raw);
  else read_ply_binary(file, bytes, h, l, raw, progress);
}

// ---- OFF -------------------------------------------------------------------------------

/// [ST][C][N]OFF, ascii: comments ('#' to end of line) anywhere, counts on the keyword line
/// or the next, vertex lines with extra values (colors, normals, texture coordinates) and
/// face lines with colors after the corners.
void read_off(const fs::path& file, std::string_view text, raw_mesh& raw) {
  line_cursor lines(text);
  // Next line with content, comment cut off; false at end of file.
  auto next = [&](std::string_view& line) {
    while (lines.next(line)) {
      if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
      if (!blank(line)) return true;
    }
    return false;
  };
  std::string_view line;
  if (!next(line)) fail(file, "not an OFF file (no OFF keyword)");
  std::string_view rest = line;
  const std::string_view keyword = next_token(rest);
  std::string_view k = keyword;
  if (k.substr(0, 2) == "ST") k.remove_prefix(2);
  if (!k.empty() && k[0] == 'C') k.remove_prefix(1);
  if (!k.empty() && k[0] == 'N') k.remove_prefix(1);
  if (k != "OFF") {
    if (k.size() > 3 && k.substr(k.size() - 3) == "OFF")
      fail(file, "unsupported OFF variant " + quoted(keyword) + " (only 3-D vertices)");
    fail(file, "not an OFF file (first word is " + quoted(keyword) + ")");
  }
  std::string_view counts = rest;
  if (!blank(counts)) {
    if (std::string_view r = counts; next_token(r) == "BINARY") fail(file, "binary OFF is not supported");
  } else if (!next(counts)) {
    fail(file, "OFF header has no vertex and face counts");
  }
  std::uint64_t n[3] = {0, 0, 0};
  std::size_t given = 0;
  for (std::string_view t = next_token(counts); !t.empty(); t = next_token(counts)) {
    const auto v = parse_integer(t);
    if (!v || *v < 0 || given == 3) fail(file, "bad OFF counts line (expected: vertices faces edges)");
    n[given++] = static_cast<std::uint64_t>(*v);
  }
  if (given < 2) fail(file, "OFF header has no vertex and face counts");
  if (n[0] > max_vertices) fail(file, "too many vertices (" + std::to_string(n[0]) + ")");
  raw.vertices.reserve(bounded(n[0], text.size(), 6));
  raw.polygon_end.reserve(bounded(n[1], text.size(), 8));
  raw.corners.reserve(3 * raw.polygon_end.capacity());

  for (std::uint64_t i = 0; i < n[0]; ++i) {
    if (!next(line)) fail(file, truncated(n[0], i, "vertices"));
    rest = line;
    glm::dvec3 position;
    for (int c = 0; c < 3; ++c) {
      const std::string_view t = next_token(rest);
      if (t.empty()) {
        std::string_view later;
        if (!next(later)) fail(file, truncated(n[0], i, "vertices"));
        fail(file, "vertex " + std::to_string(i) + " has fewer than 3 coordinates");
      }
      position[c] = parse_coordinate(file, i, t);
    }
    raw.vertices.push_back(position);
  }
  for (std::uint64_t f = 0; f < n[1]; ++f) {
    if (!next(line)) fail(file, truncated(n[1], f, "faces"));
    rest = line;
    const std::string_view first = next_token(rest);
    const auto corners = parse_integer(first);
    if (!corners || *corners < 0)
      fail(file, "face " + std::to_string(f) + ": corner count " + quoted(first) + " is not a number");
    for (long long c = 0; c < *corners; ++c) {
      const std::string_view t = next_token(rest);
      if (t.empty()) {
        std::string_view later;
        if (!next(later)) fail(file, truncated(n[1], f, "faces"));
        fail(file, "face " + std::to_string(f) + " lists fewer than " + std::to_string(*corners) + " corners");
      }
      const auto v = parse_integer(t);
      if (!v) fail(file, "face " + std::to_string(f) + ": vertex index " + quoted(t) + " is not an integer");
      if (*v < 0 || static_cast<std::uint64_t>(*v) >= n[0]) fail(file, face_index_error(f, *v, static_cast<std::size_t>(n[0])));
      raw.corners.push_back(static_cast<std::uint32_t>(*v));
    }
    raw.polygon_end.push_back(raw.corners.size()); // what follows the corners (a color) is ignored
  }
}

// ---- OBJ -------------------------------------------------------------------------------

/// The vertex number of an OBJ corner "v", "v/vt", "v//vn" or "v/vt/vn"; nullopt unless v is
/// an integer and vt, vn are empty or integers.
std::optional<long long> obj_corner_vertex(std::string_view corner) {
  std::string_view parts[3];
  std::size_t n = 0;
  while (true) {
    if (n == 3) return std::nullopt;
    const std::size_t slash = corner.find('/');
    parts[n++] = corner.substr(0, slash);
    if (slash == std::string_view::npos) break;
    corner.remove_prefix(slash + 1);
  }
  const auto v = parse_integer(parts[0]);
  constexpr long long limit = std::numeric_limits<std::int32_t>::max();
  if (!v || *v < -limit || *v > limit) return std::nullopt;
  for (std::size_t k = 1; k < n; ++k)
    if (!parts[k].empty() && !parse_integer(parts[k])) return std::nullopt;
  return v;
}

/// 'v' and 'f' lines; everything else (vt, vn, g, o, s, usemtl, mtllib, l, p) is skipped.
/// '#' starts a comment anywhere. Corner numbers may be relative (negative: counted back from
/// the last 'v' line so far) and may refer forward, so they are checked once all are read.
void read_obj(const fs::path& file, std::string_view text, raw_mesh& raw) {
  line_cursor lines(text);
  std::string_view line;
  std::vector<long long> corners; // 1-based, resolved; checked at the end (grows as read: a reserve
                                  // from the file's size would take its size again for any file)
  std::size_t vertices = 0, faces = 0; // OBJ counts both from 1
  while (lines.next(line)) {
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    std::string_view rest = line;
    const std::string_view key = next_token(rest);
    if (key == "v") {
      ++vertices;
      glm::dvec3 position;
      for (int c = 0; c < 3; ++c) {
        const std::string_view t = next_token(rest);
        if (t.empty()) fail(file, "vertex " + std::to_string(vertices) + " has fewer than 3 coordinates");
        position[c] = parse_coordinate(file, vertices, t);
      }
      raw.vertices.push_back(position); // a w or a color after x y z is ignored
      if (raw.vertices.size() > max_vertices) fail(file, "too many vertices");
    } else if (key == "f") {
      ++faces;
      for (std::string_view corner = next_token(rest); !corner.empty(); corner = next_token(rest)) {
        const auto v = obj_corner_vertex(corner);
        if (!v) fail(file, "face " + std::to_string(faces) + ": bad corner " + quoted(corner));
        corners.push_back(*v < 0 ? static_cast<long long>(vertices) + *v + 1 : *v);
      }
      raw.polygon_end.push_back(corners.size());
    }
  }
  raw.corners.resize(corners.size());
  for (std::size_t p = 0, c = 0; p < raw.polygon_end.size(); ++p)
    for (; c < raw.polygon_end[p]; ++c) {
      if (corners[c] < 1 || static_cast<std::size_t>(corners[c]) > vertices)
        fail(file, face_index_error(p + 1, corners[c], vertices));
      raw.corners[c] = static_cast<std::uint32_t>(corners[c] - 1);
    }
}

// ---- STL -------------------------------------------------------------------------------

/// What starts an ascii STL, by its grammar: "solid" (any case) as the first word, then, after
/// the rest of that line (the name, maybe none), "facet" or "endsolid". Line ends may be "\n",
/// "\r\n" or "\r". Empty when it is ascii STL; otherwise why not, for the error message.
std::string not_ascii_stl(std::string_view bytes) {
  const auto space = [](char c) { return is_space(c) || c == '\n'; };
  const auto word_at = [&](std::size_t& i) {
    while (i < bytes.size() && space(bytes[i])) ++i;
    const std::size_t b = i;
    while (i < bytes.size() && !space(bytes[i])) ++i;
    return lowercase(bytes.substr(b, i - b));
  };
  if (bytes.substr(0, 1024).find('\0') != std::string_view::npos) return "it holds NUL bytes";
  std::size_t i = 0;
  if (word_at(i) != "solid") return "it does not start with 'solid'";
  while (i < bytes.size() && bytes[i] != '\n' && bytes[i] != '\r') ++i; // the solid's name
  const std::size_t at = i;
  const std::string second = word_at(i);
  if (second == "facet" || second == "endsolid") return {};
  std::size_t b = at;
  while (b < bytes.size() && space(bytes[b])) ++b;
  return "'solid' is followed by " + (second.empty() ? std::string("nothing") : quoted(bytes.substr(b, i - b))) +
         ", not 'facet' or 'endsolid'";
}

/// Binary exactly when the size is 84 + 50 * (header count), whatever the 80-byte header says
/// (many binary exporters start it with "solid"); otherwise ascii, recognised by its grammar
/// (not_ascii_stl). Every corner becomes its own vertex; read_mesh welds equal points afterwards.
void read_stl(const fs::path& file, std::string_view bytes, raw_mesh& raw) {
  const std::uint64_t size = bytes.size();
  if (size >= 84) {
    const std::uint64_t n = load<std::uint32_t>(bytes.data() + 80, false);
    if (84 + 50 * n == size) {
      if (3 * n > max_vertices) fail(file, "too many triangles (" + std::to_string(n) + ")");
      raw.vertices.reserve(3 * n);
      for (std::uint64_t t = 0; t < n; ++t)
        for (std::uint64_t c = 0; c < 3; ++c) {
          glm::dvec3 position;
          for (std::uint64_t k = 0; k < 3; ++k) {
            position[k] = load<float>(bytes.data() + 84 + 50 * t + 12 + 12 * c + 4 * k, false);
            check_finite(file, [&] { return "vertex " + std::to_string(3 * t + c) + " (triangle " + std::to_string(t) + ")"; },
                         position[k]);
          }
          raw.corners.push_back(static_cast<std::uint32_t>(raw.vertices.size()));
          raw.vertices.push_back(position);
        }
      for (std::uint64_t t = 1; t <= n; ++t) raw.polygon_end.push_back(3 * t);
      return;
    }
  }
  if (const std::string why = not_ascii_stl(bytes); !why.empty()) {
    const std::string ascii = "not ascii STL (" + why + ")";
    if (size < 84) fail(file, ascii + ", and too short for binary STL (" + std::to_string(size) + " bytes, at least 84)");
    const std::uint64_t n = load<std::uint32_t>(bytes.data() + 80, false);
    const std::uint64_t want = 84 + 50 * n;
    if (size < want)
      fail(file, ascii + ", and as binary STL " + truncated(n, (size - 84) / 50, "triangles") + " (" + std::to_string(size) +
                     " bytes, needs " + std::to_string(want) + ")");
    fail(file, ascii + ", and as binary STL its size mismatches the header: it declares " + std::to_string(n) + " triangles (" +
                   std::to_string(want) + " bytes) but the file has " + std::to_string(size) + " bytes");
  }
  // Old Mac line ends ("\r" alone): lines are split at "\n" below.
  std::string cr_only;
  if (bytes.find('\n') == std::string_view::npos && bytes.find('\r') != std::string_view::npos) {
    cr_only.assign(bytes);
    std::replace(cr_only.begin(), cr_only.end(), '\r', '\n');
    bytes = cr_only;
  }
  // Ascii: one or more "solid [name]" ... "endsolid [name]" blocks of
  // "facet normal n n n / outer loop / vertex x y z (three times) / endloop / endfacet".
  // Keywords in any case; the normal is ignored (read_mesh takes winding from the corners).
  enum class expect { solid, facet, outer, vertex, endloop, endfacet };
  expect state = expect::solid;
  line_cursor lines(bytes);
  std::string_view line;
  std::size_t triangles = 0, corner = 0;
  bool any_solid = false;
  while (lines.next(line)) {
    std::string_view rest = line;
    const std::string_view word = next_token(rest);
    if (word.empty()) continue;
    const std::string key = lowercase(word);
    const auto unexpected = [&](const char* wanted) {
      fail(file, "ascii STL line " + std::to_string(lines.number()) + ": expected " + wanted + ", found " +
                     quoted(line) + " (triangle " + std::to_string(triangles) + ")");
    };
    switch (state) {
    case expect::solid:
      if (key != "solid") unexpected("'solid'");
      any_solid = true;
      state = expect::facet;
      break;
    case expect::facet:
      if (key == "endsolid") state = expect::solid;
      else if (key == "facet") state = expect::outer;
      else unexpected("'facet' or 'endsolid'");
      break;
    case expect::outer:
      if (key != "outer" || lowercase(next_token(rest)) != "loop") unexpected("'outer loop'");
      state = expect::vertex;
      corner = 0;
      break;
    case expect::vertex: {
      if (key != "vertex") unexpected("'vertex'");
      glm::dvec3 position;
      const std::size_t number = raw.vertices.size();
      for (int k = 0; k < 3; ++k) {
        const std::string_view t = next_token(rest);
        if (t.empty()) fail(file, "vertex " + std::to_string(number) + " has fewer than 3 coordinates");
        position[k] = parse_coordinate(file, number, t);
      }
      if (number >= max_vertices) fail(file, "too many triangles");
      raw.corners.push_back(static_cast<std::uint32_t>(number));
      raw.vertices.push_back(position);
      if (++corner == 3) state = expect::endloop;
      break;
    }
    case expect::endloop:
      if (key != "endloop") unexpected("'endloop' after three vertices");
      state = expect::endfacet;
      break;
    case expect::endfacet:
      if (key != "endfacet") unexpected("'endfacet'");
      raw.polygon_end.push_back(raw.corners.size());
      ++triangles;
      state = expect::facet;
      break;
    }
  }
  if (state != expect::solid || !any_solid) {
    if (state == expect::facet)
      fail(file, "truncated: ascii STL holds " + std::to_string(triangles) + " triangles and no 'endsolid'");
    fail(file, "truncated: ascii STL ends inside triangle " + std::to_string(triangles));
  }
}

// ---- our clean-up ----------------------------------------------------------------------

/// Merges vertices with identical coordinates (+0 and -0 alike); keeps first occurrences
/// in order and renumbers the corners.
void weld_exact(raw_mesh& raw) {
  struct key_hash {
    std::size_t operator()(const glm::dvec3& v) const {
      std::size_t h = 0;
      for (int i = 0; i < 3; ++i)
        h = h * 0x9E3779B97F4A7C15ull + std::hash<double>{}(v[i] + 0.0); // + 0.0 folds -0 into +0
      return h;
    }
  };
  std::unordered_map<glm::dvec3, std::uint32_t, key_hash> first;
  first.reserve(raw.vertices.size());
  std::vector<std::uint32_t> remap(raw.vertices.size());
  std::vector<glm::dvec3> kept;
  kept.reserve(raw.vertices.size());
  for (std::size_t i = 0; i < raw.vertices.size(); ++i) {
    const auto [it, fresh] = first.try_emplace(raw.vertices[i] + glm::dvec3(0.0), static_cast<std::uint32_t>(kept.size()));
    if (fresh) kept.push_back(raw.vertices[i]);
    remap[i] = it->second;
  }
  if (kept.size() == raw.vertices.size()) return;
  for (std::uint32_t& c : raw.corners) c = remap[c];
  raw.vertices = std::move(kept);
}

/// Undirected edges used by more than two triangles. Groups edges by their smaller
/// vertex (counting sort), so the cost is linear apart from sorting tiny groups.
std::size_t count_non_manifold_edges(const triangle_mesh& m) {
  const std::size_t nv = m.vertices.size();
  std::vector<std::size_t> start(nv + 1, 0); // edges of vertex v: other[start[v], start[v + 1])
  for (const auto& f : m.faces)
    for (std::size_t k = 0; k < 3; ++k) ++start[std::min(f[k], f[(k + 1) % 3]) + 1];
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::size_t> fill(start.begin(), start.end() - 1);
  std::vector<std::uint32_t> other(3 * m.faces.size());
  for (const auto& f : m.faces)
    for (std::size_t k = 0; k < 3; ++k) {
      const std::uint32_t a = f[k], b = f[(k + 1) % 3];
      other[fill[std::min(a, b)]++] = std::max(a, b);
    }
  std::size_t count = 0;
  for (std::size_t v = 0; v < nv; ++v) {
    const auto first = other.begin() + static_cast<std::ptrdiff_t>(start[v]);
    const auto last = other.begin() + static_cast<std::ptrdiff_t>(start[v + 1]);
    std::sort(first, last);
    for (auto run = first; run != last;) {
      const auto next = std::find_if(run, last, [&](std::uint32_t x) { return x != *run; });
      if (next - run > 2) ++count;
      run = next;
    }
  }
  return count;
}

} // namespace

std::string precision_warning(const triangle_mesh& mesh) {
  if (mesh.vertices.empty()) return {};
  glm::dvec3 lo = mesh.vertices[0], hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const double extent = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  const double far = std::max({std::abs(lo.x), std::abs(lo.y), std::abs(lo.z), std::abs(hi.x), std::abs(hi.y), std::abs(hi.z)});
  if (!(extent > 0.0)) return {};
  const double held = far * std::numeric_limits<double>::epsilon() / extent; // a coordinate's step, in extents
  if (held <= 1e-7) return {};
  char text[320];
  std::snprintf(text, sizeof text,
                "warning: the model lies %.3g from the origin, %.3g times its extent; its coordinates hold its shape "
                "only to %.2g of its extent, so codes and pixels may differ from the same model nearer the origin "
                "(docs/numerics.md)",
                far, far / extent, held);
  return text;
}

triangle_mesh read_mesh(const std::filesystem::path& file, mesh_load_report* report,
                        const std::function<void(double)>& hear) {
  const mesh_format fmt = format_of(file);
  const bool gzipped = is_gzipped(file);
  const bool text = fmt == mesh_format::obj || fmt == mesh_format::off;
  const auto refuse_nul = [&](std::size_t at) {
    fail(file, std::string("not a text ") + (fmt == mesh_format::obj ? "OBJ" : "OFF") + " file (a NUL byte at offset " +
                   std::to_string(at) + (gzipped ? " once inflated" : "") + ")");
  };
  if (text && !gzipped) {
    std::error_code ec;
    if (fs::is_regular_file(file, ec))
      if (const auto at = early_nul(file, 1 << 16)) refuse_nul(*at);
  }
  raw_mesh raw;
  mesh_load_report r;
  { // the file's bytes are let go as soon as they are parsed
    load_progress progress{&hear};
    std::optional<file_bytes> contents(std::in_place, file, &progress);
    std::string inflated;
    std::string_view bytes = contents->view();
    if (gzipped) {
      inflated = inflate_all(file, bytes);
      contents.reset();
      bytes = inflated;
      if (bytes.empty()) fail(file, "empty once inflated");
      if (text)
        if (const auto at = nul_in_text(bytes.substr(0, 1 << 16))) refuse_nul(*at);
      progress.total = bytes.size(); // parsing counts in inflated bytes
    }
    switch (fmt) {
    case mesh_format::ply: read_ply(file, bytes, raw, r.warnings, progress); break;
    case mesh_format::off: read_off(file, bytes, raw); break;
    case mesh_format::obj: read_obj(file, bytes, raw); break;
    case mesh_format::stl: read_stl(file, bytes, raw); break;
    }
    progress.parsed(bytes.size());
  }

  r.format = format_name(fmt);
  if (fmt == mesh_format::stl) weld_exact(raw);
  r.file_vertices = raw.vertices.size();
  triangle_mesh mesh;
  const bool as_triangles = !raw.triangles.empty();
  if (as_triangles) { // every polygon a triangle (binary PLY): kept in place, minus repeats
    r.file_polygons = raw.triangles.size();
    mesh.faces = std::move(raw.triangles);
    const auto kept = std::remove_if(mesh.faces.begin(), mesh.faces.end(), [](const std::array<std::uint32_t, 3>& t) {
      return t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
    });
    r.dropped_polygons = static_cast<std::size_t>(mesh.faces.end() - kept);
    mesh.faces.erase(kept, mesh.faces.end());
  }
  const std::size_t np = raw.polygon_end.size();
  if (!as_triangles) r.file_polygons = np;

  // Polygons to triangles, in file order: drop repeated consecutive corners (cyclically),
  // fan from the first corner, skip fan triangles that still repeat a corner (a pinched
  // polygon, corner repeated further apart, is otherwise fanned as it is); a polygon that
  // yields no triangle is dropped. A fan of k corners gives k - 2 triangles.
  if (np > 0) mesh.faces.reserve(raw.corners.size() >= 2 * np ? raw.corners.size() - 2 * np : np);
  std::vector<std::uint32_t> poly;
  const bool face_colours = !raw.face_colors.empty();
  std::vector<std::array<std::uint8_t, 3>> face_colour; // per triangle made, with face colours
  for (std::size_t p = 0, c = 0; p < np; ++p) {
    if (face_colours && p > 0) face_colour.resize(mesh.faces.size(), raw.face_colors[p - 1]); // the last polygon's triangles
    if (raw.polygon_end[p] - c == 3) { // a triangle: kept unless two corners repeat
      const std::uint32_t a = raw.corners[c], b = raw.corners[c + 1], d = raw.corners[c + 2];
      c += 3;
      if (a == b || b == d || a == d) ++r.dropped_polygons;
      else mesh.faces.push_back({a, b, d});
      continue;
    }
    poly.clear();
    for (; c < raw.polygon_end[p]; ++c)
      if (poly.empty() || poly.back() != raw.corners[c]) poly.push_back(raw.corners[c]);
    while (poly.size() > 1 && poly.back() == poly.front()) poly.pop_back();
    std::size_t made = 0;
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
      const std::uint32_t a = poly[0], b = poly[i], d = poly[i + 1];
      if (a == b || b == d || a == d) continue;
      mesh.faces.push_back({a, b, d});
      ++made;
    }
    if (made == 0) ++r.dropped_polygons;
    else if (poly.size() > 3) ++r.triangulated_polygons;
  }
  if (face_colours && np > 0) face_colour.resize(mesh.faces.size(), raw.face_colors[np - 1]);
  if (mesh.faces.empty()) fail(file, "no faces");

  // Keep referenced vertices only, in their original order (compacted in place: a vertex
  // only ever moves to a lower index).
  constexpr std::uint32_t unused = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> new_index(raw.vertices.size(), unused);
  for (const auto& f : mesh.faces)
    for (std::uint32_t v : f) new_index[v] = 0;
  std::size_t kept = 0;
  const bool vertex_colours = raw.vertex_colors.size() == raw.vertices.size() && !raw.vertex_colors.empty();
  for (std::size_t v = 0; v < raw.vertices.size(); ++v)
    if (new_index[v] != unused) {
      new_index[v] = static_cast<std::uint32_t>(kept);
      if (vertex_colours) raw.vertex_colors[kept] = raw.vertex_colors[v];
      raw.vertices[kept++] = raw.vertices[v];
    }
  r.unreferenced_vertices = raw.vertices.size() - kept;
  raw.vertices.resize(kept);
  mesh.vertices = std::move(raw.vertices);
  if (vertex_colours) {
    raw.vertex_colors.resize(kept);
    mesh.colors = std::move(raw.vertex_colors);
  }
  if (r.unreferenced_vertices != 0)
    for (auto& f : mesh.faces)
      for (std::uint32_t& v : f) v = new_index[v];
  // Face colours become vertex colours: a vertex whose faces differ in colour is repeated, one
  // copy a colour (same position), so each triangle is drawn flat in its own. They win over
  // vertex colours when a file has both.
  if (face_colours) {
    std::unordered_map<std::uint64_t, std::uint32_t> copy; // (vertex, colour) -> new vertex
    copy.reserve(mesh.vertices.size());
    std::vector<glm::dvec3> vertices;
    std::vector<std::array<std::uint8_t, 3>> colors;
    vertices.reserve(mesh.vertices.size());
    colors.reserve(mesh.vertices.size());
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      const auto& c = face_colour[f];
      const std::uint64_t rgb = std::uint64_t{c[0]} << 16 | std::uint64_t{c[1]} << 8 | c[2];
      for (std::uint32_t& v : mesh.faces[f]) {
        const auto [it, fresh] = copy.try_emplace(std::uint64_t{v} << 24 | rgb, static_cast<std::uint32_t>(vertices.size()));
        if (fresh) {
          vertices.push_back(mesh.vertices[v]);
          colors.push_back(c);
        }
        v = it->second;
      }
    }
    r.colour_split_vertices = vertices.size() - mesh.vertices.size();
    mesh.vertices = std::move(vertices);
    mesh.colors = std::move(colors);
  }

  // Renderers draw positions relative to the centre in float: an extent beyond float range
  // would draw nothing, silently.
  glm::dvec3 lo = mesh.vertices[0], hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  for (int k = 0; k < 3; ++k)
    if (!(hi[k] - lo[k] <= max_extent))
      fail(file, std::string("the model's extent along ") + char('x' + k) + " is " + shown(hi[k] - lo[k]) +
                     " units, beyond the largest ecove renders (1e30)");
  r.non_manifold_edges = count_non_manifold_edges(mesh);

  if (report) *report = std::move(r);
  return mesh;
}

} // namespace ecove::geometry
