#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <cstring>
#include <random>

#include <sodium.h>

#include "geometry/gaea_sphere_mesh.hpp"
#include "geometry/partition_file.hpp"
#include "geometry/partition_mesh.hpp"
#include "test_meshes.hpp"

using namespace ecove::geometry;
namespace fs = std::filesystem;

namespace {

partition_data partition_of(const triangle_mesh& m, const char* schema) {
  partition_options o;
  o.schema = gaea_schema::parse(schema);
  o.weeding = weeding_options{};
  const auto p = partition_mesh(m, o);
  const auto masks = flatten_fragments(m, p.fragments, mask_options{});
  return make_partition_data(m, o.schema, o.rule, o.connectivity, p.fragments, p.codes.codes, masks);
}

bool same(const partition_data& a, const partition_data& b) {
  if (!(a.schema == b.schema) || a.rule != b.rule || a.connectivity != b.connectivity ||
      a.source_vertices != b.source_vertices || a.source_faces != b.source_faces || a.source != b.source ||
      a.fragments.size() != b.fragments.size() || a.mask_vertices != b.mask_vertices)
    return false;
  for (std::size_t k = 0; k < a.fragments.size(); ++k) {
    const auto &x = a.fragments[k], &y = b.fragments[k];
    if (x.code != y.code || x.faces != y.faces || x.centroid != y.centroid || x.bbox_min != y.bbox_min ||
        x.bbox_max != y.bbox_max || x.area != y.area || x.mask != y.mask || x.mask_type != y.mask_type)
      return false;
  }
  return true;
}

// Gives mutated bytes a consistent payload size and a valid trailer checksum, so that the
// parser's structural checks, not just the checksum, meet the damage.
void reseal(std::string& m) {
  const std::uint64_t payload = m.size() - 56;
  std::memcpy(m.data() + 16, &payload, 8);
  m.resize(m.size() - 32);
  unsigned char sum[32];
  crypto_generichash(sum, 32, reinterpret_cast<const unsigned char*>(m.data()), m.size(), nullptr, 0);
  m.append(reinterpret_cast<const char*>(sum), 32);
}

} // namespace

TEST_CASE("partition_file: round trip keeps every fragment and mask", "[geometry]") {
  std::vector<std::pair<std::string, triangle_mesh>> meshes{{"gaea-sphere:4", gaea_sphere_mesh(4)}};
  if (const auto* b = ecove::testing::need_mesh("bunny.ply", "the round trip also runs on the bunny")) meshes.emplace_back("bunny", *b);
  for (const auto& [name, m] : meshes) {
    INFO(name);
    const partition_data d = partition_of(m, "gaea-3");
    const fs::path file = fs::temp_directory_path() / "ecove_round_trip.ecp";
    write_partition_file(file, d);
    const partition_data back = read_partition_file(file);
    CHECK(same(d, back));
    CHECK_NOTHROW(check_partition_matches(back, m, name));
    std::size_t faces = 0;
    for (const auto& f : back.fragments) faces += f.faces.size();
    CHECK(faces == m.faces.size());
    fs::remove(file);
  }
}

TEST_CASE("partition_file: a file for another mesh is refused", "[geometry]") {
  const partition_data d = partition_of(gaea_sphere_mesh(4), "gaea-3");
  CHECK_THROWS_WITH(check_partition_matches(d, gaea_sphere_mesh(5), "s.ecp"), Catch::Contains("s.ecp") && Catch::Contains("not this one"));
  triangle_mesh moved = gaea_sphere_mesh(4);
  moved.vertices[7].x += 1e-9;
  CHECK_THROWS_WITH(check_partition_matches(d, moved, "s.ecp"), Catch::Contains("different mesh"));
}

