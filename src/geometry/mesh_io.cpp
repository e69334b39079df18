/// read_mesh: OpenMesh's readers fill a collecting importer; validation, triangulation,
/// welding and clean-up are ours. This is the only file in ecove that names OpenMesh types.
///
/// OpenMesh 9's text readers do not stop on bad input: after a failed `>>` they go on with
/// stale or uninitialised counters (a header-only OFF loops for ever, a truncated OFF can ask
/// for billions of corners, a truncated ascii PLY repeats its last face, "nan" derails every
/// later value). So each format is first checked here, on the raw bytes, for what OpenMesh
/// cannot survive; OpenMesh only ever sees input it reads correctly.
///
/// Element numbers in messages count from 0 in file order (PLY, OFF, STL); OBJ numbers
/// vertices and faces from 1, as OBJ itself does.

#include "geometry/mesh_io.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh> // before any other OpenMesh header
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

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

mesh_format format_of(const fs::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".ply") return mesh_format::ply;
  if (ext == ".obj") return mesh_format::obj;
  if (ext == ".off") return mesh_format::off;
  if (ext == ".stl") return mesh_format::stl;
  const std::string shown = ext.empty() ? "no file extension" : "'" + file.extension().string() + "'";
  fail(file, "unknown mesh format " + shown + " (expected .ply, .obj, .off or .stl)");
}

