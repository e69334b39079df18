#include "render/cull_clusters.hpp"

#include <array>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

namespace ecove::render {

glm::dvec3 eye_of(const camera& cam) {
  const glm::dmat4 inv = glm::inverse(glm::dmat4(cam.view));
  return glm::dvec3(inv[3]);
}

cluster_view::cluster_view(const camera& cam, int width, int height)
    : cam_(cam), width_(width), height_(height), view_(cam.view), inverse_projection_(glm::inverse(glm::dmat4(cam.projection))),
      eye_(eye_of(cam)) {
  const glm::dmat4 mvp = glm::dmat4(cam.projection) * view_;
  // Frustum planes (Gribb & Hartmann), normalized: inside where dot(n, p) + d >= 0.
  for (int i = 0; i < 3; ++i) {
    const glm::dvec4 row_w(mvp[0][3], mvp[1][3], mvp[2][3], mvp[3][3]);
    const glm::dvec4 row(mvp[0][i], mvp[1][i], mvp[2][i], mvp[3][i]);
    planes_[2 * i] = row_w + row;
    planes_[2 * i + 1] = row_w - row;
  }
  for (auto& p : planes_) p /= glm::length(glm::dvec3(p));
}

bool cluster_view::outside_frustum(const geometry::cluster& c) const {
  const glm::dvec3 centre(c.center);
  for (const auto& p : planes_)
    if (glm::dot(glm::dvec3(p), centre) + p.w < -double(c.radius)) return true;
  return false;
}

bool cluster_view::faces_away(const geometry::cluster& c) const {
  if (c.cutoff >= 1.0f) return false;
  const glm::dvec3 to_apex = glm::dvec3(c.apex) - eye_;
  const double len = glm::length(to_apex);
  return len > 0.0 && glm::dot(to_apex / len, glm::dvec3(c.axis)) >= double(c.cutoff) + 1e-4;
}

namespace {
/// The corners of the cluster's box, or of its sphere's box when it has none.
std::array<glm::dvec3, 8> corners_of(const geometry::cluster& c) {
  glm::dvec3 lo, hi;
  if (c.has_box()) {
    lo = glm::dvec3(c.lo);
    hi = glm::dvec3(c.hi);
  } else {
    lo = glm::dvec3(c.center) - double(c.radius);
    hi = glm::dvec3(c.center) + double(c.radius);
  }
  std::array<glm::dvec3, 8> out;
  for (int k = 0; k < 8; ++k) out[k] = {k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z};
  return out;
}
} // namespace

pixel_rect cluster_view::rect(const geometry::cluster& c) const {
  std::array<glm::vec3, 8> corners;
  const auto box = corners_of(c);
  for (int k = 0; k < 8; ++k) corners[k] = glm::vec3(box[k]);
  return screen_rect(corners, cam_, width_, height_);
}

std::optional<float> cluster_view::nearest_depth(const geometry::cluster& c) const {
  // The nearest distance along the view axis: of the box's corners (exact for the box, since
  // the distance is affine in position), or of the sphere.
  double z = 0.0;
  if (c.has_box()) {
    z = std::numeric_limits<double>::infinity();
    for (const auto& p : corners_of(c)) z = std::min(z, -(view_ * glm::dvec4(p, 1.0)).z);
  } else {
    z = -(view_ * glm::dvec4(glm::dvec3(c.center), 1.0)).z - c.radius;
  }
  if (z <= cam_.near_plane) return std::nullopt;
  // Reversed depth: the nearest point has the largest depth.
  return static_cast<float>(window_depth(cam_, z) * (1.0 + 1e-6));
}

std::optional<depth_bound> cluster_view::surface_bound(const geometry::cluster& c) const {
  if (!c.has_slab()) return std::nullopt;
  const glm::dvec3 n(c.slab_normal);
  const double s = glm::dot(n, eye_);
  double plane = 0.0;
  if (s > double(c.slab_hi)) plane = c.slab_hi;
  else if (s < double(c.slab_lo)) plane = c.slab_lo;
  else return std::nullopt;
  // The plane in view space (the view is rigid): dot(nv, q) = cv.
  const glm::dvec3 nv = glm::dmat3(view_) * n;
  const double cv = plane + glm::dot(nv, glm::dvec3(view_[3]));
  const double near = cam_.near_plane, far = cam_.far_plane;
  // Reversed depth is A / distance - B (window_depth); 1 / distance along the ray through a
  // pixel to the plane is affine in the pixel's position, so the depth is too.
  const auto depth_at = [&](double x, double y) {
    const glm::dvec4 h = inverse_projection_ * glm::dvec4(2.0 * x / width_ - 1.0, 1.0 - 2.0 * y / height_, 1.0, 1.0);
    const glm::dvec3 q = glm::dvec3(h) / h.w; // on the near plane, view space
    const double inv = glm::dot(nv, q) / (cv * -q.z);
    return near * far / (far - near) * inv - near / (far - near);
  };
  const double d00 = depth_at(0.0, 0.0), d10 = depth_at(width_, 0.0), d01 = depth_at(0.0, height_);
  if (!std::isfinite(d00) || !std::isfinite(d10) || !std::isfinite(d01)) return std::nullopt;
  return depth_bound{(d10 - d00) / width_, (d01 - d00) / height_, d00};
}

std::vector<gl_renderer::triangle_range> visible_clusters(std::span<const geometry::cluster> clusters, const camera& cam,
                                                          int width, int height, const cull_test& test) {
  const cluster_view v(cam, width, height);
  std::vector<gl_renderer::triangle_range> out;
  for (const auto& c : clusters) {
    if (test.frustum && v.outside_frustum(c)) continue;
    if (test.back && v.faces_away(c)) continue;
    if (test.own_rect) {
      const pixel_rect m = intersect(v.rect(c), *test.own_rect);
      if (m.empty()) continue;
      if (test.tiles && test.tiles->tile > 0) {
        if (const auto nearest = v.nearest_depth(c)) {
          const depth_tiles& t = *test.tiles;
          bool hides = false;
          for (int ty = m.y0 / t.tile; ty <= (m.y1 - 1) / t.tile && !hides; ++ty)
            for (int tx = m.x0 / t.tile; tx <= (m.x1 - 1) / t.tile && !hides; ++tx)
              hides = t.far_depth[static_cast<std::size_t>(ty) * t.columns + tx] < *nearest;
          if (!hides) continue;
        }
      }
    }
    out.push_back({c.first, c.count});
  }
  return out;
}

} // namespace ecove::render
