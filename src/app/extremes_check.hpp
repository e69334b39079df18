#pragma once
/// Issue 17's check: the same model moved far from the origin or scaled to the extremes must
/// partition, plan and render like the model at the origin and unit scale. Each variant is
/// written to a file (PLY double, OBJ or OFF text), read back as a user's file would be, then
/// taken through the data server's pipeline (load_scene, plan_owners, make_scene_part) and
/// rendered by agents and the reference. Compared against the origin's run, not against itself.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "actors/modes.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::app {

struct extremes_options {
  std::vector<double> offsets{1e3, 1e6, 1e9}; ///< each on x alone and on x, y and z
  std::vector<double> scales{1e-6, 1e6};
  unsigned agents = 4;
  int width = 320, height = 240;
  unsigned orbit_views = 4;           ///< orbit cameras at yaw 360 k / n, pitch 20
  bool close_view = true;             ///< and one 1e-3 of the extent above a surface
  std::string schema = "gaea-3";
  actors::mask_mode masks = actors::mask_mode::complement; ///< jigsaw masks, as scene.masks
  std::filesystem::path work_dir;     ///< where the variants' files are written (must exist)
};

/// One variant against the origin's run. Pixel counts are the worst view's.
struct extremes_row {
  std::string name;                 ///< "origin", "x + 1e6", "xyz + 1e9", "x 1e-6"
  std::string file_format;          ///< ply (binary double), obj or off (text, 17 digits)
  glm::dvec3 offset{0.0};
  double scale = 1.0;
  bool read_exact = false;          ///< the file read back equals the written doubles, bit for bit
  std::size_t faces = 0, fragments = 0;
  std::size_t codes_changed = 0;    ///< faces whose Gaea code differs from the origin's
  bool fragments_same = false;      ///< fragment for fragment the origin's faces
  bool owner_sets_same = false;     ///< CAMP's plan: every agent the origin's faces
  std::size_t pixels = 0;           ///< per view
  std::size_t reference_wrong = 0;  ///< orbit views: reference pixels that differ from the origin's reference
  std::size_t jigsaw_wrong = 0;     ///< orbit views: composited jigsaw pixels that differ from the origin's jigsaw
  std::size_t close_reference_wrong = 0, close_jigsaw_wrong = 0; ///< the same in the close view
  std::size_t jigsaw_vs_own_reference = 0; ///< the check ecove render prints (blind to shared bugs)
  std::size_t close_view_covered = 0; ///< pixels the model covers in the close view's reference
  double load_ms = 0.0, check_ms = 0.0;
};

/// Runs the origin and every variant of `mesh` (read from `source_name` for the report).
/// Needs a current EGL context (render::egl_context). `progress` gets each finished row.
std::vector<extremes_row> check_extremes(const geometry::triangle_mesh& mesh, const extremes_options& options,
                                         const std::function<void(const extremes_row&)>& progress = {});

/// The rows as a fixed-width table, one line each.
std::string extremes_table(const std::vector<extremes_row>& rows);

/// `scale * v + offset` for every vertex, in double.
geometry::triangle_mesh transformed(const geometry::triangle_mesh& mesh, const glm::dvec3& offset, double scale);

/// Writes `mesh` as binary little-endian PLY with double x y z, or as OBJ / OFF text with 17
/// significant digits (exact round trip), chosen by the extension. Throws naming the file.
void write_mesh_exact(const std::filesystem::path& file, const geometry::triangle_mesh& mesh);

} // namespace ecove::app
