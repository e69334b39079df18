#pragma once
/// Reading PLY, OBJ, OFF and STL files, maybe gzipped, into a triangle_mesh, coordinates in double.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// Thrown for any input that cannot become a valid triangle_mesh. what() names the file and
/// the problem ("bunny.ply: vertex 12 has a NaN coordinate").
class mesh_error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// What read_mesh did to the file's contents on the way in.
struct mesh_load_report {
  std::string format;                   ///< "ply", "obj", "off" or "stl"
  std::size_t file_vertices = 0;        ///< vertices the reader delivered (after STL welding)
  std::size_t file_polygons = 0;        ///< polygons in the file, any valence (kept + dropped)
  std::size_t triangulated_polygons = 0;///< polygons with more than 3 corners, fan-split
  std::size_t dropped_polygons = 0;     ///< polygons with fewer than 3 distinct corners
  std::size_t unreferenced_vertices = 0;///< vertices no face uses, dropped
  std::size_t non_manifold_edges = 0;   ///< edges shared by more than two faces (all kept)
  std::size_t colour_split_vertices = 0;///< copies made so that each face keeps its own PLY colour
  std::vector<std::string> warnings;    ///< what was read leniently, each naming the file and line
};

/// Reads PLY (ascii and binary; x y z of any scalar type), OBJ, OFF or STL (ascii, told by its
/// grammar, or binary), chosen by the file's extension; gzipped too (".ply.gz": inflated in
/// memory first, at most 64 GiB). In one pass, coordinates parsed straight into double.
/// Polygons are fan-triangulated, unreferenced vertices dropped, STL vertices welded (identical
/// coordinates). A PLY's colours (red, green, blue of its vertices or faces; integers 0..255 or
/// floats 0..1) come as mesh.colors, one a vertex: face colours by repeating each vertex once
/// for each colour of its faces. Faces around non-manifold edges are kept and counted in
/// report->non_manifold_edges.
/// Throws mesh_error naming the file for: missing or unreadable file, unknown extension, a
/// malformed or truncated file, a NaN or Inf coordinate or one beyond double range, a face
/// index out of range, no faces, an extent beyond 1e30. Element numbers in messages count from
/// 0 (PLY, OFF, STL) or from 1 (OBJ, as OBJ itself does). Thread-safe.
/// `progress` (may be empty) hears the share done, in bytes: half for reading the file, half for
/// parsing it (a binary PLY reports every 65,536 records; the text readers only their start and
/// end); the clean-up after (triangulation, welding, unused vertices) counts in its last step.
triangle_mesh read_mesh(const std::filesystem::path& file, mesh_load_report* report = nullptr,
                        const std::function<void(double)>& progress = {});

/// What to tell the user about a model so far from the origin, against its size, that its
/// doubles hold its shape to worse than 1e-7 of its extent (from about 1e9 extents away):
/// codes and pixels may then differ from the same model nearer the origin (docs/numerics.md).
/// Empty when there is nothing to say.
std::string precision_warning(const triangle_mesh& mesh);

} // namespace ecove::geometry