TEST_CASE("partition_file: truncated, corrupted, foreign and other-version files give clear errors", "[geometry]") {
  const std::string good = serialize_partition(partition_of(gaea_sphere_mesh(3), "gaea-3"));
  REQUIRE_NOTHROW(parse_partition(good, "p.ecp"));
  CHECK_THROWS_WITH(parse_partition("", "p.ecp"), Catch::Contains("p.ecp: truncated"));
  CHECK_THROWS_WITH(parse_partition(good.substr(0, good.size() - 1), "p.ecp"), Catch::Contains("truncated"));
  CHECK_THROWS_WITH(parse_partition(good.substr(0, 100), "p.ecp"), Catch::Contains("truncated"));
  CHECK_THROWS_WITH(parse_partition(good + "x", "p.ecp"), Catch::Contains("trailing bytes"));
  CHECK_THROWS_WITH(parse_partition("ply\nformat ascii 1.0\n" + std::string(100, ' '), "p.ecp"),
                    Catch::Contains("not an ecove partition file"));
  std::string v3 = good;
  v3[8] = 3;
  CHECK_THROWS_WITH(parse_partition(v3, "p.ecp"), Catch::Contains("file version 3, this build reads version 2"));
  std::string v1 = good;
  v1[8] = 1; // written before coordinates were read in double
  CHECK_THROWS_WITH(parse_partition(v1, "p.ecp"), Catch::Contains("file version 1, this build reads version 2") &&
                                                      Catch::Contains("re-run ecove partition --out"));
  std::string flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  CHECK_THROWS_WITH(parse_partition(flipped, "p.ecp"), Catch::Contains("checksum mismatch"));
  CHECK_THROWS_WITH(read_partition_file("/nonexistent/p.ecp"), Catch::Contains("/nonexistent/p.ecp: cannot open"));
}

TEST_CASE("partition_file: bounded random mutations never crash or read wrong", "[geometry]") {
  // 20,000 mutants of a small file: flipped bytes, truncations, insertions. Each must either
  // throw partition_file_error or, if resealed with a valid checksum, parse into data that
  // still holds the file's invariants. Half are resealed so the structural checks are reached.
  const partition_data original = partition_of(gaea_sphere_mesh(3), "gaea-3");
  const std::string good = serialize_partition(original);
  std::mt19937_64 rng(424242);
  std::size_t rejected = 0, parsed = 0;
  for (int i = 0; i < 20'000; ++i) {
    std::string m = good;
    switch (rng() % 4) {
    case 0: // flip 1-4 bytes
      for (int k = 0, n = 1 + static_cast<int>(rng() % 4); k < n; ++k) m[rng() % m.size()] ^= static_cast<char>(1 + rng() % 255);
      break;
    case 1: m.resize(rng() % m.size()); break;
    case 2: m.insert(rng() % m.size(), std::string(1 + rng() % 16, static_cast<char>(rng()))); break;
    case 3: // overwrite a 4-byte field with an extreme value
    {
      const std::uint32_t extremes[] = {0u, 1u, 0x7fffffffu, 0xffffffffu, 0x80000000u};
      const std::uint32_t v = extremes[rng() % 5];
      const std::size_t at = rng() % (m.size() - 4);
      std::memcpy(m.data() + at, &v, 4);
      break;
    }
    }
    if (m == good) continue;
    if (i % 2 == 1 && m.size() >= 56) reseal(m);
    try {
      const partition_data d = parse_partition(m, "mutant.ecp");
      ++parsed;
      // Accepted: it must still be a consistent partition of source_faces faces.
      std::vector<char> seen(d.source_faces, 0);
      for (const auto& f : d.fragments) {
        REQUIRE(!f.faces.empty());
        for (auto face : f.faces) {
          REQUIRE(face < d.source_faces);
          REQUIRE(!seen[face]);
          seen[face] = 1;
        }
        for (const auto& t : f.mask)
          for (auto v : t) REQUIRE(v < d.mask_vertices.size());
      }
    } catch (const partition_file_error& e) {
      ++rejected;
      REQUIRE_THAT(e.what(), Catch::StartsWith("mutant.ecp: "));
    }
  }
  WARN("mutants: " << rejected << " rejected, " << parsed << " parsed");
  CHECK(rejected > 15'000);
}
