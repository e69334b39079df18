#include "render/footprint.hpp"

#include <algorithm>
#include <cmath>

#include <glm/common.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec4.hpp>

namespace ecove::render {

std::vector<std::uint16_t> footprint_cells(const glm::dvec3& lo, const glm::dvec3& hi, const camera& cam,
                                           const bounding_sphere& bounds, const footprint_grid& grid) {
  const glm::dmat4 mvp = glm::dmat4(cam.projection) * glm::dmat4(cam.view);
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  bool behind = false;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 p((c & 1 ? hi : lo).x, (c & 2 ? hi : lo).y, (c & 4 ? hi : lo).z);
    const glm::dvec4 q = mvp * glm::dvec4(render_space(bounds, p), 1.0);
    if (q.w <= 1e-3 * cam.near_plane) { // w is a view distance
      behind = true;
      break;
    }
    x0 = std::min(x0, q.x / q.w);
    x1 = std::max(x1, q.x / q.w);
    y0 = std::min(y0, q.y / q.w);
    y1 = std::max(y1, q.y / q.w);
  }
  if (behind) x0 = y0 = -1.0, x1 = y1 = 1.0;
  std::vector<std::uint16_t> cells;
  if (x1 < -1.0 || x0 > 1.0 || y1 < -1.0 || y0 > 1.0) return cells;
  // NDC [-1, 1] to cells; NDC y up, cell rows from the top.
  const auto cell = [](double ndc, int n) { return std::clamp(static_cast<int>(std::floor((ndc + 1.0) * 0.5 * n)), 0, n - 1); };
  const int cx0 = cell(x0, grid.width), cx1 = cell(x1, grid.width);
  const int ry0 = grid.height - 1 - cell(y1, grid.height), ry1 = grid.height - 1 - cell(y0, grid.height);
  for (int y = ry0; y <= ry1; ++y)
    for (int x = cx0; x <= cx1; ++x) cells.push_back(static_cast<std::uint16_t>(y * grid.width + x));
  return cells;
}

std::vector<geometry::camp_fragment> camp_fragments_for_view(const geometry::triangle_mesh& mesh,
                                                             const geometry::fragmentation& fragments, double face_ms,
                                                             const camera& cam, const bounding_sphere& bounds,
                                                             const footprint_grid& grid) {
  std::vector<geometry::camp_fragment> frags(fragments.count());
  std::vector<glm::dvec3> lo(frags.size(), glm::dvec3(1e300)), hi(frags.size(), glm::dvec3(-1e300));
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto k = fragments.fragment_of_face[f];
    for (auto v : mesh.faces[f]) {
      lo[k] = glm::min(lo[k], mesh.vertices[v]);
      hi[k] = glm::max(hi[k], mesh.vertices[v]);
      frags[k].centroid += (mesh.vertices[v] - bounds.center) / (3.0 * fragments.fragment_size[k]); // relative: see camp_fragment
    }
    frags[k].render_ms += face_ms;
  }
  for (std::size_t k = 0; k < frags.size(); ++k) frags[k].cells = footprint_cells(lo[k], hi[k], cam, bounds, grid);
  return frags;
}

} // namespace ecove::render
