#include "render/agent_scene.hpp"

#include <algorithm>
#include <chrono>

#include "render/cull_clusters.hpp"

namespace ecove::render {

agent_scene::agent_scene(gl_renderer& renderer, std::span<const glm::vec3> centred, std::span<const std::array<std::uint32_t, 3>> own,
                         const std::vector<glm::dvec3>& mask_vertices, std::span<const std::array<std::uint32_t, 3>> mask_triangles,
                         const bounding_sphere& bounds, const agent_scene_options& o)
    : r_(renderer), o_(o) {
  std::vector<std::uint8_t> used(centred.size(), 0);
  for (const auto& t : own)
    for (auto v : t) used[v] = 1;
  for (std::size_t v = 0; v < centred.size(); ++v)
    if (used[v]) own_points_.push_back(centred[v]);
  auto own_c = geometry::build_clusters(centred, own, o.clusters);
  own_clusters_ = std::move(own_c.clusters);
  own_ = r_.scene_triangles(own_c.triangles);
  own_tris_ = static_cast<std::uint32_t>(own_c.triangles.size());
  if (!mask_triangles.empty()) {
    std::vector<glm::vec3> mc(mask_vertices.size());
    for (std::size_t v = 0; v < mask_vertices.size(); ++v) mc[v] = render_space_f(bounds, mask_vertices[v]);
    auto mask_c = geometry::build_clusters(mc, mask_triangles, o.clusters);
    mask_clusters_ = std::move(mask_c.clusters);
    masks_ = r_.mask_triangles(mask_vertices, mask_c.triangles);
    mask_tris_ = static_cast<std::uint32_t>(mask_c.triangles.size());
  }
}

pixel_rect agent_scene::own_rect(const camera& cam) const {
  return screen_rect(own_points_, cam, r_.width(), r_.height());
}

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
} // namespace

rgba_image agent_scene::render(const camera& cam) {
  const auto t0 = std::chrono::steady_clock::now();
  const bool cone = o_.cull_back && o_.front_ccw;
  const pixel_rect rect = own_rect(cam);
  if (!o_.cull_clusters) {
    r_.set_agent_scissor(o_.scissor ? std::optional<pixel_rect>(rect) : std::nullopt);
    const gl_renderer::triangle_range own_all{0, own_tris_}, mask_all{0, mask_tris_};
    counts_ = {own_tris_, mask_tris_, ms_since(t0)};
    auto all = [&](const depth_tiles*) { return std::vector<gl_renderer::triangle_range>{mask_all}; };
    return r_.render_agent(cam, *own_, std::span(&own_all, 1), masks_.get(), all, 0);
  }
  r_.set_agent_scissor(o_.scissor ? std::optional<pixel_rect>(rect) : std::nullopt);
  cull_test own_test;
  own_test.back = cone;
  const auto own_ranges = visible_clusters(own_clusters_, cam, r_.width(), r_.height(), own_test);
  counts_ = {};
  for (const auto& x : own_ranges) counts_.own += x.count;
  auto choose = [&](const depth_tiles* tiles) {
    cull_test t;
    t.back = cone;
    if (o_.scissor || tiles) t.own_rect = o_.scissor ? rect : pixel_rect{0, 0, r_.width(), r_.height()};
    t.tiles = tiles;
    auto ranges = visible_clusters(mask_clusters_, cam, r_.width(), r_.height(), t);
    for (const auto& x : ranges) counts_.masks += x.count;
    return ranges;
  };
  counts_.cull_ms = ms_since(t0);
  return r_.render_agent(cam, *own_, own_ranges, masks_.get(), choose, o_.depth_cull ? o_.depth_tile : 0);
}

rgba_image agent_scene::render_with_depth(const camera& cam, depth_image& depth) {
  const auto t0 = std::chrono::steady_clock::now();
  cull_test t;
  t.back = o_.cull_back && o_.front_ccw;
  const auto ranges = o_.cull_clusters ? visible_clusters(own_clusters_, cam, r_.width(), r_.height(), t)
                                       : std::vector<gl_renderer::triangle_range>{{0, own_tris_}};
  counts_ = {};
  for (const auto& x : ranges) counts_.own += x.count;
  counts_.cull_ms = ms_since(t0);
  return r_.render_with_depth(cam, *own_, ranges, depth);
}

} // namespace ecove::render
