#include "geometry/partition_file.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>
#include <unordered_map>

#include <glm/common.hpp>
#include <sodium.h>

#include "geometry/face_normals.hpp"
#include "geometry/byte_io.hpp"
#include "geometry/write_file_atomically.hpp"

namespace ecove::geometry {
namespace {


constexpr char magic[8] = {'E', 'C', 'O', 'V', 'E', 'P', 'F', '\0'};
constexpr std::size_t header_bytes = 8 + 4 + 4 + 8, trailer_bytes = 32;
constexpr std::size_t fragment_record_bytes = 4 * 4 + 10 * 8; // as serialize_partition writes it

void init_sodium() {
  if (sodium_init() < 0) throw std::runtime_error("libsodium failed to initialise");
}

checksum blake2b(std::string_view bytes) {
  init_sodium();
  checksum out{};
  crypto_generichash(out.data(), out.size(), reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(),
                     nullptr, 0);
  return out;
}

class writer {
public:
  template <bytes::scalar T> void put(T v) {
    std::uint8_t b[sizeof(T)];
    bytes::store(b, v);
    out.append(reinterpret_cast<const char*>(b), sizeof(T));
  }
  void put_vec(const glm::dvec3& v) {
    put(v.x);
    put(v.y);
    put(v.z);
  }
  std::string out;
};

// Bounds-checked reads; every failure names the file and what was being read.
class reader {
public:
  reader(std::string_view bytes, const std::string& name) : bytes_(bytes), name_(name) {}

