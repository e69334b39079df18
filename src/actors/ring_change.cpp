#include "actors/ring_change.hpp"

#include <algorithm>
#include <set>

#include "actors/frame_assembler.hpp"
#include "geometry/local_numbering.hpp"

namespace ecove::actors {

takeover plan_takeover(const std::vector<std::uint8_t>& alive, bool buddy_sets_current) {
  takeover t;
  const auto n = static_cast<std::uint32_t>(alive.size());
  std::vector<std::uint32_t> new_pos(n, 0);
  for (std::uint32_t p = 0; p < n; ++p)
    if (alive[p]) {
      new_pos[p] = static_cast<std::uint32_t>(t.survivors.size());
      t.survivors.push_back(p);
    }
  if (t.survivors.empty()) return t;
  t.takes_buddy.assign(t.survivors.size(), 0);
  t.from_data_server.resize(t.survivors.size());
  for (std::uint32_t d = 0; d < n; ++d) {
    if (alive[d]) continue;
    std::uint32_t taker = (d + n - 1) % n;
    while (!alive[taker]) taker = (taker + n - 1) % n;
    const bool watcher = taker == (d + n - 1) % n; // it held d's set as its buddy set
    if (watcher && buddy_sets_current) t.takes_buddy[new_pos[taker]] = 1;
    else t.from_data_server[new_pos[taker]].push_back(d);
  }
  return t;
}

owner_plan plan_after_takeover(const owner_plan& before, const takeover& t) {
  owner_plan after;
  const auto n = static_cast<std::uint32_t>(before.faces_of.size());
  for (std::size_t i = 0; i < t.survivors.size(); ++i) {
    const std::uint32_t p = t.survivors[i];
    std::vector<std::uint32_t> sets{p};
    if (t.takes_buddy[i]) sets.push_back((p + 1) % n);
    sets.insert(sets.end(), t.from_data_server[i].begin(), t.from_data_server[i].end());
    std::vector<std::uint32_t> faces, frags;
    for (auto s : sets) {
      faces.insert(faces.end(), before.faces_of[s].begin(), before.faces_of[s].end());
      if (!before.fragments_of.empty())
        frags.insert(frags.end(), before.fragments_of[s].begin(), before.fragments_of[s].end());
    }
    std::sort(faces.begin(), faces.end());
    std::sort(frags.begin(), frags.end());
    after.faces_of.push_back(std::move(faces));
    if (!before.fragments_of.empty()) after.fragments_of.push_back(frags);
    after.digests.push_back(owner_set_digest(before.fragments_of.empty() ? after.faces_of.back() : frags));
  }
  return after;
}

face_block merge_blocks(const face_block& a, const face_block& b) {
  // Vertices are not shared between the blocks: two vertices at one position may carry different
  // normals (a crease), and shading must stay the single node's.
  face_block out;
  const bool normals = !a.normals.empty() && !b.normals.empty();
  out.positions = a.positions;
  out.positions.insert(out.positions.end(), b.positions.begin(), b.positions.end());
  if (normals) {
    out.normals = a.normals;
    out.normals.insert(out.normals.end(), b.normals.begin(), b.normals.end());
  }
  if (!a.colors.empty() && !b.colors.empty()) { // the mesh's colours, when both blocks carry them
    out.colors = a.colors;
    out.colors.insert(out.colors.end(), b.colors.begin(), b.colors.end());
  }
  const auto shift = static_cast<std::uint32_t>(a.positions.size() / 3);
  auto add_face = [&](const face_block& src, std::size_t f, std::uint32_t base) {
    out.face_ids.push_back(src.face_ids[f]);
    for (int k = 0; k < 3; ++k) out.triangles.push_back(base + src.triangles[3 * f + k]);
  };
  std::size_t i = 0, j = 0;
  while (i < a.face_ids.size() || j < b.face_ids.size()) {
    if (j == b.face_ids.size() || (i < a.face_ids.size() && a.face_ids[i] < b.face_ids[j])) {
      add_face(a, i++, 0);
    } else if (i < a.face_ids.size() && a.face_ids[i] == b.face_ids[j]) { // in both: once
      add_face(a, i++, 0);
      ++j;
    } else {
      add_face(b, j++, shift);
    }
  }
  std::set_union(a.fragments.begin(), a.fragments.end(), b.fragments.begin(), b.fragments.end(),
                 std::back_inserter(out.fragments));
  return out;
}

face_block remove_faces(const face_block& b, const std::vector<std::uint32_t>& faces) {
  face_block out;
  out.fragments = b.fragments;
  geometry::local_numbering local(b.positions.size() / 3);
  std::size_t r = 0;
  for (std::size_t f = 0; f < b.face_ids.size(); ++f) {
    while (r < faces.size() && faces[r] < b.face_ids[f]) ++r;
    if (r < faces.size() && faces[r] == b.face_ids[f]) continue;
    out.face_ids.push_back(b.face_ids[f]);
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t l = b.triangles[3 * f + k];
      const auto [to, fresh] = local.add(l);
      if (fresh) {
        out.positions.insert(out.positions.end(), {b.positions[3 * l], b.positions[3 * l + 1], b.positions[3 * l + 2]});
        if (!b.normals.empty()) out.normals.insert(out.normals.end(), {b.normals[3 * l], b.normals[3 * l + 1], b.normals[3 * l + 2]});
        if (!b.colors.empty()) out.colors.push_back(b.colors[l]);
      }
      out.triangles.push_back(to);
    }
  }
  return out;
}

mask_block remove_fragments(const mask_block& m, const std::vector<std::uint32_t>& fragments) {
  const std::set<std::uint32_t> drop(fragments.begin(), fragments.end());
  mask_block out;
  geometry::local_numbering local(m.positions.size() / 3);
  for (std::size_t k = 0; k < m.fragments.size(); ++k) {
    if (drop.count(m.fragments[k])) continue;
    out.fragments.push_back(m.fragments[k]);
    out.offsets.push_back(static_cast<std::uint32_t>(out.triangles.size() / 3));
    for (std::size_t t = m.offsets[k]; t < m.offsets[k + 1]; ++t)
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t l = m.triangles[3 * t + c];
        const auto [to, fresh] = local.add(l);
        if (fresh) out.positions.insert(out.positions.end(), {m.positions[3 * l], m.positions[3 * l + 1], m.positions[3 * l + 2]});
        out.triangles.push_back(to);
      }
  }
  out.offsets.push_back(static_cast<std::uint32_t>(out.triangles.size() / 3));
  return out;
}

} // namespace ecove::actors
