#include <catch2/catch.hpp>

#include <algorithm>

#include "actors/frame_assembler.hpp"
#include "actors/ring_change.hpp"

using namespace ecove::actors;

TEST_CASE("takeover: each lost set goes to the nearest live agent before it", "[actors]") {
  // One lost: its watcher (the one before it) takes the buddy set it holds.
  auto t = plan_takeover({1, 1, 0, 1}, true);
  CHECK(t.survivors == std::vector<std::uint32_t>{0, 1, 3});
  CHECK(t.takes_buddy == std::vector<std::uint8_t>{0, 1, 0});
  CHECK(t.from_data_server == std::vector<std::vector<std::uint32_t>>{{}, {}, {}});
  // The first lost: the last agent watched it (the ring wraps).
  t = plan_takeover({0, 1, 1, 1}, true);
  CHECK(t.takes_buddy == std::vector<std::uint8_t>{0, 0, 1});
  // Two neighbours lost: 1 takes 2's set from its buddy copy, 3's comes from the data server.
  t = plan_takeover({1, 1, 0, 0, 1}, true);
  CHECK(t.survivors == std::vector<std::uint32_t>{0, 1, 4});
  CHECK(t.takes_buddy == std::vector<std::uint8_t>{0, 1, 0});
  CHECK(t.from_data_server == std::vector<std::vector<std::uint32_t>>{{}, {3}, {}});
  // Two apart: both watchers alive, both take their buddy sets.
  t = plan_takeover({0, 1, 0, 1, 1}, true);
  CHECK(t.takes_buddy == std::vector<std::uint8_t>{1, 0, 1});
  // While a ring is still forming nobody's buddy copy is current: the data server sends.
  t = plan_takeover({1, 0, 1}, false);
  CHECK(t.takes_buddy == std::vector<std::uint8_t>{0, 0});
  CHECK(t.from_data_server == std::vector<std::vector<std::uint32_t>>{{1}, {}});
  CHECK(plan_takeover({0, 0}, true).survivors.empty());
}

TEST_CASE("takeover: the new owner sets are the unions, every face once", "[actors]") {
  owner_plan before;
  before.fragments_of = {{0, 4}, {1}, {2, 5}, {3}};
  before.faces_of = {{0, 1, 9}, {2}, {3, 7}, {4, 5}};
  for (const auto& f : before.fragments_of) before.digests.push_back(owner_set_digest(f));
  const auto t = plan_takeover({1, 1, 0, 0}, true);
  const auto after = plan_after_takeover(before, t);
  REQUIRE(after.faces_of.size() == 2);
  // 2 is lost: its watcher 1 takes its buddy copy. 3 is lost: its nearest live predecessor is 1
  // again, which gets it from the data server's copy (2, which held it, is gone too).
  CHECK(t.from_data_server == std::vector<std::vector<std::uint32_t>>{{}, {3}});
  CHECK(after.fragments_of[0] == std::vector<std::uint32_t>{0, 4});
  CHECK(after.fragments_of[1] == std::vector<std::uint32_t>{1, 2, 3, 5});
  CHECK(after.faces_of[0] == std::vector<std::uint32_t>{0, 1, 9});
  CHECK(after.faces_of[1] == std::vector<std::uint32_t>{2, 3, 4, 5, 7});
  CHECK(after.digests[0] == before.digests[0]);
  CHECK(after.digests[1] == owner_set_digest({1, 2, 3, 5}));
}

TEST_CASE("blocks: merging and removing faces keep every face's corners", "[actors]") {
  // Two blocks of a strip of quads: face f has corners (f, 0), (f + 1, 0), (f, 1).
  auto block_of = [](std::vector<std::uint32_t> faces) {
    face_block b;
    b.face_ids = faces;
    for (auto f : faces) {
      const auto base = static_cast<std::uint32_t>(b.positions.size() / 3);
      b.positions.insert(b.positions.end(), {double(f), 0, 0, double(f + 1), 0, 0, double(f), 1, 0});
      b.normals.insert(b.normals.end(), {0, 0, 1, 0, 0, 1, 0, 0, 1});
      b.triangles.insert(b.triangles.end(), {base, base + 1, base + 2});
    }
    return b;
  };
  auto corners = [](const face_block& b, std::size_t i) {
    std::vector<double> c;
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) c.push_back(b.positions[3 * b.triangles[3 * i + k] + d]);
    return c;
  };
  auto a = block_of({1, 4, 6});
  a.fragments = {2, 9};
  auto b = block_of({0, 4, 5});
  b.fragments = {3};
  const auto m = merge_blocks(a, b);
  CHECK(m.face_ids == std::vector<std::uint32_t>{0, 1, 4, 5, 6});
  CHECK(m.fragments == std::vector<std::uint32_t>{2, 3, 9});
  CHECK(m.normals.size() == m.positions.size());
  const auto ref = block_of({0, 1, 4, 5, 6});
  for (std::size_t i = 0; i < m.face_ids.size(); ++i) CHECK(corners(m, i) == corners(ref, i));
  const auto r = remove_faces(m, {1, 5});
  CHECK(r.face_ids == std::vector<std::uint32_t>{0, 4, 6});
  CHECK(r.positions.size() == 9 * 3); // the vertices only removed faces used are gone
  const auto ref2 = block_of({0, 4, 6});
  for (std::size_t i = 0; i < r.face_ids.size(); ++i) CHECK(corners(r, i) == corners(ref2, i));
}

TEST_CASE("masks: removing fragments keeps the others' triangles", "[actors]") {
  mask_block m;
  m.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 2, 2, 0};
  m.fragments = {7, 3, 5};
  m.triangles = {0, 1, 2, 1, 3, 2, 2, 3, 4, 0, 2, 4};
  m.offsets = {0, 1, 3, 4};
  const auto r = remove_fragments(m, {3});
  CHECK(r.fragments == std::vector<std::uint32_t>{7, 5});
  CHECK(r.offsets == std::vector<std::uint32_t>{0, 1, 2});
  REQUIRE(r.triangles.size() == 6);
  auto corner = [](const mask_block& b, std::size_t t, int k) {
    const auto v = b.triangles[3 * t + k];
    return std::vector<double>{b.positions[3 * v], b.positions[3 * v + 1], b.positions[3 * v + 2]};
  };
  for (int k = 0; k < 3; ++k) {
    CHECK(corner(r, 0, k) == corner(m, 0, k));
    CHECK(corner(r, 1, k) == corner(m, 3, k));
  }
  CHECK(remove_fragments(m, {7, 3, 5}).triangles.empty());
}