/// The whole file in memory (read, not mapped: a file truncated while mapped would kill us
/// with SIGBUS). Throws naming the file when it is missing, unreadable or empty.
class file_bytes {
public:
  explicit file_bytes(const fs::path& file) {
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
      std::size_t done = 0;
      while (done < size_) {
        const ssize_t n = ::read(fd, data_.get() + done, size_ - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        done += static_cast<std::size_t>(n);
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

/// Checks one text coordinate the way OpenMesh will read it: into a float, so anything
/// beyond float range makes its stream fail. Throws naming the vertex.
void check_coordinate(const fs::path& file, std::size_t vertex, std::string_view t) {
  std::string_view digits = t;
  if (!digits.empty() && digits[0] == '+') digits.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  const std::string who = "vertex " + std::to_string(vertex);
  if (digits.empty() || end != digits.data() + digits.size() ||
      (ec != std::errc() && ec != std::errc::result_out_of_range))
    fail(file, who + ": coordinate " + quoted(t) + " is not a number");
  if (ec == std::errc::result_out_of_range) {
    if (std::abs(v) < 1.0) return; // underflow: reads as (nearly) zero
    fail(file, who + " has a coordinate outside float range (" + quoted(t) + ")");
  }
  if (std::isnan(v)) fail(file, who + " has a NaN coordinate");
  if (std::isinf(v)) fail(file, who + " has an infinite coordinate");
  if (std::abs(v) > std::numeric_limits<float>::max())
    fail(file, who + " has a coordinate outside float range (" + quoted(t) + ")");
}

/// Whether `>>` into a float reads all of t: a finite number within float range.
bool readable_as_float(std::string_view t) {
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || end != t.data() + t.size()) return false;
  if (ec == std::errc::result_out_of_range) return std::abs(v) < 1.0; // underflow reads as 0
  return ec == std::errc() && std::isfinite(v) && std::abs(v) <= std::numeric_limits<float>::max();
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

// ---- what our own pass over the bytes expects OpenMesh to deliver ----------------------

struct file_facts {
  std::optional<std::size_t> vertices; ///< PLY/OFF header, OBJ 'v' lines
  std::optional<std::size_t> polygons; ///< PLY/OFF header, OBJ 'f' lines, STL triangles
  std::string rewritten_off;           ///< non-empty: give OpenMesh this text instead of the file
};

// ---- PLY -------------------------------------------------------------------------------

struct ply_property {
  std::string name;
  std::string type;   ///< as the header spells it
  int size = 0;       ///< bytes of the scalar, or of each list entry
  int count_size = 0; ///< 0 for a scalar, else bytes of the list's length field
  bool count_signed = false;
  bool value_integer = false;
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

/// Size in bytes of a PLY scalar type name; 0 when unknown.
int ply_type_size(std::string_view t, bool* is_signed = nullptr, bool* is_integer = nullptr) {
  struct entry { std::string_view name; int size; bool is_signed, is_integer; };
  static constexpr entry types[] = {
      {"char", 1, true, true},    {"int8", 1, true, true},     {"uchar", 1, false, true},
      {"uint8", 1, false, true},  {"short", 2, true, true},    {"int16", 2, true, true},
      {"ushort", 2, false, true}, {"uint16", 2, false, true},  {"int", 4, true, true},
      {"int32", 4, true, true},   {"uint", 4, false, true},    {"uint32", 4, false, true},
      {"float", 4, true, false},  {"float32", 4, true, false}, {"double", 8, true, false},
      {"float64", 8, true, false}};
  for (const entry& e : types)
    if (e.name == t) {
      if (is_signed) *is_signed = e.is_signed;
      if (is_integer) *is_integer = e.is_integer;
      return e.size;
    }
  return 0;
}

/// How OpenMesh 9's PLY reader uses a property (it interprets only these names).
enum class ply_role { position, floating, color, integer, corners, other };

ply_role openmesh_role(const ply_element& e, const ply_property& p) {
  const std::string_view n = p.name;
  const bool vertex = e.name == "vertex", face = e.name == "face";
  if (vertex && (n == "x" || n == "y" || n == "z")) return ply_role::position;
  if (vertex && (n == "nx" || n == "ny" || n == "nz" || n == "u" || n == "v" || n == "s" || n == "t"))
    return ply_role::floating;
  if ((vertex || face) && (n == "red" || n == "green" || n == "blue" || n == "alpha")) return ply_role::color;
  if (vertex && n.substr(0, 8) == "diffuse_") return ply_role::color;
  if (face && (n == "vertex_indices" || n == "vertex_index")) return ply_role::corners;
  if (face && n == "texnumber") return ply_role::integer;
  return ply_role::other; // skipped word by word (ascii) or by its size (binary)
}

/// Parses the header line by line, as strictly as OpenMesh 9 needs: its header loop reads
/// tokens with `>>` and never checks failbit, so a missing or non-numeric version or count
/// makes it spin for ever, and a line with extra or missing words shifts what it reads.
ply_header parse_ply_header(const fs::path& file, std::string_view bytes) {
  ply_header h;
  line_cursor lines(bytes);
  std::string_view line;
  lines.next(line);
  if (std::string_view l = line, magic = next_token(l); (magic != "ply" && magic != "PLY") || !blank(l))
    fail(file, "not a PLY file (first line is not 'ply')");
  bool have_format = false;
  std::size_t openmesh_mark = 0; // where OpenMesh's stream stands before reading the next keyword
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
    // OpenMesh reads a comment's rest of line; otherwise it stops after the last word.
    openmesh_mark = key == "comment" ? lines.offset_in(bytes)
                                     : static_cast<std::size_t>(words.back().data() + words.back().size() - bytes.data());
    if (key == "comment") continue;
    if (key == "obj_info") {
      // OpenMesh reads obj_info text word by word, as keywords.
      for (std::string_view w : words)
        if (w == "comment" || w == "element" || w == "property" || w == "end_header")
          fail(file, "PLY obj_info line containing " + quoted(w) + " is not supported" + at);
      continue;
    }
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
        p.count_size = ply_type_size(words[2], &p.count_signed);
        bool count_integer = false;
        ply_type_size(words[2], nullptr, &count_integer);
        if (p.count_size == 0 || !count_integer)
          fail(file, "unsupported PLY list length type " + quoted(words[2]) + at);
        type = words[3];
      }
      p.size = ply_type_size(type, nullptr, &p.value_integer);
      if (p.size == 0) fail(file, "unsupported PLY property type " + quoted(type) + at);
      p.type = std::string(type);
      p.name = std::string(words.back());
      h.elements.back().properties.push_back(std::move(p));
    } else {
      fail(file, "unknown PLY header keyword " + quoted(key) + at);
    }
  }
  if (!have_format) fail(file, "PLY header has no format line");
  h.data_offset = lines.offset_in(bytes);
  // OpenMesh puts binary data 12 bytes after its mark ("\nend_header\n"), 14 if "\r\n" follows.
  if (h.encoding != ply_header::ascii) {
    const bool crlf = bytes.substr(openmesh_mark, 2) == "\r\n";
    if (openmesh_mark + (crlf ? 14 : 12) != h.data_offset)
      fail(file, "binary PLY header layout that OpenMesh's reader misreads (a comment, blank line or "
                 "trailing space right before end_header, or mixed line endings)");
  }

  // Layouts OpenMesh 9 misreads without complaint (it reads elements up to the faces).
  const bool binary = h.encoding != ply_header::ascii;
  const auto named = [&](const char* name) {
    return std::find_if(h.elements.begin(), h.elements.end(), [&](const ply_element& e) { return e.name == name; });
  };
  if (const auto f = named("face"), v = named("vertex"); f != h.elements.end() && v != h.elements.end() && f < v)
    fail(file, "PLY 'face' element before 'vertex' is not supported (OpenMesh's reader stops after the faces)");
  for (const ply_element& e : h.elements) {
    const bool face = e.name == "face";
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      const ply_property& p = e.properties[i];
      const ply_role role = openmesh_role(e, p);
      const bool corners = role == ply_role::corners;
      // Binary coordinates are read as floating point only; colors as float or integer only;
      // corners and texnumber as integers only.
      const bool floating = role == ply_role::position || role == ply_role::floating;
      if ((floating && binary && p.value_integer) ||
          (role == ply_role::color && !p.value_integer && p.size != 4) ||
          ((corners || role == ply_role::integer) && !p.value_integer))
        fail(file, "PLY property '" + p.name + "' of type " + p.type +
                       " is not supported (OpenMesh's reader would misread it)");
      if (corners && i != 0)
        fail(file, "PLY face properties before '" + p.name +
                       "' are not supported (OpenMesh's reader would misread them)");
      if (p.count_size && !corners && !(face && p.name == "texcoord"))
        fail(file, "PLY list property '" + p.name + "' in element '" + e.name +
                       "' is not supported (OpenMesh's reader would misread it)");
    }
    if (face) break;
  }
  return h;
}

std::string ply_element_noun(const ply_element& e, bool plural) {
  if (e.name == "vertex") return plural ? "vertices" : "vertex";
  if (e.name == "face") return plural ? "faces" : "face";
  return "'" + e.name + (plural ? "' elements" : "' element");
}

/// Ascii PLY: one element per line, each with exactly the values its header declares, and
/// every value OpenMesh extracts as a number must be one of the right kind (after a failed
/// `>>` it reads everything after from the wrong place, even a corner count of 2^32 - 1).
/// Positions must be finite, corners valid vertex numbers.
void check_ply_ascii(const fs::path& file, std::string_view bytes, const ply_header& h,
                     std::uint64_t vertex_count) {
  line_cursor lines(bytes.substr(h.data_offset));
  std::string_view line;
  for (const ply_element& e : h.elements) {
    std::vector<ply_role> roles;
    for (const ply_property& p : e.properties) roles.push_back(openmesh_role(e, p));
    for (std::uint64_t i = 0; i < e.count; ++i) {
      do {
        if (!lines.next(line)) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
      } while (blank(line));
      std::string_view rest = line;
      bool short_line = false;
      for (std::size_t pi = 0; pi < e.properties.size(); ++pi) {
        const ply_property& p = e.properties[pi];
        const ply_role role = roles[pi];
        std::uint64_t values = 1;
        if (p.count_size) {
          const std::string_view n = next_token(rest);
          const auto len = parse_integer(n);
          if (n.empty()) { short_line = true; break; }
          if (!len || *len < 0)
            fail(file, ply_element_noun(e, false) + " " + std::to_string(i) + ": bad list length " +
                           quoted(n));
          values = static_cast<std::uint64_t>(*len);
        }
        for (std::uint64_t k = 0; k < values; ++k) {
          const std::string_view t = next_token(rest);
          if (t.empty()) { short_line = true; break; }
          auto where = [&] {
            return ply_element_noun(e, false) + " " + std::to_string(i) + ": '" + p.name + "' value " + quoted(t);
          };
          const bool as_integer = role == ply_role::corners || role == ply_role::integer ||
                                  (role == ply_role::color && p.value_integer);
          if (role == ply_role::position) {
            check_coordinate(file, i, t);
          } else if (role == ply_role::floating || role == ply_role::color) {
            if (!as_integer && !readable_as_float(t)) fail(file, where() + " is not a float");
          }
          if (as_integer) {
            const auto v = parse_integer(t);
            if (!v || *v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max())
              fail(file, where() + " is not an integer");
            if (role == ply_role::corners && (*v < 0 || static_cast<std::uint64_t>(*v) >= vertex_count))
              fail(file, face_index_error(i, *v, vertex_count));
          }
        }
        if (short_line) break;
      }
      if (short_line) {
        std::string_view later;
        bool more = false;
        while (!more && lines.next(later)) more = !blank(later);
        if (!more) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
        fail(file, ply_element_noun(e, false) + " " + std::to_string(i) +
                       " has fewer values than the header declares");
      }
      if (!blank(rest))
        fail(file, ply_element_noun(e, false) + " " + std::to_string(i) +
                       " has more values than the header declares");
    }
  }
}

/// Binary PLY: walks every record so a short file is caught before OpenMesh reads it.
void check_ply_binary(const fs::path& file, std::string_view bytes, const ply_header& h) {
  const bool big = h.encoding == ply_header::binary_be;
  const char* p = bytes.data() + h.data_offset;
  const char* const end = bytes.data() + bytes.size();
  for (const ply_element& e : h.elements) {
    std::uint64_t fixed = 0; // bytes per record when no property is a list
    bool has_list = false;
    for (const ply_property& q : e.properties) {
      has_list |= q.count_size != 0;
      fixed += static_cast<std::uint64_t>(q.size);
    }
    if (!has_list) {
      const auto left = static_cast<std::uint64_t>(end - p);
      if (fixed != 0 && left / fixed < e.count) fail(file, truncated(e.count, left / fixed, ply_element_noun(e, true)));
      p += fixed * e.count;
      continue;
    }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const ply_property& q : e.properties) {
        std::uint64_t n = 1;
        if (q.count_size) {
          if (end - p < q.count_size) fail(file, truncated(e.count, i, ply_element_noun(e, true)));
          std::int64_t len = 0;
          switch (q.count_size) {
          case 1: len = q.count_signed ? load<std::int8_t>(p, big) : load<std::uint8_t>(p, big); break;
          case 2: len = q.count_signed ? load<std::int16_t>(p, big) : load<std::uint16_t>(p, big); break;
          default: len = q.count_signed ? std::int64_t{load<std::int32_t>(p, big)} : std::int64_t{load<std::uint32_t>(p, big)}; break;
          }
          if (len < 0)
            fail(file, ply_element_noun(e, false) + " " + std::to_string(i) + ": negative list length");
          p += q.count_size;
          n = static_cast<std::uint64_t>(len);
        }
        if (static_cast<std::uint64_t>(end - p) / static_cast<std::uint64_t>(q.size) < n)
          fail(file, truncated(e.count, i, ply_element_noun(e, true)));
        p += n * static_cast<std::uint64_t>(q.size);
      }
    }
  }
}

