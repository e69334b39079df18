#include "actors/check_received.hpp"

#include <cmath>

namespace ecove::actors {
namespace {

std::string check_positions(const std::vector<double>& positions) {
  if (positions.size() % 3 != 0) return std::to_string(positions.size()) + " position values are not x, y, z triples";
  for (std::size_t i = 0; i < positions.size(); ++i)
    if (!std::isfinite(positions[i])) return "vertex " + std::to_string(i / 3) + " is not finite";
  return {};
}

std::string check_triangles(const std::vector<std::uint32_t>& triangles, std::size_t vertices) {
  if (triangles.size() % 3 != 0) return std::to_string(triangles.size()) + " vertex indices are not triangles";
  for (std::size_t i = 0; i < triangles.size(); ++i)
    if (triangles[i] >= vertices)
      return "triangle " + std::to_string(i / 3) + " names vertex " + std::to_string(triangles[i]) + " of " +
             std::to_string(vertices);
  return {};
}

std::string in(const char* what, std::string error) { return error.empty() ? error : std::string(what) + ": " + error; }

/// Empty when the received byte is one of E's values (modes.hpp), else what it is.
template <class E> std::string unnamed(E e) {
  if (is_named(e)) return {};
  return std::string(enum_table<E>::what) + " " + std::to_string(static_cast<unsigned>(e)) + " is not " + enum_choices<E>();
}

std::string check_settings(const render_settings& s) {
  if (const std::string e = unnamed(s.mode); !e.empty()) return e;
  if (const std::string e = unnamed(s.masks); !e.empty()) return e;
  if (const std::string e = unnamed(s.token); !e.empty()) return e;
  if (const std::string e = unnamed(s.lod); !e.empty()) return e;
  if (const std::string e = unnamed(s.up); !e.empty()) return e;
  if (!(s.fov >= render::min_fov && s.fov <= render::max_fov)) return "field of view " + std::to_string(s.fov) + " is not 5 to 120 degrees";
  if (!(s.lod_error >= 0.0 && s.lod_error <= 1000.0)) return "lod_error " + std::to_string(s.lod_error) + " is not 0 to 1000 pixels";
  if (s.tokens < 1 || s.tokens > 64) return std::to_string(s.tokens) + " tokens in flight is not 1 to 64";
  if (s.width < 1 || s.width > 16384 || s.height < 1 || s.height > 16384)
    return "frame size " + std::to_string(s.width) + "x" + std::to_string(s.height) + " is not 1 to 16384 a side";
  if (!std::isfinite(s.cx) || !std::isfinite(s.cy) || !std::isfinite(s.cz) || !std::isfinite(s.radius) || !(s.radius > 0) ||
      !std::isfinite(s.pitch))
    return "the scene's bounding sphere or the camera pitch is not finite and positive";
  return {};
}

} // namespace

std::string check_block(const face_block& b) {
  if (auto e = check_positions(b.positions); !e.empty()) return e;
  const std::size_t vertices = b.positions.size() / 3;
  if (!b.normals.empty() && b.normals.size() != b.positions.size())
    return std::to_string(b.normals.size() / 3) + " normals for " + std::to_string(vertices) + " vertices";
  for (float n : b.normals)
    if (!std::isfinite(n)) return "a normal is not finite";
  if (b.triangles.size() != 3 * b.face_ids.size())
    return std::to_string(b.triangles.size()) + " vertex indices for " + std::to_string(b.face_ids.size()) + " faces";
  if (!b.colors.empty() && b.colors.size() != vertices)
    return std::to_string(b.colors.size()) + " colours for " + std::to_string(vertices) + " vertices";
  for (std::uint32_t c : b.colors)
    if (c > 0xffffff) return "a colour is not 0xRRGGBB";
  for (std::size_t i = 1; i < b.face_ids.size(); ++i)
    if (b.face_ids[i] <= b.face_ids[i - 1]) return "face ids are not ascending at " + std::to_string(i);
  return check_triangles(b.triangles, vertices);
}

std::string check_block(const mask_block& b) {
  if (auto e = check_positions(b.positions); !e.empty()) return e;
  if (auto e = check_triangles(b.triangles, b.positions.size() / 3); !e.empty()) return e;
  const std::size_t total = b.triangles.size() / 3;
  if (b.offsets.empty() && b.fragments.empty() && total == 0) return {}; // no masks
  // Flattened masks: one offset per fragment and the total; a complement mask: {0, total}.
  if (b.offsets.size() != b.fragments.size() + 1 && !(b.fragments.empty() && b.offsets.size() == 2))
    return std::to_string(b.offsets.size()) + " offsets for " + std::to_string(b.fragments.size()) + " fragments";
  if (b.offsets.front() != 0 || b.offsets.back() != total)
    return "offsets run from " + std::to_string(b.offsets.front()) + " to " + std::to_string(b.offsets.back()) +
           ", not 0 to " + std::to_string(total);
  for (std::size_t i = 1; i < b.offsets.size(); ++i)
    if (b.offsets[i] < b.offsets[i - 1]) return "offsets decrease at " + std::to_string(i);
  return {};
}

std::string check_scene_part(const scene_part& p) {
  if (p.agents == 0 || p.peer >= p.agents)
    return "peer " + std::to_string(p.peer) + " of a ring of " + std::to_string(p.agents);
  if (auto e = check_settings(p.settings); !e.empty()) return e;
  if (auto e = in("own faces", check_block(p.own)); !e.empty()) return e;
  if (auto e = in("exact masks", check_block(p.exact_masks)); !e.empty()) return e;
  return in("masks", check_block(p.masks));
}

std::string check_ring_update(const ring_update& u) {
  if (u.agents == 0 || u.peer >= u.agents)
    return "peer " + std::to_string(u.peer) + " of a ring of " + std::to_string(u.agents);
  if (auto e = in("extra faces", check_block(u.extra)); !e.empty()) return e;
  return u.new_masks ? in("masks", check_block(u.masks)) : std::string();
}

} // namespace ecove::actors
