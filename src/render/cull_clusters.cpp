#include "render/cull_clusters.hpp"

#include <array>
#include <cmath>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

namespace ecove::render {

glm::dvec3 eye_of(const camera& cam) {
  const glm::dmat4 inv = glm::inverse(glm::dmat4(cam.view));
  return glm::dvec3(inv[3]);
}

std::vector<gl_renderer::triangle_range> visible_clusters(std::span<const geometry::cluster> clusters, const camera& cam,
                                                          int width, int height, const cull_test& test) {
  const glm::dmat4 view(cam.view), proj(cam.projection);
  const glm::dmat4 mvp = proj * view;
  const glm::dvec3 eye = eye_of(cam);
  // Frustum planes (Gribb & Hartmann), normalized: inside where dot(n, p) + d >= 0.
  std::array<glm::dvec4, 6> planes;
  for (int i = 0; i < 3; ++i) {
    const glm::dvec4 row_w(mvp[0][3], mvp[1][3], mvp[2][3], mvp[3][3]);
    const glm::dvec4 row(mvp[0][i], mvp[1][i], mvp[2][i], mvp[3][i]);
    planes[2 * i] = row_w + row;
    planes[2 * i + 1] = row_w - row;
  }
  for (auto& p : planes) p /= glm::length(glm::dvec3(p));
  const double near = cam.near_plane;
  std::vector<gl_renderer::triangle_range> out;
  for (const auto& c : clusters) {
    const glm::dvec3 centre(c.center);
    const double r = c.radius;
    if (test.frustum) {
      bool outside = false;
      for (const auto& p : planes) outside |= glm::dot(glm::dvec3(p), centre) + p.w < -r;
      if (outside) continue;
    }
    if (test.back && c.cutoff < 1.0f) {
      // meshoptimizer's perspective cone test; a tiny margin keeps edge-on triangles drawn.
      const glm::dvec3 to_apex = glm::dvec3(c.apex) - eye;
      const double len = glm::length(to_apex);
      if (len > 0.0 && glm::dot(to_apex / len, glm::dvec3(c.axis)) >= double(c.cutoff) + 1e-4) continue;
    }
    if (test.own_rect) {
      std::array<glm::vec3, 8> corners;
      for (int k = 0; k < 8; ++k)
        corners[k] = glm::vec3(centre + glm::dvec3(k & 1 ? r : -r, k & 2 ? r : -r, k & 4 ? r : -r));
      const pixel_rect s = screen_rect(corners, cam, width, height);
      const pixel_rect& o = *test.own_rect;
      const pixel_rect m{std::max(s.x0, o.x0), std::max(s.y0, o.y0), std::min(s.x1, o.x1), std::min(s.y1, o.y1)};
      if (m.empty()) continue;
      if (test.tiles && test.tiles->tile > 0) {
        const double z = -(view * glm::dvec4(centre, 1.0)).z - r; // nearest distance along the view axis
        if (z > near) {
          // Reversed depth: the cluster's nearest point has its largest depth; a margin of
          // 1e-6 relative covers rasterized float depth.
          const float nearest = static_cast<float>(window_depth(cam, z) * (1.0 + 1e-6));
          const depth_tiles& t = *test.tiles;
          bool hides = false;
          for (int ty = m.y0 / t.tile; ty <= (m.y1 - 1) / t.tile && !hides; ++ty)
            for (int tx = m.x0 / t.tile; tx <= (m.x1 - 1) / t.tile && !hides; ++tx)
              hides = t.far_depth[static_cast<std::size_t>(ty) * t.columns + tx] < nearest;
          if (!hides) continue;
        }
      }
    }
    out.push_back({c.first, c.count});
  }
  return out;
}

} // namespace ecove::render