file_facts scan_ply(const fs::path& file, std::string_view bytes) {
  const ply_header h = parse_ply_header(file, bytes);
  file_facts facts;
  std::uint64_t vertices = 0, faces = 0;
  for (const ply_element& e : h.elements) {
    if (e.name == "vertex") vertices = e.count;
    if (e.name == "face") faces = e.count;
  }
  if (h.encoding == ply_header::ascii) check_ply_ascii(file, bytes, h, vertices);
  else check_ply_binary(file, bytes, h);
  facts.vertices = static_cast<std::size_t>(vertices);
  facts.polygons = static_cast<std::size_t>(faces);
  return facts;
}

// ---- OFF -------------------------------------------------------------------------------

/// One pass over an ascii OFF file: validates it and, when `out` is given, writes it as the
/// plain OFF that OpenMesh's reader handles safely: "OFF" alone on the first line, counts on
/// the second, no comments, vertex lines with coordinates only, face lines with the corners
/// only. (Its reader misreads NOFF lines without normals, prints COFF color surprises to
/// std::cerr, and takes anything after a plain face's corners for the next face.) Returns
/// whether the file differs from that layout in a way that matters.
bool walk_off(const fs::path& file, std::string_view text, file_facts& facts, std::string* out) {
  line_cursor lines(text);
  bool differs = false;
  // Next line with content, comment cut off; false at end of file.
  auto next = [&](std::string_view& line) {
    while (lines.next(line)) {
      if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) {
        line = line.substr(0, hash);
        differs = true;
      }
      if (!blank(line)) return true;
    }
    return false;
  };
  std::string_view line;
  if (!next(line)) fail(file, "not an OFF file (no OFF keyword)");
  std::string_view rest = line;
  const std::string_view keyword = next_token(rest);
  std::string_view k = keyword; // [ST][C][N]OFF, in that order
  if (k.substr(0, 2) == "ST") k.remove_prefix(2);
  if (!k.empty() && k[0] == 'C') k.remove_prefix(1);
  if (!k.empty() && k[0] == 'N') k.remove_prefix(1);
  if (k != "OFF") {
    if (k.size() > 3 && k.substr(k.size() - 3) == "OFF")
      fail(file, "unsupported OFF variant " + quoted(keyword) + " (only 3-D vertices)");
    fail(file, "not an OFF file (first word is " + quoted(keyword) + ")");
  }
  if (lines.number() != 1 || keyword != "OFF") differs = true;
  if (out) *out += "OFF\n";

  std::string_view counts = rest;
  if (!blank(counts)) {
    if (std::string_view r = counts; next_token(r) == "BINARY")
      fail(file, "binary OFF is not supported");
    differs = true; // counts on the keyword line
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
  if (given != 3) differs = true;
  if (out) *out += std::to_string(n[0]) + " " + std::to_string(n[1]) + " " + std::to_string(n[2]) + "\n";
  facts.vertices = static_cast<std::size_t>(n[0]);
  facts.polygons = static_cast<std::size_t>(n[1]);

  for (std::uint64_t i = 0; i < n[0]; ++i) {
    if (!next(line)) fail(file, truncated(n[0], i, "vertices"));
    rest = line;
    for (int c = 0; c < 3; ++c) {
      const std::string_view t = next_token(rest);
      if (t.empty()) {
        std::string_view later;
        if (!next(later)) fail(file, truncated(n[0], i, "vertices"));
        fail(file, "vertex " + std::to_string(i) + " has fewer than 3 coordinates");
      }
      check_coordinate(file, i, t);
      if (out) (*out += t) += c < 2 ? ' ' : '\n';
    }
  }
  for (std::uint64_t f = 0; f < n[1]; ++f) {
    if (!next(line)) fail(file, truncated(n[1], f, "faces"));
    rest = line;
    const std::string_view first = next_token(rest);
    const auto corners = parse_integer(first);
    if (!corners || *corners < 0)
      fail(file, "face " + std::to_string(f) + ": corner count " + quoted(first) + " is not a number");
    if (out) *out += first;
    for (long long c = 0; c < *corners; ++c) {
      const std::string_view t = next_token(rest);
      if (t.empty()) {
        std::string_view later;
        if (!next(later)) fail(file, truncated(n[1], f, "faces"));
        fail(file, "face " + std::to_string(f) + " lists fewer than " + std::to_string(*corners) +
                       " corners");
      }
      const auto v = parse_integer(t);
      if (!v)
        fail(file, "face " + std::to_string(f) + ": vertex index " + quoted(t) + " is not an integer");
      if (*v < 0 || static_cast<std::uint64_t>(*v) >= n[0])
        fail(file, face_index_error(f, *v, static_cast<std::size_t>(n[0])));
      if (out) (*out += ' ') += t;
    }
    if (!blank(rest)) differs = true; // colors, or garbage OpenMesh would take for the next face
    if (out) *out += '\n';
  }
  return differs;
}