  template <bytes::scalar T> T get(const char* what) {
    if (bytes_.size() - at_ < sizeof(T)) fail(std::string("truncated while reading ") + what);
    const T v = bytes::load<T>(reinterpret_cast<const std::uint8_t*>(bytes_.data() + at_));
    at_ += sizeof(T);
    return v;
  }
  double get_finite(const char* what) {
    const double v = get<double>(what);
    if (!std::isfinite(v)) fail(std::string(what) + " is not finite");
    return v;
  }
  glm::dvec3 get_vec(const char* what) {
    const double x = get_finite(what), y = get_finite(what), z = get_finite(what);
    return {x, y, z};
  }
  // A count of items of `item_bytes` each that must still fit in the remaining bytes (so no
  // allocation can exceed the file).
  std::uint64_t get_count(const char* what, std::size_t item_bytes) {
    const auto n = get<std::uint64_t>(what);
    if (item_bytes && n > (bytes_.size() - at_) / item_bytes) fail(std::string(what) + " exceeds the file's size");
    return n;
  }
  std::size_t remaining() const { return bytes_.size() - at_; }
  [[noreturn]] void fail(const std::string& why) const {
    throw partition_file_error(name_ + ": " + why + " (at byte " + std::to_string(at_) + ")");
  }

private:
  std::string_view bytes_;
  const std::string& name_;
  std::size_t at_ = 0;
};

} // namespace

checksum mesh_checksum(const triangle_mesh& mesh) {
  init_sodium();
  crypto_generichash_state state;
  crypto_generichash_init(&state, nullptr, 0, 32);
  const std::uint64_t counts[2] = {mesh.vertices.size(), mesh.faces.size()};
  crypto_generichash_update(&state, reinterpret_cast<const unsigned char*>(counts), sizeof counts);
  crypto_generichash_update(&state, reinterpret_cast<const unsigned char*>(mesh.vertices.data()),
                            mesh.vertices.size() * sizeof(glm::dvec3));
  crypto_generichash_update(&state, reinterpret_cast<const unsigned char*>(mesh.faces.data()),
                            mesh.faces.size() * sizeof(mesh.faces[0]));
  checksum out{};
  crypto_generichash_final(&state, out.data(), out.size());
  return out;
}

partition_data make_partition_data(const triangle_mesh& mesh, const gaea_schema& schema, code_vector_rule rule,
                                   adjacency connectivity, const fragmentation& fragments,
                                   const std::vector<std::uint32_t>& codes, const mask_set& masks) {
  if (masks.masks.size() != fragments.count()) throw std::invalid_argument("make_partition_data: one mask per fragment");
  partition_data d;
  d.schema = schema;
  d.rule = rule;
  d.connectivity = connectivity;
  d.source_vertices = mesh.vertices.size();
  d.source_faces = mesh.faces.size();
  // The checksum (BLAKE2b over the whole mesh: 0.3 s at dragon x16) runs beside the per-face pass.
  std::exception_ptr failed;
  std::thread checksummer([&] {
    try {
      d.source = mesh_checksum(mesh);
    } catch (...) {
      failed = std::current_exception();
    }
  });
  struct joiner {
    std::thread& t;
    ~joiner() { if (t.joinable()) t.join(); }
  } join_checksummer{checksummer};
  d.fragments.resize(fragments.count());
  if (fragments.fragment_size.size() == d.fragments.size())
    for (std::size_t k = 0; k < d.fragments.size(); ++k) d.fragments[k].faces.reserve(fragments.fragment_size[k]);
  const double inf = std::numeric_limits<double>::infinity();
  for (auto& f : d.fragments) {
    f.bbox_min = glm::dvec3(inf);
    f.bbox_max = glm::dvec3(-inf);
  }
  // Centroids are summed relative to the bounding-box centre: absolute sums of a model 1e9 from
  // the origin would carry n * 1e9 * 2^-53 of error, more than a small fragment's size.
  glm::dvec3 lo(inf), hi(-inf);
  for (const auto& v : mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const glm::dvec3 origin = mesh.vertices.empty() ? glm::dvec3(0.0) : 0.5 * (lo + hi);
  for (std::uint32_t face = 0; face < mesh.faces.size(); ++face) {
    fragment_record& f = d.fragments[fragments.fragment_of_face[face]];
    f.faces.push_back(face);
    f.code = codes[face];
    const auto& t = mesh.faces[face];
    const glm::dvec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const double area = triangle_area(a, b, c);
    f.area += area;
    f.centroid += area * ((a - origin) + (b - origin) + (c - origin)) / 3.0;
    for (const auto* p : {&a, &b, &c}) {
      f.bbox_min = glm::min(f.bbox_min, *p);
      f.bbox_max = glm::max(f.bbox_max, *p);
    }
  }
  std::unordered_map<std::uint32_t, std::uint32_t> mask_index; // mesh vertex -> mask vertex
  for (std::size_t k = 0; k < d.fragments.size(); ++k) {
    fragment_record& f = d.fragments[k];
    if (f.area > 0.0) f.centroid = origin + f.centroid / f.area;
    else f.centroid = 0.5 * (f.bbox_min + f.bbox_max); // all faces degenerate
    f.mask_type = masks.masks[k].kind;
    for (const auto& t : masks.masks[k].triangles) {
      std::array<std::uint32_t, 3> local{};
      for (int i = 0; i < 3; ++i) {
        const auto [it, fresh] = mask_index.try_emplace(t[i], static_cast<std::uint32_t>(d.mask_vertices.size()));
        if (fresh) d.mask_vertices.push_back(mesh.vertices[t[i]]);
        local[i] = it->second;
      }
      f.mask.push_back(local);
    }
  }
  checksummer.join();
  if (failed) std::rethrow_exception(failed);
  return d;
}

std::string serialize_partition(const partition_data& d) {
  writer w;
  for (int a = 0; a < 3; ++a) w.put(static_cast<std::int32_t>(d.schema.n[a]));
  w.put(static_cast<std::uint32_t>(d.rule));
  w.put(static_cast<std::uint32_t>(d.connectivity));
  w.put(d.source_vertices);
  w.put(d.source_faces);
  w.out.append(reinterpret_cast<const char*>(d.source.data()), d.source.size());
  w.put(static_cast<std::uint64_t>(d.fragments.size()));
  for (const auto& f : d.fragments) {
    w.put(f.code);
    w.put(static_cast<std::uint32_t>(f.faces.size()));
    w.put(static_cast<std::uint32_t>(f.mask.size()));
    w.put(static_cast<std::uint32_t>(f.mask_type));
    w.put_vec(f.centroid);
    w.put_vec(f.bbox_min);
    w.put_vec(f.bbox_max);
    w.put(f.area);
  }
  for (const auto& f : d.fragments)
    for (std::uint32_t face : f.faces) w.put(face);
  w.put(static_cast<std::uint64_t>(d.mask_vertices.size()));
  for (const auto& v : d.mask_vertices) w.put_vec(v);
  for (const auto& f : d.fragments)
    for (const auto& t : f.mask)
      for (std::uint32_t i : t) w.put(i);

  std::string out(magic, sizeof magic);
  writer h;
  h.put(partition_file_version);
  h.put(std::uint32_t{0});
  h.put(static_cast<std::uint64_t>(w.out.size()));
  out += h.out;
  out += w.out;
  const checksum sum = blake2b(out);
  out.append(reinterpret_cast<const char*>(sum.data()), sum.size());
  return out;
}

partition_data parse_partition(std::string_view bytes, const std::string& name) {
  const auto fail = [&](const std::string& why) -> partition_file_error { return partition_file_error(name + ": " + why); };
  if (bytes.size() < header_bytes + trailer_bytes) {
    if (bytes.size() >= 8 && std::memcmp(bytes.data(), magic, 8) != 0) throw fail("not an ecove partition file");
    throw fail("truncated: " + std::to_string(bytes.size()) + " bytes, shorter than any partition file");
  }
  if (std::memcmp(bytes.data(), magic, 8) != 0) throw fail("not an ecove partition file (bad magic)");
  std::uint32_t version = 0;
  std::uint64_t payload = 0;
  version = ecove::bytes::load<std::uint32_t>(reinterpret_cast<const std::uint8_t*>(bytes.data() + 8));
  payload = ecove::bytes::load<std::uint64_t>(reinterpret_cast<const std::uint8_t*>(bytes.data() + 16));
  if (version != partition_file_version)
    throw fail("file version " + std::to_string(version) + ", this build reads version " +
               std::to_string(partition_file_version) + " (re-run ecove partition --out)");
  if (payload != bytes.size() - header_bytes - trailer_bytes)
    throw fail(payload > bytes.size() - header_bytes - trailer_bytes
                   ? "truncated: header declares " + std::to_string(payload) + " payload bytes, file holds " +
                         std::to_string(bytes.size() - header_bytes - trailer_bytes)
                   : "trailing bytes after the declared payload");
  const checksum expected = blake2b(bytes.substr(0, bytes.size() - trailer_bytes));
  if (std::memcmp(expected.data(), bytes.data() + bytes.size() - trailer_bytes, trailer_bytes) != 0)
    throw fail("checksum mismatch: the file is corrupted");

  reader r(bytes.substr(header_bytes, payload), name);
  partition_data d;
  for (int a = 0; a < 3; ++a) {
    const auto n = r.get<std::int32_t>("schema");
    if (n < 1 || n > gaea_schema::max_count)
      r.fail("schema count " + std::to_string(n) + " outside 1.." + std::to_string(gaea_schema::max_count));
    d.schema.n[a] = n;
  }
  const auto rule = r.get<std::uint32_t>("code-vector rule");
  if (rule > 2) r.fail("unknown code-vector rule " + std::to_string(rule));
  d.rule = static_cast<code_vector_rule>(rule);
  const auto adj = r.get<std::uint32_t>("adjacency");
  if (adj > 1) r.fail("unknown adjacency " + std::to_string(adj));
  d.connectivity = static_cast<adjacency>(adj);
  d.source_vertices = r.get<std::uint64_t>("source vertex count");
  d.source_faces = r.get<std::uint64_t>("source face count");
  if (d.source_faces > std::numeric_limits<std::uint32_t>::max() || d.source_vertices > std::numeric_limits<std::uint32_t>::max())
    r.fail("source counts beyond 2^32");
  for (auto& b : d.source) b = r.get<std::uint8_t>("source checksum");
  const std::uint64_t fragments = r.get_count("fragment count", fragment_record_bytes);
  d.fragments.resize(fragments);
  std::uint64_t total_faces = 0, total_mask = 0;
  const std::size_t code_book_size = d.schema.size();
  for (auto& f : d.fragments) {
    f.code = r.get<std::uint32_t>("fragment code");
    if (f.code >= code_book_size) r.fail("fragment code " + std::to_string(f.code) + " beyond the code-book");
    const auto faces = r.get<std::uint32_t>("fragment face count");
    const auto mask = r.get<std::uint32_t>("fragment mask count");
    const auto kind = r.get<std::uint32_t>("fragment mask kind");
    if (faces == 0 || mask == 0) r.fail("a fragment without faces or mask");
    if (kind >= mask_kind_count) r.fail("unknown mask kind " + std::to_string(kind));
    f.mask_type = static_cast<mask_kind>(kind);
    total_faces += faces;
    total_mask += mask;
    f.centroid = r.get_vec("centroid");
    f.bbox_min = r.get_vec("bounding box");
    f.bbox_max = r.get_vec("bounding box");
    f.area = r.get_finite("area");
    if (!(f.area >= 0.0) || !(f.bbox_min.x <= f.bbox_max.x && f.bbox_min.y <= f.bbox_max.y && f.bbox_min.z <= f.bbox_max.z))
      r.fail("a fragment with negative area or an inverted bounding box");
    // The counts size the vectors the next sections fill; both are bounded by the file first.
    if (total_faces > d.source_faces) r.fail("fragments hold more faces than the source mesh");
    if ((total_faces * 4 + total_mask * 12) > r.remaining()) r.fail("face and mask counts exceed the file's size");
    f.faces.resize(faces);
    f.mask.resize(mask);
  }
  if (total_faces != d.source_faces) r.fail("fragments hold " + std::to_string(total_faces) + " faces, the source has " +
                                            std::to_string(d.source_faces));
  std::vector<char> seen(d.source_faces, 0);
  for (auto& f : d.fragments)
    for (auto& face : f.faces) {
      face = r.get<std::uint32_t>("face index");
      if (face >= d.source_faces) r.fail("face index " + std::to_string(face) + " beyond the source mesh");
      if (seen[face]++) r.fail("face " + std::to_string(face) + " in two fragments");
    }
  const std::uint64_t mask_vertices = r.get_count("mask vertex count", 24);
  d.mask_vertices.resize(mask_vertices);
  for (auto& v : d.mask_vertices) v = r.get_vec("mask vertex");
  for (auto& f : d.fragments)
    for (auto& t : f.mask)
      for (auto& i : t) {
        i = r.get<std::uint32_t>("mask triangle");
        if (i >= mask_vertices) r.fail("mask triangle refers to vertex " + std::to_string(i) + " of " +
                                       std::to_string(mask_vertices));
      }
  if (r.remaining() != 0) r.fail("bytes left over after the last section");
  return d;
}

void write_partition_file(const std::filesystem::path& file, const partition_data& data) {
  write_file_atomically(file, serialize_partition(data));
}

partition_data read_partition_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw partition_file_error(file.string() + ": cannot open (" + std::strerror(errno) + ")");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw partition_file_error(file.string() + ": read failed");
  return parse_partition(s.str(), file.string());
}

void check_partition_matches(const partition_data& data, const triangle_mesh& mesh, const std::string& name) {
  if (data.source_faces != mesh.faces.size() || data.source_vertices != mesh.vertices.size())
    throw partition_file_error(name + ": made from a mesh of " + std::to_string(data.source_faces) + " faces and " +
                               std::to_string(data.source_vertices) + " vertices, not this one (" +
                               std::to_string(mesh.faces.size()) + " faces, " + std::to_string(mesh.vertices.size()) +
                               " vertices)");
  if (data.source != mesh_checksum(mesh)) throw partition_file_error(name + ": made from a different mesh (checksum)");
}

} // namespace ecove::geometry
