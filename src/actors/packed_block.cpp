#include "actors/packed_block.hpp"

#include <cstring>
#include <memory>
#include <stdexcept>

#include <meshoptimizer.h>

#include "geometry/byte_io.hpp"

namespace ecove::actors {
namespace {

template <class T> std::size_t stream_bound(const std::vector<T>& v, std::size_t record) {
  return 4 + meshopt_encodeVertexBufferBound(v.size() * sizeof(T) / record, record);
}

// One stream: its encoded length (u32, little-endian) then the codec's bytes. The codec writes
// into uninitialized memory (a vector would zero all of the worst case first, touching every page).
template <class T> void put_stream(std::vector<std::uint8_t>& out, const std::vector<T>& v, std::size_t record) {
  const std::size_t n = v.size() * sizeof(T) / record;
  const std::size_t bound = stream_bound(v, record);
  const auto enc = std::make_unique_for_overwrite<std::uint8_t[]>(bound);
  const std::size_t len = meshopt_encodeVertexBuffer(enc.get(), bound, v.data(), n, record);
  const auto at = out.size();
  out.resize(at + 4);
  bytes::store(out.data() + at, static_cast<std::uint32_t>(len));
  out.insert(out.end(), enc.get(), enc.get() + len);
}

template <class T> void get_stream(const std::vector<std::uint8_t>& in, std::size_t& pos, std::vector<T>& v, std::size_t count,
                                   std::size_t record) {
  std::uint32_t len = 0;
  if (pos + 4 > in.size()) throw std::runtime_error("packed block: truncated");
  len = bytes::load<std::uint32_t>(in.data() + pos);
  pos += 4;
  if (len > in.size() - pos) throw std::runtime_error("packed block: truncated stream");
  v.resize(count * record / sizeof(T));
  if (meshopt_decodeVertexBuffer(v.data(), count, record, in.data() + pos, len) != 0)
    throw std::runtime_error("packed block: a stream does not decode");
  pos += len;
}

} // namespace

packed_block pack_block(const face_block& b) {
  packed_block p;
  p.fragments = static_cast<std::uint32_t>(b.fragments.size());
  p.faces = static_cast<std::uint32_t>(b.face_ids.size());
  p.vertices = static_cast<std::uint32_t>(b.positions.size() / 3);
  p.has_normals = !b.normals.empty();
  p.has_colors = !b.colors.empty();
  if (b.triangles.size() != 3 * b.face_ids.size() || (p.has_normals && b.normals.size() != b.positions.size()) ||
      (p.has_colors && 3 * b.colors.size() != b.positions.size()))
    throw std::invalid_argument("pack_block: the block's arrays disagree in length");
  // Reserved for the worst case: the pages past what is written are never touched, so they cost
  // address space only (no shrink_to_fit copy).
  p.bytes.reserve(stream_bound(b.fragments, 4) + stream_bound(b.face_ids, 4) + stream_bound(b.positions, 24) +
                  stream_bound(b.normals, 12) + stream_bound(b.triangles, 12) + stream_bound(b.colors, 4));
  put_stream(p.bytes, b.fragments, 4);
  put_stream(p.bytes, b.face_ids, 4);
  put_stream(p.bytes, b.positions, 24);
  put_stream(p.bytes, b.normals, 12);
  put_stream(p.bytes, b.triangles, 12);
  put_stream(p.bytes, b.colors, 4);
  return p;
}

face_block unpack_block(const packed_block& p) {
  face_block b;
  std::size_t pos = 0;
  get_stream(p.bytes, pos, b.fragments, p.fragments, 4);
  get_stream(p.bytes, pos, b.face_ids, p.faces, 4);
  get_stream(p.bytes, pos, b.positions, p.vertices, 24);
  get_stream(p.bytes, pos, b.normals, p.has_normals ? p.vertices : 0, 12);
  get_stream(p.bytes, pos, b.triangles, p.faces, 12);
  get_stream(p.bytes, pos, b.colors, p.has_colors ? p.vertices : 0, 4);
  if (pos != p.bytes.size()) throw std::runtime_error("packed block: trailing bytes");
  return b;
}

std::uint64_t block_bytes(const packed_block& p) { return p.bytes.size() + 16; }

std::uint64_t unpacked_bytes(const packed_block& p) {
  return 4 * std::uint64_t{p.fragments} + 16 * std::uint64_t{p.faces} +
         ((p.has_normals ? 36 : 24) + (p.has_colors ? 4 : 0)) * std::uint64_t{p.vertices};
}

} // namespace ecove::actors
