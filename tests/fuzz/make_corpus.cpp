/// Writes the generated seeds of the fuzz corpus: small valid inputs for every target (binary
/// PLY and STL meshes, a partition file, packed blocks, gossip messages, sealed-message scripts,
/// encoded sub-images). Run once, by hand, from a build with ECOVE_FUZZ=ON:
///   build-fuzz/tests/fuzz/fuzz_make_corpus tests/fuzz/corpus
/// Text seeds (tests/data meshes, config/*.toml) are copied in by hand; see README.md.

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <sodium.h>

#include "actors/gossip/membership.hpp"
#include "actors/messages.hpp"
#include "actors/security/sealed_channel.hpp"
#include "fuzz_common.hpp"
#include "geometry/partition_file.hpp"
#include "render/encode_active_pixels.hpp"

namespace fs = std::filesystem;
using bytes = std::vector<std::uint8_t>;

namespace {

fs::path root;

void write(const std::string& target, const std::string& name, const void* data, std::size_t n) {
  fs::create_directories(root / target);
  std::ofstream out(root / target / name, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
  if (!out) {
    std::perror((root / target / name).c_str());
    std::exit(1);
  }
}
void write(const std::string& target, const std::string& name, const std::string& s) { write(target, name, s.data(), s.size()); }
void write(const std::string& target, const std::string& name, const bytes& b) { write(target, name, b.data(), b.size()); }

template <class T> void put(std::string& s, T v, bool big = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  s.append(b, sizeof(T));
}
template <class T> void put(bytes& s, T v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  s.insert(s.end(), p, p + sizeof(T));
}

// A unit square (two triangles) and a triangle beside it.
const double square[5][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0.5}};

void meshes() {
  { // binary little-endian, float, the common face layout
    std::string s = "ply\nformat binary_little_endian 1.0\ncomment fuzz seed\nelement vertex 5\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& v : square)
      for (double c : v) put(s, static_cast<float>(c));
    put(s, std::uint8_t{4});
    for (std::int32_t i : {0, 1, 2, 3}) put(s, i);
    put(s, std::uint8_t{3});
    for (std::int32_t i : {1, 4, 2}) put(s, i);
    write("mesh_ply", "binary_le_float.ply", s);
  }
  { // binary big-endian, double, extra properties and an extra element
    std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex 5\nproperty double x\nproperty double y\n"
                    "property double z\nproperty uchar red\nelement face 2\nproperty uchar flags\n"
                    "property list ushort uint vertex_indices\nelement edge 1\nproperty int a\nproperty int b\nend_header\n";
    for (const auto& v : square) {
      for (double c : v) put(s, c, true);
      put(s, std::uint8_t{200});
    }
    put(s, std::uint8_t{1});
    put(s, std::uint16_t{4}, true);
    for (std::uint32_t i : {0u, 1u, 2u, 3u}) put(s, i, true);
    put(s, std::uint8_t{0});
    put(s, std::uint16_t{3}, true);
    for (std::uint32_t i : {1u, 4u, 2u}) put(s, i, true);
    put(s, std::int32_t{0}, true);
    put(s, std::int32_t{1}, true);
    write("mesh_ply", "binary_be_double.ply", s);
  }
  { // binary STL: 80-byte header (starting "solid", as some exporters do), 2 triangles
    std::string s = "solid binary seed";
    s.resize(80, ' ');
    put(s, std::uint32_t{2});
    const int tris[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (const auto& t : tris) {
      for (float n : {0.0f, 0.0f, 1.0f}) put(s, n); // the facet normal
      for (int c : t)
        for (double x : square[c]) put(s, static_cast<float>(x));
      put(s, std::uint16_t{0});
    }
    write("mesh_stl", "binary.stl", s);
  }
  write("mesh_stl", "ascii.stl",
        "solid seed\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 1 1 0\n  endloop\n"
        " endfacet\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 1 0\n   vertex 0 1 0e0\n  endloop\n"
        " endfacet\nendsolid seed\nsolid second\n facet normal 0 0 1\n  outer loop\n   vertex 2 0 0\n   vertex 3 0 0\n"
        "   vertex 2 1 1.5\n  endloop\n endfacet\nendsolid second\n");
  write("mesh_obj", "v_vt_vn.obj",
        "# seed\nmtllib none.mtl\no square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nvt 0 0\nvt 1 0\nvn 0 0 1\n"
        "g one\nusemtl x\ns off\nf 1/1/1 2/2/1 3//1 4\nf -4 -2 -1\nl 1 2\n");
}

void partition() {
  ecove::geometry::partition_data d;
  d.schema = ecove::geometry::gaea_schema::uniform(1);
  d.source_vertices = 4;
  d.source_faces = 3;
  for (std::size_t i = 0; i < d.source.size(); ++i) d.source[i] = static_cast<std::uint8_t>(i * 37);
  ecove::geometry::fragment_record a, b;
  a.code = 0;
  a.faces = {0, 2};
  a.centroid = {0.5, 0.5, 0};
  a.bbox_max = {1, 1, 0};
  a.area = 1;
  a.mask = {{0, 1, 2}};
  b.code = 5;
  b.faces = {1};
  b.centroid = {0.2, 0.2, 0.2};
  b.bbox_min = {0, 0, 0};
  b.bbox_max = {0.5, 0.5, 0.5};
  b.area = 0.25;
  b.mask = {{1, 2, 3}, {0, 3, 2}};
  b.mask_type = ecove::geometry::mask_kind::simplified;
  d.fragments = {a, b};
  d.mask_vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const std::string file = ecove::geometry::serialize_partition(d);
  write("partition_file", "whole_file", std::string(1, '\0') + file);
  write("partition_file", "payload", std::string(1, '\1') + file.substr(24, file.size() - 24 - 32));
  d.fragments.clear();
  d.mask_vertices.clear();
  d.source_faces = 0;
  const std::string empty = ecove::geometry::serialize_partition(d);
  write("partition_file", "empty_payload", std::string(1, '\1') + empty.substr(24, empty.size() - 24 - 32));
}

void config() {
  write("cluster_config", "nodes.toml",
        "[scene]\nmesh = \"gaea-sphere:3\"\nmasks = \"flattened\"\n[render]\nmode = \"classic\"\nwidth = 64\nheight = 48\n"
        "[runtime]\nthreads = 1\naccept_key_files = [\"old.key\"]\n[faults]\nsilent_agents = [\"a1\"]\n"
        "[[node]]\nname = \"ds\"\nroles = [\"data-server\", \"compositor\"]\nport = 4700\n"
        "[[node]]\nname = \"a1\"\nroles = [\"agent\"]\nhost = \"10.0.0.2\"\nport = 4701\n");
  write("cluster_config", "shorthand.toml", "agents = 2\n[output]\ndir = 'out/x'\npng = false\n");
}

void blocks() {
  using namespace ecove::actors;
  face_block f;
  f.fragments = {3, 7};
  f.face_ids = {10, 11, 40};
  f.positions = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  f.normals = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  f.triangles = {0, 1, 2, 0, 2, 3, 1, 2, 3};
  bytes b = wire::pack(f);
  b.insert(b.begin(), 0);
  write("wire_blocks", "face_block", b);
  f.normals.clear();
  b = wire::pack(f);
  b.insert(b.begin(), 2);
  write("wire_blocks", "face_block_no_normals", b);
  mask_block m;
  m.positions = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  m.triangles = {0, 1, 2, 0, 2, 3};
  m.fragments = {4, 9};
  m.offsets = {0, 1, 2};
  b = wire::pack(m);
  b.insert(b.begin(), 1);
  write("wire_blocks", "mask_flattened", b);
  m.fragments.clear();
  m.offsets = {0, 2};
  b = wire::pack(m);
  b.insert(b.begin(), 3);
  write("wire_blocks", "mask_complement", b);
  b = wire::pack(mask_block{});
  b.insert(b.begin(), 1);
  write("wire_blocks", "mask_empty", b);
}

void gossip() {
  namespace g = ecove::gossip;
  g::message ping;
  ping.type = g::message_type::ping;
  ping.from = 2, ping.to = 1, ping.target = 1, ping.seq = 17;
  ping.gossip = {{g::member_state::suspect, 3, 4, 0, 2}, {g::member_state::alive, 5, 1, 9, 5}};
  ping.t1 = 1'000'000'123; // clock stamps (wire version 3): a ping carries t1 only
  write("gossip_decode", "ping", g::encode(ping));
  g::message ack;
  ack.type = g::message_type::ack;
  ack.from = 3, ack.to = 1, ack.target = 3, ack.seq = 1;
  ack.t1 = 1'000'000'123, ack.t2 = 1'001'000'000'500, ack.t3 = 1'001'000'020'500; // a clock 1000 s ahead
  write("gossip_decode", "ack", g::encode(ack));
  g::message req = ping;
  req.t1 = 0;
  req.type = g::message_type::ping_req;
  req.target = 4;
  req.gossip = {{g::member_state::dead, 4, 2, 0, 3}};
  write("gossip_decode", "ping_req", g::encode(req));
  g::message join;
  join.type = g::message_type::join;
  join.from = 6, join.to = 1, join.seq = 2, join.part = 1, join.parts = 2;
  join.state = {{g::member_state::alive, 6, 0, 1, 6}, {g::member_state::left, 2, 3, 0, 2},
                {g::member_state::dead, 7, 1, 0, 6}};
  write("gossip_decode", "join_part", g::encode(join));
  g::message gossip;
  gossip.type = g::message_type::gossip;
  gossip.from = 4, gossip.to = 1;
  gossip.gossip = {{g::member_state::suspect, 1, 0, 0, 4}};
  write("gossip_decode", "gossip_accuses_self", g::encode(gossip));
}

// Scripts for fuzz_sealed_open (its header comment documents the tags).
void sealed() {
  const auto a = ecove::fuzz::test_key('a');
  auto id_of = [](const std::array<std::uint8_t, 32>& raw) {
    char b64[64];
    sodium_bin2base64(b64, sizeof b64, raw.data(), raw.size(), sodium_base64_VARIANT_ORIGINAL);
    return ecove::security::cluster_key::from_text(std::string("ecove-key-v1:") + b64).id();
  };
  const auto id = id_of(a);
  auto crafted = [](bytes& s, std::uint8_t key, std::uint8_t sender, std::uint8_t inc, std::uint8_t seq_mode,
                    std::uint64_t seq, const char* text, std::uint16_t flip = 0) {
    s.push_back(1);
    s.push_back(key), s.push_back(sender), s.push_back(inc), s.push_back(seq_mode);
    if (seq_mode == 2) put(s, seq);
    else put(s, static_cast<std::uint16_t>(seq));
    for (int i = 0; i < 24; ++i) s.push_back(static_cast<std::uint8_t>(i * 13 + seq));
    s.push_back(static_cast<std::uint8_t>(std::strlen(text)));
    s.insert(s.end(), text, text + std::strlen(text));
    put(s, flip);
  };
  bytes s;
  crafted(s, 0, 1, 1, 0, 5, "hello");
  crafted(s, 0, 1, 1, 0, 3, "older, in window");
  crafted(s, 0, 1, 1, 0, 3, "replayed");
  crafted(s, 1, 1, 1, 0, 2000, "accepted key, slides");
  crafted(s, 0, 1, 0, 0, 2001, "stale incarnation");
  crafted(s, 0, 1, 1, 0, 900, "below the window");
  crafted(s, 2, 2, 0, 0, 0, "unknown key");
  crafted(s, 0, 2, 0, 0, 1, "tampered", 60);
  crafted(s, 0, 3, 2, 1, 5, "near 2^64");
  crafted(s, 0, 3, 2, 2, 0x0123456789abcdefull, "any");
  write("sealed_open", "window", s);

  s.clear();
  for (const char* t : {"one", "two", ""}) {
    s.push_back(2);
    s.push_back(static_cast<std::uint8_t>(std::strlen(t)));
    s.insert(s.end(), t, t + std::strlen(t));
  }
  s.push_back(3), s.push_back(1); // the second again
  s.push_back(4);
  const std::string text = "ecove-key-v1:AQIDBAUGBwgJCgsMDQ4PEBESExQVFhcYGRobHB0eHyA=\n";
  s.push_back(static_cast<std::uint8_t>(text.size()));
  s.insert(s.end(), text.begin(), text.end());
  write("sealed_open", "seal_replay_keytext", s);

  // A genuine message sealed with key a, as raw bytes (tag 0), then truncated and a bad version.
  ecove::security::keyring ring(ecove::security::cluster_key::from_text(text));
  if (ring.primary().id() != id) std::exit(2);
  ecove::security::sealer sealer(ring, 77, 3);
  const std::string plain = "raw genuine";
  const bytes m = sealer.seal({reinterpret_cast<const std::uint8_t*>(plain.data()), plain.size()});
  s.clear();
  s.push_back(0);
  put(s, static_cast<std::uint16_t>(m.size()));
  s.insert(s.end(), m.begin(), m.end());
  s.push_back(5);
  put(s, std::uint16_t{73});
  s.insert(s.end(), m.begin(), m.begin() + 73);
  s.push_back(10);
  put(s, std::uint16_t{80});
  s.push_back(0xEC), s.push_back(2);
  s.insert(s.end(), m.begin() + 2, m.begin() + 80);
  write("sealed_open", "raw", s);
}

void pixels() {
  using namespace ecove::render;
  const int w = 6, h = 4;
  rgba_image img{w, h, std::vector<std::uint8_t>(4 * w * h, 0)};
  depth_image depth{w, h, std::vector<float>(w * h, 0.0f)};
  for (int i = 0; i < w * h; ++i) {
    img.pixels[4 * i] = static_cast<std::uint8_t>(10 * i);
    img.pixels[4 * i + 1] = 200;
    img.pixels[4 * i + 2] = static_cast<std::uint8_t>(i);
    img.pixels[4 * i + 3] = i % 7 < 3 ? alpha_owned : i % 7 < 5 ? alpha_masked : alpha_empty;
    depth.depth[i] = i % 5 ? 0.1f * static_cast<float>(i % 5) : 0.0f;
  }
  // modes 0 / 1: u8 mode, u8 width - 1, u8 height - 1, u8 parts - 1, then u16 length + bytes each
  auto parts = [&](std::uint8_t mode, const std::vector<encoded_sub_image>& ps) {
    bytes s{mode, w - 1, h - 1, static_cast<std::uint8_t>(ps.size() - 1)};
    for (const auto& p : ps) {
      put(s, static_cast<std::uint16_t>(p.bytes.size()));
      s.insert(s.end(), p.bytes.begin(), p.bytes.end());
    }
    return s;
  };
  const encoded_sub_image a = encode_active_pixels(img);
  rgba_image other = img;
  for (int i = 0; i < w * h; ++i) other.pixels[4 * i + 3] = i % 2 ? alpha_owned : alpha_masked;
  write("active_pixels", "jigsaw_two_parts", parts(0, {a, encode_active_pixels(other)}));
  write("active_pixels", "depth_one_part", parts(1, {encode_color_depth(img, depth)}));
  bytes s{2, 2, 1};
  for (int i = 0; i < 6; ++i) s.insert(s.end(), {static_cast<std::uint8_t>(i), 7, 9, static_cast<std::uint8_t>(i)});
  write("active_pixels", "roundtrip_jigsaw", s);
  s = {3, 2, 1};
  for (int i = 0; i < 6; ++i) {
    s.insert(s.end(), {static_cast<std::uint8_t>(i), 7, 9});
    put(s, i % 2 ? 0.5f : 0.0f);
  }
  write("active_pixels", "roundtrip_depth", s);
}

} // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR (tests/fuzz/corpus)\n", argv[0]);
    return 2;
  }
  if (sodium_init() < 0) return 1;
  root = argv[1];
  meshes();
  partition();
  config();
  blocks();
  gossip();
  sealed();
  pixels();
  std::printf("wrote the generated seeds under %s\n", root.c_str());
  return 0;
}