file_facts scan_off(const fs::path& file, std::string_view text) {
  file_facts facts;
  if (walk_off(file, text, facts, nullptr)) {
    facts.rewritten_off.reserve(text.size());
    walk_off(file, text, facts, &facts.rewritten_off);
  }
  return facts;
}

/// The rewritten OFF text as a temporary file, removed when this goes out of scope.
class temporary_off_file {
public:
  temporary_off_file(const fs::path& file, const std::string& text) {
    std::error_code ec;
    std::string name = (fs::temp_directory_path(ec) / "ecove-off-XXXXXX.off").string();
    const int fd = ec ? -1 : ::mkstemps(name.data(), 4);
    if (fd < 0) fail(file, std::string("cannot create a temporary copy: ") + std::strerror(errno));
    path_ = name;
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
      if (n <= 0) {
        ::close(fd);
        fail(file, std::string("cannot write a temporary copy: ") + std::strerror(errno));
      }
      done += static_cast<std::size_t>(n);
    }
    ::close(fd);
  }
  ~temporary_off_file() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  temporary_off_file(const temporary_off_file&) = delete;
  temporary_off_file& operator=(const temporary_off_file&) = delete;
  const fs::path& path() const { return path_; }
private:
  fs::path path_;
};

// ---- OBJ -------------------------------------------------------------------------------

