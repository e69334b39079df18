#pragma once
/// The partition file: one versioned binary file per partitioned mesh, carrying every fragment
/// and its mask to the renderer and the data server.
///
/// Layout (little-endian), version 1:
///   "ECOVEPF\0", u32 version, u32 0, u64 payload bytes, payload, BLAKE2b-256 of all before it.
///   payload: i32 nx ny nz, u32 code-vector rule, u32 adjacency; u64 source vertices, u64 source
///   faces, 32-byte BLAKE2b-256 of the source mesh (mesh_checksum); u64 fragments; per fragment
///   u32 code, u32 faces, u32 mask triangles, u32 mask_kind, f64 centroid[3],
///   bbox min[3], bbox max[3], area; then every fragment's face indices (u32, fragment order);
///   u64 mask vertices, f64[3] each; every fragment's mask triangles (u32[3] into the mask
///   vertices, fragment order).

#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <glm/vec3.hpp>

#include "geometry/code_book.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/group_polygons.hpp"
#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// 2: coordinates read in double (text meshes' checksums changed), classification ties.
inline constexpr std::uint32_t partition_file_version = 2;

/// Thrown for a file that is missing, truncated, corrupted, of another version, or whose
/// contents contradict themselves. what() names the file and the problem.
class partition_file_error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

using checksum = std::array<std::uint8_t, 32>;

/// BLAKE2b-256 of the mesh's vertex coordinates and face indices (the file's source check).
checksum mesh_checksum(const triangle_mesh& mesh);

struct fragment_record {
  std::uint32_t code = 0;                 ///< code-vector index in the schema's code-book
  std::vector<std::uint32_t> faces;       ///< face indices into the source mesh, ascending
  glm::dvec3 centroid{0.0};               ///< area-weighted, mesh units
  glm::dvec3 bbox_min{0.0}, bbox_max{0.0};
  double area = 0.0;                      ///< squared mesh units
  std::vector<std::array<std::uint32_t, 3>> mask; ///< into partition_data::mask_vertices
  mask_kind mask_type = mask_kind::exact;
};

struct partition_data {
  gaea_schema schema;
  code_vector_rule rule = code_vector_rule::quad_normal;
  adjacency connectivity = adjacency::edge;
  std::uint64_t source_vertices = 0, source_faces = 0;
  checksum source{};
  std::vector<fragment_record> fragments;
  std::vector<glm::dvec3> mask_vertices;
};

/// Gathers what the file holds from a partition of `mesh` (fragment codes from `codes`).
partition_data make_partition_data(const triangle_mesh& mesh, const gaea_schema& schema, code_vector_rule rule,
                                   adjacency connectivity, const fragmentation& fragments,
                                   const std::vector<std::uint32_t>& codes, const mask_set& masks);

std::string serialize_partition(const partition_data& data);

/// Parses and validates bytes of a partition file; `name` is used in messages.
partition_data parse_partition(std::string_view bytes, const std::string& name);

/// Written atomically (temporary file, then rename).
void write_partition_file(const std::filesystem::path& file, const partition_data& data);
partition_data read_partition_file(const std::filesystem::path& file);

/// Throws partition_file_error unless `data` was made from `mesh` (counts and checksum).
void check_partition_matches(const partition_data& data, const triangle_mesh& mesh, const std::string& name);

} // namespace ecove::geometry
