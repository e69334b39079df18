#include "render/agent_scene.hpp"

#include <algorithm>
#include <cmath>
#include <chrono>
#include <future>
#include <optional>
#include <utility>

#include "geometry/release_memory.hpp"
#include "render/cull_clusters.hpp"

namespace ecove::render {

namespace {
/// The own triangles' and the masks' hierarchies (render space; either set may be empty).
agent_scene::lod_built build_levels(std::span<const glm::vec3> own_positions, std::span<const std::array<std::uint32_t, 3>> own,
                                    std::span<const glm::vec3> mask_positions, std::span<const std::array<std::uint32_t, 3>> masks,
                                    const agent_scene_options& o) {
  geometry::lod_options lo = o.lod;
  lo.clusters = o.clusters;
  agent_scene::lod_built b;
  b.own = geometry::build_lod(own_positions, own, lo);
  // The masks in levels too: they hide, so a level's error moves what they hide by as much.
  if (!masks.empty()) b.masks = geometry::build_lod(mask_positions, masks, lo);
  return b;
}
} // namespace

agent_scene::agent_scene(gl_renderer& renderer, std::span<const glm::vec3> centred, std::span<const std::array<std::uint32_t, 3>> own,
                         const std::vector<glm::dvec3>& mask_vertices, std::span<const std::array<std::uint32_t, 3>> mask_triangles,
                         const bounding_sphere& bounds, const agent_scene_options& o)
    : r_(renderer), o_(o) {
  std::vector<std::uint8_t> used(centred.size(), 0);
  for (const auto& t : own)
    for (auto v : t) used[v] = 1;
  for (std::size_t v = 0; v < centred.size(); ++v)
    if (used[v]) own_points_.push_back(centred[v]);
  own_full_ = own.size();
  if (o.occlusion) own_vertices_.assign(centred.begin(), centred.end());
  std::vector<glm::vec3> mc(mask_vertices.size());
  for (std::size_t v = 0; v < mask_vertices.size(); ++v) mc[v] = render_space_f(bounds, mask_vertices[v]);
  const bool lod = o.lod_error > 0.0 && o.cull_clusters;
  if (lod && !o.lod_background) {
    auto b = build_levels(centred, own, mc, mask_triangles, o);
    adopt_own(std::move(b.own));
    if (!mask_triangles.empty()) adopt_masks(std::move(b.masks), mask_vertices);
    return;
  }
  {
    auto own_c = geometry::build_clusters(centred, own, o.clusters);
    own_clusters_ = std::move(own_c.clusters);
    own_ = r_.scene_triangles(own_c.triangles);
    own_tris_ = static_cast<std::uint32_t>(own_c.triangles.size());
    if (o.occlusion) own_triangles_ = std::move(own_c.triangles);
  }
  if (!mask_triangles.empty()) {
    auto mask_c = geometry::build_clusters(mc, mask_triangles, o.clusters);
    mask_clusters_ = std::move(mask_c.clusters);
    masks_ = r_.mask_triangles(mask_vertices, mask_c.triangles);
    mask_tris_ = static_cast<std::uint32_t>(mask_c.triangles.size());
  }
  if (lod) { // full detail until the levels are built, on one worker thread, from copies
    if (!mask_triangles.empty()) mask_vertices_ = mask_vertices;
    agent_scene_options bo = o;
    bo.lod.threads = 1;
    pending_build_ = [p = std::vector<glm::vec3>(centred.begin(), centred.end()),
                      t = std::vector<std::array<std::uint32_t, 3>>(own.begin(), own.end()), mp = std::move(mc),
                      mt = std::vector<std::array<std::uint32_t, 3>>(mask_triangles.begin(), mask_triangles.end()), bo] {
      return build_levels(p, t, mp, mt, bo);
    };
  }
}

agent_scene::~agent_scene() {
  if (lod_building_.valid()) lod_building_.wait(); // it reads only its own copies
}

void agent_scene::adopt_own(geometry::lod_hierarchy h) {
  own_clusters_ = std::move(h.clusters);
  own_ = r_.scene_triangles(h.triangles);
  own_tris_ = static_cast<std::uint32_t>(h.triangles.size());
  if (o_.occlusion) own_triangles_ = std::move(h.triangles);
  geometry::release(h.triangles); // uploaded: not kept a second time (`= {}` would keep the capacity)
  lod_ = std::move(h);
  own_seen_.clear();
}

void agent_scene::adopt_masks(geometry::lod_hierarchy h, const std::vector<glm::dvec3>& vertices) {
  mask_clusters_ = std::move(h.clusters);
  masks_ = r_.mask_triangles(vertices, h.triangles);
  mask_tris_ = static_cast<std::uint32_t>(h.triangles.size());
  geometry::release(h.triangles);
  mask_lod_ = std::move(h);
  mask_seen_.clear();
}

bool agent_scene::poll_lod(bool wait) {
  if (pending_build_ && (wait || frames_begun_ > 1)) // from the second frame on: the first does not share the cores
    lod_building_ = std::async(std::launch::async, std::exchange(pending_build_, {}));
  if (!lod_building_.valid()) return !lod_.groups.empty();
  if (!wait && lod_building_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return false;
  auto b = lod_building_.get(); // rethrows what the build threw
  adopt_own(std::move(b.own));
  if (!mask_vertices_.empty()) adopt_masks(std::move(b.masks), mask_vertices_);
  geometry::release(mask_vertices_);
  return true;
}

pixel_rect agent_scene::own_rect(const camera& cam) const {
  return screen_rect(own_points_, cam, r_.width(), r_.height());
}

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Clusters of `all` (or of those `among` names) that pass the frustum and cone tests (and meet
/// `region`, for masks), by index; counts the own ones' tests into `n` when given.
std::vector<std::uint32_t> candidates(std::span<const geometry::cluster> all, const cluster_view& v, bool cone,
                                      const std::optional<pixel_rect>& region, agent_draw_counts* n,
                                      const std::vector<std::uint32_t>* among = nullptr) {
  std::vector<std::uint32_t> out;
  const std::size_t count = among ? among->size() : all.size();
  for (std::size_t k = 0; k < count; ++k) {
    const std::uint32_t i = among ? (*among)[k] : static_cast<std::uint32_t>(k);
    const auto& c = all[i];
    if (v.outside_frustum(c)) {
      if (n) ++n->culled_frustum;
    } else if (cone && v.faces_away(c)) {
      if (n) ++n->culled_cone;
    } else if (region) {
      if (!intersect(v.rect(c), *region).empty()) out.push_back(i);
    } else {
      out.push_back(i);
    }
  }
  if (n) n->clusters += count;
  return out;
}

/// Whether cluster `c` could change a pixel of `region` past the depth in `z`.
bool may_show(const geometry::cluster& c, const cluster_view& v, const depth_pyramid& z, const pixel_rect& region) {
  const auto nearest = v.nearest_depth(c);
  if (!nearest) return true; // it reaches the near plane
  const pixel_rect m = intersect(v.rect(c), region);
  if (const auto bound = v.surface_bound(c)) return z.may_show(m, *nearest, *bound);
  return z.may_show(m, *nearest);
}

/// The clusters picked for a frame, by what the last frame saw: the first pass draws `first`;
/// `was` are their indices, `rest` the others'.
struct two_pass {
  std::vector<gl_renderer::triangle_range> first;
  std::vector<std::uint32_t> was, rest;
};
two_pass split_seen(std::span<const geometry::cluster> all, std::span<const std::uint32_t> picked, std::vector<std::uint8_t>& seen) {
  seen.resize(all.size(), 0);
  two_pass p;
  for (auto i : picked) {
    if (seen[i]) {
      p.first.push_back({all[i].first, all[i].count});
      p.was.push_back(i);
    } else {
      p.rest.push_back(i);
    }
  }
  return p;
}

/// After the first pass: `seen` becomes what may show against its depth (`shows(i)`), the
/// first pass's clusters included (a hidden one drops out); returns the rest that may show,
/// counting the others into *culled and the triangles kept into *drawn.
template <class Shows>
std::vector<gl_renderer::triangle_range> second_pass_of(std::span<const geometry::cluster> all, const two_pass& p,
                                                        std::vector<std::uint8_t>& seen, const Shows& shows, std::size_t* culled,
                                                        std::size_t* drawn) {
  std::fill(seen.begin(), seen.end(), 0);
  for (auto i : p.was) seen[i] = shows(i);
  std::vector<gl_renderer::triangle_range> out;
  for (auto i : p.rest) {
    if (!shows(i)) {
      if (culled) ++*culled;
      continue;
    }
    seen[i] = 1;
    out.push_back({all[i].first, all[i].count});
    *drawn += all[i].count;
  }
  return out;
}

/// After a frame whose second pass drew most of it (the first frame, when nothing was seen, or
/// a jump in view), everything it drew would be the next frame's first pass: the seen flags are
/// tested again against the finished frame's depth. One more read-back, in those frames only.
template <class Shows> void settle_seen(std::vector<std::uint8_t>& seen, const Shows& shows) {
  for (std::uint32_t i = 0; i < seen.size(); ++i)
    if (seen[i]) seen[i] = shows(i);
}

/// The clusters of the levels `h` chooses for `cam` into `active`; their triangles into *n and
/// the mean rank of the levels in the cut into *level.
void cut_of(const geometry::lod_hierarchy& h, const camera& cam, int height, double max_pixels, std::vector<std::uint32_t>& active,
            std::size_t* n, double* level) {
  const glm::dmat4 view(cam.view);
  const glm::dvec3 forward = -glm::dvec3(view[0][2], view[1][2], view[2][2]); // the view's -z, in render space
  const double pixels_per_unit = 0.5 * height * double(cam.projection[1][1]);
  const auto levels = geometry::choose_levels(h, eye_of(cam), forward, pixels_per_unit, cam.near_plane, max_pixels);
  active.clear();
  std::size_t triangles = 0;
  double level_sum = 0.0;
  for (const auto index : levels) {
    const auto& l = h.levels[index];
    for (std::uint32_t c = l.first_cluster; c < l.first_cluster + l.clusters; ++c) active.push_back(c);
    triangles += l.triangles;
    level_sum += l.rank;
  }
  if (n) *n = triangles;
  if (level) *level = levels.empty() ? 0.0 : level_sum / double(levels.size());
}
} // namespace

const std::vector<std::uint32_t>* agent_scene::choose_cut(const camera& cam) {
  ++frames_begun_;
  poll_lod(false); // levels built in the background replace full detail from this frame on
  counts_.own_cut = own_full_;
  if (!mask_lod_.groups.empty()) cut_of(mask_lod_, cam, r_.height(), o_.lod_error, mask_active_, nullptr, nullptr);
  if (lod_.groups.empty()) return nullptr;
  cut_of(lod_, cam, r_.height(), o_.lod_error, active_, &counts_.own_cut, &counts_.lod_level);
  return &active_;
}

const std::vector<std::uint32_t>* agent_scene::mask_cut() const { return mask_lod_.groups.empty() ? nullptr : &mask_active_; }

rgba_image agent_scene::render(const camera& cam) {
  const auto t0 = std::chrono::steady_clock::now();
  const bool cone = o_.cull_back && o_.front_ccw;
  const pixel_rect rect = own_rect(cam);
  if (!o_.cull_clusters) {
    r_.set_agent_scissor(o_.scissor ? std::optional<pixel_rect>(rect) : std::nullopt);
    const gl_renderer::triangle_range own_all{0, own_tris_}, mask_all{0, mask_tris_};
    counts_ = {own_tris_, mask_tris_, ms_since(t0)};
    counts_.own_cut = own_full_;
    auto all = [&](const depth_tiles*) { return std::vector<gl_renderer::triangle_range>{mask_all}; };
    return r_.render_agent(cam, *own_, std::span(&own_all, 1), masks_.get(), all, 0);
  }
  r_.set_agent_scissor(o_.scissor ? std::optional<pixel_rect>(rect) : std::nullopt);
  if (o_.occlusion) return render_occluded(cam, rect, t0);
  counts_ = {};
  const auto* cut = choose_cut(cam);
  std::vector<gl_renderer::triangle_range> own_ranges;
  for (auto i : candidates(own_clusters_, cluster_view(cam, r_.width(), r_.height()), cone, std::nullopt, &counts_, cut)) {
    own_ranges.push_back({own_clusters_[i].first, own_clusters_[i].count});
    counts_.own += own_clusters_[i].count;
  }
  auto choose = [&](const depth_tiles* tiles) {
    cull_test t;
    t.back = cone;
    if (o_.scissor || tiles) t.own_rect = o_.scissor ? rect : pixel_rect{0, 0, r_.width(), r_.height()};
    t.tiles = tiles;
    std::vector<geometry::cluster> cut;
    if (const auto* m = mask_cut())
      for (auto i : *m) cut.push_back(mask_clusters_[i]);
    auto ranges = visible_clusters(mask_cut() ? std::span<const geometry::cluster>(cut) : std::span<const geometry::cluster>(mask_clusters_),
                                   cam, r_.width(), r_.height(), t);
    for (const auto& x : ranges) counts_.masks += x.count;
    return ranges;
  };
  counts_.cull_ms = ms_since(t0);
  return r_.render_agent(cam, *own_, own_ranges, masks_.get(), choose, o_.depth_cull ? o_.depth_tile : 0);
}

bool agent_scene::own_may_show(std::uint32_t cluster, const cluster_view& v, const depth_pyramid& z, const pixel_rect& region,
                               const glm::dmat4& mvp) const {
  const auto& c = own_clusters_[cluster];
  if (!may_show(c, v, z, region)) return false;
  if (own_triangles_.empty()) return true;
  // Its triangles one at a time: each one's screen rectangle (a pixel wider each way) against
  // its nearest vertex's depth (a planar triangle is nearest at a vertex).
  const double w = r_.width(), h = r_.height();
  for (std::uint32_t t = c.first; t < c.first + c.count; ++t) {
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300, nearest = 0.0;
    bool behind = false;
    for (auto i : own_triangles_[t]) {
      const glm::dvec4 q = mvp * glm::dvec4(glm::dvec3(own_vertices_[i]), 1.0);
      if (!(q.w > 1e-9)) {
        behind = true;
        break;
      }
      const double x = (q.x / q.w + 1.0) * 0.5 * w, y = (1.0 - q.y / q.w) * 0.5 * h;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
      nearest = std::max(nearest, q.z / q.w);
    }
    if (behind || nearest >= 1.0) return true; // reaches the near plane
    const pixel_rect r{std::max(static_cast<int>(std::floor(x0)) - 1, region.x0), std::max(static_cast<int>(std::floor(y0)) - 1, region.y0),
                       std::min(static_cast<int>(std::ceil(x1)) + 1, region.x1), std::min(static_cast<int>(std::ceil(y1)) + 1, region.y1)};
    if (z.may_show(r, static_cast<float>(nearest * (1.0 + 1e-6) + 1e-6))) return true;
  }
  return false;
}

// The seen flags are only a guess of what the first pass should hold: whatever they say, every
// candidate is either drawn or found hidden behind the first pass's depth, so the image is the
// one-pass image. A cluster of the first pass is seen next frame if it may show against the
// depth it helped make (that includes its own pixels); a hidden one drops out.
rgba_image agent_scene::render_occluded(const camera& cam, const pixel_rect& rect, std::chrono::steady_clock::time_point t0) {
  const int w = r_.width(), h = r_.height();
  const pixel_rect region = o_.scissor ? rect : pixel_rect{0, 0, w, h};
  const cluster_view v(cam, w, h);
  const glm::dmat4 mvp = glm::dmat4(cam.projection) * glm::dmat4(cam.view);
  const bool cone = o_.cull_back && o_.front_ccw;
  counts_ = {};
  const auto* cut = choose_cut(cam);
  const two_pass own = split_seen(own_clusters_, candidates(own_clusters_, v, cone, std::nullopt, &counts_, cut), own_seen_);
  const two_pass masks = split_seen(mask_clusters_, candidates(mask_clusters_, v, cone, region, nullptr, mask_cut()), mask_seen_);
  for (const auto& x : own.first) counts_.own_first += x.count;
  counts_.own = counts_.own_first;
  for (const auto& x : masks.first) counts_.masks += x.count;
  auto second = [&](const depth_pyramid& z) {
    const auto own_shows = [&](std::uint32_t i) { return own_may_show(i, v, z, region, mvp); };
    const auto mask_shows = [&](std::uint32_t i) { return may_show(mask_clusters_[i], v, z, region); };
    return gl_renderer::second_pass{
        second_pass_of(own_clusters_, own, own_seen_, own_shows, &counts_.culled_occlusion, &counts_.own),
        second_pass_of(mask_clusters_, masks, mask_seen_, mask_shows, nullptr, &counts_.masks)};
  };
  counts_.cull_ms = ms_since(t0);
  rgba_image img = r_.render_agent_two_pass(cam, *own_, own.first, masks_.get(), masks.first, second);
  counts_.pyramid_ms = r_.last_timing().pyramid;
  if (counts_.own > 2 * counts_.own_first) { // the first frame, or a jump: see settle_seen
    const auto z = r_.read_pyramid(o_.scissor);
    settle_seen(own_seen_, [&](std::uint32_t i) { return own_may_show(i, v, z, region, mvp); });
    settle_seen(mask_seen_, [&](std::uint32_t i) { return may_show(mask_clusters_[i], v, z, region); });
    counts_.pyramid_ms += r_.last_timing().pyramid;
  }
  return img;
}

std::size_t agent_scene::own_triangles_showing() {
  std::vector<gl_renderer::triangle_range> all;
  if (lod_.groups.empty())
    for (const auto& c : own_clusters_) all.push_back({c.first, c.count});
  else // the cut last drawn
    for (auto i : active_) all.push_back({own_clusters_[i].first, own_clusters_[i].count});
  const auto shows = r_.ranges_showing(*own_, all);
  std::size_t n = 0;
  for (std::size_t i = 0; i < all.size(); ++i) n += shows[i] ? all[i].count : 0;
  return n;
}

rgba_image agent_scene::render_with_depth(const camera& cam, depth_image& depth) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o_.cull_clusters && o_.occlusion) { // the own clusters only: a sort-last node holds nothing else
    const int w = r_.width(), h = r_.height();
    const pixel_rect region{0, 0, w, h};
    const cluster_view v(cam, w, h);
    const glm::dmat4 mvp = glm::dmat4(cam.projection) * glm::dmat4(cam.view);
    counts_ = {};
    const auto* cut = choose_cut(cam);
    const two_pass own =
        split_seen(own_clusters_, candidates(own_clusters_, v, o_.cull_back && o_.front_ccw, std::nullopt, &counts_, cut), own_seen_);
    for (const auto& x : own.first) counts_.own_first += x.count;
    counts_.own = counts_.own_first;
    auto second = [&](const depth_pyramid& z) {
      const auto shows = [&](std::uint32_t i) { return own_may_show(i, v, z, region, mvp); };
      return gl_renderer::second_pass{second_pass_of(own_clusters_, own, own_seen_, shows, &counts_.culled_occlusion, &counts_.own),
                                      {}};
    };
    counts_.cull_ms = ms_since(t0);
    rgba_image img = r_.render_with_depth_two_pass(cam, *own_, own.first, second, depth);
    counts_.pyramid_ms = r_.last_timing().pyramid;
    if (counts_.own > 2 * counts_.own_first) { // the first frame, or a jump: see settle_seen
      const auto z = r_.read_pyramid(false);
      settle_seen(own_seen_, [&](std::uint32_t i) { return own_may_show(i, v, z, region, mvp); });
      counts_.pyramid_ms += r_.last_timing().pyramid;
    }
    return img;
  }
  cull_test t;
  t.back = o_.cull_back && o_.front_ccw;
  counts_ = {};
  std::vector<gl_renderer::triangle_range> ranges;
  if (const auto* cut = o_.cull_clusters ? choose_cut(cam) : nullptr) {
    for (auto i : candidates(own_clusters_, cluster_view(cam, r_.width(), r_.height()), t.back, std::nullopt, &counts_, cut))
      ranges.push_back({own_clusters_[i].first, own_clusters_[i].count});
  } else {
    ranges = o_.cull_clusters ? visible_clusters(own_clusters_, cam, r_.width(), r_.height(), t)
                              : std::vector<gl_renderer::triangle_range>{{0, own_tris_}};
    counts_.clusters = own_clusters_.size();
    counts_.own_cut = own_full_;
  }
  for (const auto& x : ranges) counts_.own += x.count;
  counts_.cull_ms = ms_since(t0);
  return r_.render_with_depth(cam, *own_, ranges, depth);
}

} // namespace ecove::render