/// The vertex number of an OBJ corner "v", "v/vt", "v//vn" or "v/vt/vn"; nullopt unless v is
/// an integer well inside int range and vt, vn are empty or integers (OpenMesh parses all three).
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
  constexpr long long limit = std::numeric_limits<int>::max() / 2;
  if (!v || *v < -limit || *v > limit) return std::nullopt;
  for (std::size_t k = 1; k < n; ++k)
    if (!parts[k].empty() && !parse_integer(parts[k])) return std::nullopt;
  return v;
}

/// OpenMesh skips a 'v' line it cannot parse (shifting every later vertex number), reuses
/// the previous number for a corner it cannot parse, asserts on a corner without a vertex
/// number ("/2"), and silently skips faces with fewer than 3 distinct corners. So every 'v'
/// and 'f' line is checked here; corner numbers may be relative (negative, counted back
/// from the last 'v' line so far) and may refer forward.
file_facts scan_obj(const fs::path& file, std::string_view text) {
  std::size_t total = 0;
  {
    line_cursor lines(text);
    std::string_view line;
    while (lines.next(line))
      if (std::string_view rest = line; next_token(rest) == "v") ++total;
  }
  line_cursor lines(text);
  std::string_view line;
  std::size_t vertices = 0, faces = 0; // OBJ counts both from 1
  while (lines.next(line)) {
    std::string_view rest = line;
    const std::string_view key = next_token(rest);
    if (key == "v") {
      ++vertices;
      for (int c = 0; c < 3; ++c) {
        const std::string_view t = next_token(rest);
        if (t.empty() || t[0] == '#')
          fail(file, "vertex " + std::to_string(vertices) + " has fewer than 3 coordinates");
        check_coordinate(file, vertices, t);
      }
    } else if (key == "f") {
      ++faces;
      for (std::string_view corner = next_token(rest); !corner.empty(); corner = next_token(rest)) {
        const auto v = obj_corner_vertex(corner);
        if (!v) fail(file, "face " + std::to_string(faces) + ": bad corner " + quoted(corner));
        const long long resolved = *v < 0 ? static_cast<long long>(vertices) + *v + 1 : *v;
        if (resolved < 1 || static_cast<std::size_t>(resolved) > total)
          fail(file, face_index_error(faces, resolved, total));
      }
    }
  }
  file_facts facts;
  facts.vertices = vertices;
  facts.polygons = faces;
  return facts;
}

// ---- STL -------------------------------------------------------------------------------

/// OpenMesh takes an STL as binary exactly when its size is 84 + 50 * (header count),
/// otherwise as ascii; it welds equal points, silently skips triangles that become
/// degenerate, and merges NaN points with arbitrary others. So NaNs are caught here.
file_facts scan_stl(const fs::path& file, std::string_view bytes) {
  file_facts facts;
  const std::uint64_t size = bytes.size();
  if (size >= 84) {
    const std::uint64_t n = load<std::uint32_t>(bytes.data() + 80, false);
    if (84 + 50 * n == size) {
      for (std::uint64_t t = 0; t < n; ++t)
        for (std::uint64_t c = 0; c < 3; ++c)
          for (std::uint64_t k = 0; k < 3; ++k) {
            const float v = load<float>(bytes.data() + 84 + 50 * t + 12 + 12 * c + 4 * k, false);
            if (!std::isfinite(v))
              fail(file, "vertex " + std::to_string(3 * t + c) + " (triangle " + std::to_string(t) +
                             ") has " + (std::isnan(v) ? "a NaN" : "an infinite") + " coordinate");
          }
      facts.polygons = static_cast<std::size_t>(n);
      return facts;
    }
  }
  // Ascii: starts with "solid" and has no NUL bytes (binary headers are usually zero-padded).
  std::string_view head = bytes;
  const bool ascii = next_token(head) == "solid" &&
                     bytes.substr(0, 1024).find('\0') == std::string_view::npos;
  if (!ascii) {
    if (size < 84) fail(file, "not an STL file (too short for binary, no 'solid' line)");
    const std::uint64_t n = load<std::uint32_t>(bytes.data() + 80, false);
    const std::uint64_t want = 84 + 50 * n;
    if (size < want)
      fail(file, truncated(n, (size - 84) / 50, "triangles") + " (" + std::to_string(size) +
                     " bytes, needs " + std::to_string(want) + ")");
    fail(file, "binary STL size mismatch: header declares " + std::to_string(n) + " triangles (" +
                   std::to_string(want) + " bytes) but the file has " + std::to_string(size) + " bytes");
  }
  // OpenMesh starts a triangle at any line containing "outer" and takes the next three
  // lines, whatever they are, as its corners.
  line_cursor lines(bytes);
  std::string_view line;
  std::size_t triangles = 0, corners = 0;
  bool end_seen = false;
  while (lines.next(line)) {
    std::string_view rest = line;
    if (next_token(rest) == "endsolid") end_seen = true;
    if (line.find("outer") == std::string_view::npos && line.find("OUTER") == std::string_view::npos) continue;
    for (int c = 0; c < 3; ++c, ++corners) {
      if (!lines.next(line))
        fail(file, "truncated: ascii STL ends inside triangle " + std::to_string(triangles));
      rest = line;
      const std::string_view key = next_token(rest);
      if (key != "vertex" && lines.at_end())
        fail(file, "truncated: ascii STL ends inside triangle " + std::to_string(triangles));
      if (key != "vertex")
        fail(file, "ascii STL line " + std::to_string(lines.number()) + " should be corner " +
                       std::to_string(c) + " of triangle " + std::to_string(triangles) + ": " + quoted(line));
      for (int k = 0; k < 3; ++k) {
        const std::string_view t = next_token(rest);
        if (t.empty() && lines.at_end())
          fail(file, "truncated: ascii STL ends inside triangle " + std::to_string(triangles));
        if (t.empty()) fail(file, "vertex " + std::to_string(corners) + " has fewer than 3 coordinates");
        check_coordinate(file, corners, t);
      }
    }
    ++triangles;
  }
  if (!end_seen)
    fail(file, "truncated: ascii STL holds " + std::to_string(triangles) + " triangles and no 'endsolid'");
  facts.polygons = triangles;
  return facts;
}

// ---- OpenMesh ----------------------------------------------------------------------------

/// What OpenMesh's reader delivered: points and polygons exactly as given.
struct raw_mesh {
  std::vector<glm::dvec3> vertices;
  std::vector<int> corners;             ///< vertex numbers as the reader passed them
  std::vector<std::size_t> polygon_end; ///< polygon p is corners[end[p-1], end[p])
  bool too_many = false;                ///< more elements than an OpenMesh handle holds
};

/// Collects points and polygons; every other callback is a no-op. Never dereferences a
/// handle it did not bounds-check.
class collecting_importer final : public OpenMesh::IO::BaseImporter {
public:
  using VertexHandle = OpenMesh::VertexHandle;
  using HalfedgeHandle = OpenMesh::HalfedgeHandle;
  using EdgeHandle = OpenMesh::EdgeHandle;
  using FaceHandle = OpenMesh::FaceHandle;
  using StatusInfo = OpenMesh::Attributes::StatusInfo;

  explicit collecting_importer(raw_mesh& out) : out_(out) {}

  VertexHandle add_vertex(const OpenMesh::Vec3f& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex(const OpenMesh::Vec3d& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex() override { return push(0.0, 0.0, 0.0); }
  void set_point(VertexHandle vh, const OpenMesh::Vec3f& p) override {
    if (vh.is_valid() && static_cast<std::size_t>(vh.idx()) < out_.vertices.size())
      out_.vertices[static_cast<std::size_t>(vh.idx())] = {p[0], p[1], p[2]};
  }
  FaceHandle add_face(const VHandles& corners) override {
    if (out_.polygon_end.size() >= max_handle) {
      out_.too_many = true;
      return FaceHandle();
    }
    for (const VertexHandle& v : corners) out_.corners.push_back(v.idx());
    out_.polygon_end.push_back(out_.corners.size());
    return FaceHandle(static_cast<int>(out_.polygon_end.size() - 1));
  }

  size_t n_vertices() const override { return out_.vertices.size(); }
  size_t n_faces() const override { return out_.polygon_end.size(); }
  size_t n_edges() const override { return 0; }
  void reserve(unsigned, unsigned, unsigned) override {} // counts come from our own checks

  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_normal(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(VertexHandle, const OpenMesh::Vec3d&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec4f&) override {}
  void set_texcoord(VertexHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_status(VertexHandle, const StatusInfo&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(HalfedgeHandle, const StatusInfo&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(EdgeHandle, const StatusInfo&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(FaceHandle, const StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

private:
  static constexpr std::size_t max_handle = static_cast<std::size_t>(std::numeric_limits<int>::max());
  VertexHandle push(double x, double y, double z) {
    if (out_.vertices.size() >= max_handle) {
      out_.too_many = true;
      return VertexHandle();
    }
    out_.vertices.emplace_back(x, y, z);
    return VertexHandle(static_cast<int>(out_.vertices.size() - 1));
  }
  raw_mesh& out_;
};

/// Takes std::cerr's place as omerr()'s target for the whole process (swapped once, on the
/// first read): passes OpenMesh's text on to std::cerr, except while a read collects it.
/// Never destroyed, since omerr() refers to it until exit. (Swapping per read would leak:
/// OpenMesh's mostream::disconnect() forgets a target without freeing it.)
class omerr_gate {
public:
  static omerr_gate& instance() {
    static omerr_gate* const gate = [] {
      auto* g = new omerr_gate;
      g->forward_ = ::omerr().disconnect(std::cerr);
      ::omerr().connect(*g);
      return g;
    }();
    return *gate;
  }
  void operator<<(const std::string& text) { // what omerr()'s multiplexer calls
    if (capture_) *capture_ += text;
    else if (forward_) std::cerr << text;
  }
  void capture_into(std::string* text) { capture_ = text; }

private:
  std::string* capture_ = nullptr;
  bool forward_ = false; ///< std::cerr was connected to omerr() before us
};

/// While alive: omerr() text is collected, omlog() and omout() are off.
class openmesh_output_capture {
public:
  openmesh_output_capture() : log_on_(::omlog().is_enabled()), out_on_(::omout().is_enabled()) {
    omerr_gate::instance().capture_into(&captured_);
    ::omlog().disable();
    ::omout().disable();
  }
  ~openmesh_output_capture() {
    ::omerr().flush(); // a message without '\n' still sits in omerr()'s buffer
    omerr_gate::instance().capture_into(nullptr);
    if (log_on_) ::omlog().enable();
    if (out_on_) ::omout().enable();
  }
  openmesh_output_capture(const openmesh_output_capture&) = delete;
  openmesh_output_capture& operator=(const openmesh_output_capture&) = delete;

  /// The collected lines joined by "; ", at most ~300 characters.
  std::string text() {
    ::omerr().flush();
    std::string out, line;
    std::istringstream in(captured_);
    while (std::getline(in, line)) {
      while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
      if (line.empty()) continue;
      if (!out.empty()) out += "; ";
      out += line;
    }
    if (out.size() > 300) out = out.substr(0, 300) + "...";
    return out;
  }

private:
  std::string captured_;
  bool log_on_, out_on_;
};

/// OpenMesh's readers are singletons with mutable state and its log streams are global:
/// one read at a time in this process.
std::mutex openmesh_mutex;

void read_with_openmesh(const fs::path& file, const fs::path& source, mesh_format fmt, raw_mesh& raw) {
  std::lock_guard lock(openmesh_mutex);
  openmesh_output_capture capture;
  collecting_importer importer(raw);
  OpenMesh::IO::Options options; // nothing optional requested: no normals, colors, custom properties
  bool ok = false;
  std::string thrown;
  try {
    ok = OpenMesh::IO::IOManager().read(source.string(), importer, options);
  } catch (const std::exception& e) {
    thrown = e.what();
  }
  std::string complaint = capture.text();
  if (!thrown.empty()) complaint = thrown + (complaint.empty() ? "" : "; " + complaint);
  if (!ok || !thrown.empty()) {
    std::string upper = format_name(fmt);
    for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    fail(file, "OpenMesh's " + upper + " reader failed" + (complaint.empty() ? "" : ": " + complaint));
  }
  if (raw.too_many) fail(file, "too many elements (OpenMesh handles are 32-bit)");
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
  std::unordered_map<glm::dvec3, int, key_hash> first;
  first.reserve(raw.vertices.size());
  std::vector<int> remap(raw.vertices.size());
  std::vector<glm::dvec3> kept;
  kept.reserve(raw.vertices.size());
  for (std::size_t i = 0; i < raw.vertices.size(); ++i) {
    const auto [it, fresh] = first.try_emplace(raw.vertices[i] + glm::dvec3(0.0), static_cast<int>(kept.size()));
    if (fresh) kept.push_back(raw.vertices[i]);
    remap[i] = it->second;
  }
  if (kept.size() == raw.vertices.size()) return;
  for (int& c : raw.corners) c = remap[static_cast<std::size_t>(c)];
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

triangle_mesh read_mesh(const std::filesystem::path& file, mesh_load_report* report) {
  const mesh_format fmt = format_of(file);
  const file_bytes contents(file);
  const std::string_view bytes = contents.view();

  file_facts facts;
  switch (fmt) {
  case mesh_format::ply: facts = scan_ply(file, bytes); break;
  case mesh_format::off: facts = scan_off(file, bytes); break;
  case mesh_format::obj: facts = scan_obj(file, bytes); break;
  case mesh_format::stl: facts = scan_stl(file, bytes); break;
  }

  raw_mesh raw;
  // Our checks have seen every element in the bytes, so these counts are bounded by the file size.
  if (facts.vertices) raw.vertices.reserve(*facts.vertices);
  if (facts.polygons) {
    raw.polygon_end.reserve(*facts.polygons);
    raw.corners.reserve(3 * *facts.polygons);
  }
  if (facts.rewritten_off.empty()) {
    read_with_openmesh(file, file, fmt, raw);
  } else {
    const temporary_off_file copy(file, facts.rewritten_off);
    read_with_openmesh(file, copy.path(), fmt, raw);
  }

  const std::size_t nv = raw.vertices.size(), np = raw.polygon_end.size();
  const bool obj = fmt == mesh_format::obj;
  if (facts.vertices && nv != *facts.vertices)
    fail(file, obj ? "OpenMesh read " + std::to_string(nv) + " of the file's " +
                         std::to_string(*facts.vertices) + " vertices"
                   : truncated(*facts.vertices, nv, "vertices"));
  // OBJ and STL readers skip polygons they find degenerate; PLY and OFF deliver them all.
  const bool reader_skips = fmt == mesh_format::obj || fmt == mesh_format::stl;
  if (facts.polygons && (reader_skips ? np > *facts.polygons : np != *facts.polygons))
    fail(file, reader_skips ? "OpenMesh read " + std::to_string(np) + " faces, the file holds " +
                                  std::to_string(*facts.polygons)
                            : truncated(*facts.polygons, np, "faces"));

  for (std::size_t i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(raw.vertices[i][k]))
        fail(file, "vertex " + std::to_string(obj ? i + 1 : i) + " has " +
                       (std::isnan(raw.vertices[i][k]) ? "a NaN" : "an infinite") + " coordinate");

  for (std::size_t p = 0, c = 0; p < np; ++p)
    for (; c < raw.polygon_end[p]; ++c)
      if (raw.corners[c] < 0 || static_cast<std::size_t>(raw.corners[c]) >= nv)
        fail(file, obj ? face_index_error(p + 1, raw.corners[c] + 1LL, nv)
                       : face_index_error(p, raw.corners[c], nv));

  mesh_load_report r;
  r.format = format_name(fmt);
  if (fmt == mesh_format::stl) weld_exact(raw);
  r.file_vertices = raw.vertices.size();
  r.file_polygons = reader_skips ? *facts.polygons : np;
  r.dropped_polygons = r.file_polygons - np; // skipped by OpenMesh (STL after its welding)

  // Polygons to triangles, in file order: drop repeated consecutive corners (cyclically),
  // fan from the first corner, skip fan triangles that still repeat a corner (a pinched
  // polygon, corner repeated further apart, is otherwise fanned as it is); a polygon that
  // yields no triangle is dropped. A fan of k corners gives k - 2 triangles.
  triangle_mesh mesh;
  mesh.faces.reserve(raw.corners.size() >= 2 * np ? raw.corners.size() - 2 * np : np);
  std::vector<int> poly;
  for (std::size_t p = 0, c = 0; p < np; ++p) {
    poly.clear();
    for (; c < raw.polygon_end[p]; ++c)
      if (poly.empty() || poly.back() != raw.corners[c]) poly.push_back(raw.corners[c]);
    while (poly.size() > 1 && poly.back() == poly.front()) poly.pop_back();
    std::size_t made = 0;
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
      const int a = poly[0], b = poly[i], d = poly[i + 1];
      if (a == b || b == d || a == d) continue;
      mesh.faces.push_back({static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b),
                            static_cast<std::uint32_t>(d)});
      ++made;
    }
    if (made == 0) ++r.dropped_polygons;
    else if (poly.size() > 3) ++r.triangulated_polygons;
  }
  if (mesh.faces.empty()) fail(file, "no faces");

  // Keep referenced vertices only, in their original order (compacted in place: a vertex
  // only ever moves to a lower index).
  constexpr std::uint32_t unused = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> new_index(raw.vertices.size(), unused);
  for (const auto& f : mesh.faces)
    for (std::uint32_t v : f) new_index[v] = 0;
  std::size_t kept = 0;
  for (std::size_t v = 0; v < raw.vertices.size(); ++v)
    if (new_index[v] != unused) {
      new_index[v] = static_cast<std::uint32_t>(kept);
      raw.vertices[kept++] = raw.vertices[v];
    }
  r.unreferenced_vertices = raw.vertices.size() - kept;
  raw.vertices.resize(kept);
  mesh.vertices = std::move(raw.vertices);
  if (r.unreferenced_vertices != 0)
    for (auto& f : mesh.faces)
      for (std::uint32_t& v : f) v = new_index[v];
  r.non_manifold_edges = count_non_manifold_edges(mesh);

  if (report) *report = std::move(r);
  return mesh;
}

} // namespace ecove::geometry
