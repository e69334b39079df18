#pragma once
/// The data server's decisions, CAF-free: the scene it serves, the owner set of each peer, and
/// exactly what each peer is sent (its own faces, and the masks of everyone else's).

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <glm/vec3.hpp>

#include "actors/cluster_config.hpp"
#include "actors/messages.hpp"
#include "geometry/complement_mask.hpp"
#include "geometry/mesh_closure.hpp"
#include "geometry/partition_file.hpp"
#include "geometry/set_proxy.hpp"
#include "geometry/triangle_mesh.hpp"
#include "render/camera.hpp"

namespace ecove::actors {

/// What the data server holds: the whole mesh, its fragments and masks.
struct scene {
  std::string name;
  geometry::triangle_mesh mesh;
  geometry::partition_data data;
  render::bounding_sphere bounds;
  std::vector<glm::vec3> normals; ///< the whole mesh's smooth vertex normals (render::smooth_vertex_normals)
  geometry::mesh_closure closure;  ///< whether back faces can show (render.cull = auto)
  double load_ms = 0.0, partition_ms = 0.0;
  double normals_ms = 0.0; ///< bounds, smooth vertex normals and the closure test, after the partition
  std::vector<std::string> load_warnings; ///< the reader's, and geometry::precision_warning's
};

/// render.cull resolved for a mesh: whether every node (and the reference) culls back faces,
/// which winding faces the eye, and what to tell the user (empty: nothing to say).
struct cull_choice {
  bool back = false;
  bool front_ccw = true;
  std::string note;
};
cull_choice choose_cull(cull_mode cull, const geometry::mesh_closure& c);

/// The complement mask of `faces` (an owner set) as sent: one surface, offsets {0, total},
/// simplified as one surface with only its border to `faces` locked: (P - 1) / P of the mesh for
/// each agent. The path of mask_simplifier = openmesh, and the reference the proxies are
/// compared with. `m` gets the simplifier's report when given.
mask_block complement_block(const scene& s, const cluster_config& config, const std::vector<std::uint32_t>& faces,
                            geometry::complement_mask* m = nullptr);

/// The same mask as the union of the other sets' proxies (geometry/set_proxy.hpp).
mask_block complement_block(const scene& s, std::span<const geometry::set_proxy* const> others,
                            geometry::complement_mask* m = nullptr);

/// Loads config.scene.mesh and partitions it (weeding orphans; masks flattened at
/// mask_tolerance, or exact). `progress` gets (stage, fraction) and may be empty.
scene load_scene(const cluster_config& config, const std::function<void(std::string_view, double)>& progress = {});

/// Who renders what. Jigsaw: each peer a set of fragments (CAMP on the first view, or slices);
/// classic: each peer a set of faces (random polygons as the thesis's baseline, or contiguous).
struct owner_plan {
  std::vector<std::vector<std::uint32_t>> fragments_of; ///< jigsaw: per peer, ascending
  std::vector<std::vector<std::uint32_t>> faces_of;     ///< per peer, ascending
  std::vector<std::uint64_t> digests;                   ///< per peer
};
owner_plan plan_owners(const scene& s, const cluster_config& config, std::uint32_t peers);

/// Whether `config`'s masks are built from owner-set proxies: jigsaw, complement masks, meshopt.
bool uses_proxies(const cluster_config& config);

/// How the complement masks of this scene and run are simplified. scene.mask_error is in
/// pixels: it becomes a fraction of the mesh's extent (the simplifier's unit) at the run's height
/// and field of view, where the model's bounding sphere is closest to the eye (home distance - 1
/// radii). `fraction`: the share of its faces each owner set's proxy keeps (proxy_fraction);
/// for a mesh of at most scene.mask_exact_faces faces 1 with error 0: nothing is simplified.
struct mask_simplification {
  geometry::complement_options options;
  double fraction = 1.0;
  bool exact() const { return options.error == 0.0 && fraction >= 1.0; }
};
mask_simplification mask_simplification_of(const scene& s, const cluster_config& config, std::uint32_t peers);
/// The same in the mesh's frame already taken (geometry::frame_of, a pass over the vertices).
mask_simplification mask_simplification_of(const scene& s, const cluster_config& config, std::uint32_t peers,
                                           const geometry::proxy_frame& frame);

/// scene.mask_error's pixels as a fraction of the mesh's extent (see mask_simplification_of).
double mask_error_fraction(const render::bounding_sphere& bounds, double extent, const cluster_config& config);

/// The proxy of every set of `plan` (empty unless uses_proxies), the sets spread over the
/// machine's cores. `progress` (may be empty) hears the share done, from a worker thread.
std::vector<geometry::set_proxy> build_proxies(const scene& s, const cluster_config& config, const owner_plan& plan,
                                               const std::function<void(double)>& progress = {});
/// Pointers to each of `proxies`, as make_scene_part takes them.
std::vector<const geometry::set_proxy*> refs_of(const std::vector<geometry::set_proxy>& proxies);

/// The ring changed: CAMP's incremental re-plan from `before` (the sets of the ring that renders
/// now, by position) instead of a fresh one, so few fragments move. `peers` == before's count:
/// Algorithm 3.2's rebalance from the current assignment (after a takeover); one more: the new
/// last peer is seeded in the most loaded set and the rebalance runs (a node joined). Anything
/// else, classic mode, or slices: plan_owners.
owner_plan replan_owners(const scene& s, const cluster_config& config, const owner_plan& before, std::uint32_t peers);

/// Fragments whose peer differs between two plans (positions compared as they are).
std::size_t fragments_moved(const owner_plan& before, const owner_plan& after);

/// The faces as a self-contained block: their vertices (once each), the whole mesh's normals of
/// those vertices when with_normals, and triangles into them, in ascending face order.
face_block make_face_block(const scene& s, const std::vector<std::uint32_t>& faces, bool with_normals);

/// What peer `peer` is sent: settings, its own faces and, in jigsaw mode, everyone else's masks
/// (flattened triangles, or with exact masks every other face). Handles are left empty.
/// Complement masks come from `proxies` (one per set of `plan`) when uses_proxies,
/// else from the whole complement. `note` (when given) gets what the user should hear about
/// this part's masks, or nothing.
scene_part make_scene_part(const scene& s, const cluster_config& config, const owner_plan& plan, std::uint32_t peer,
                           std::span<const geometry::set_proxy* const> proxies, std::string* note = nullptr);

/// block_bytes of make_scene_part's own faces and of its masks, counted without building them
/// (a pass over the set's faces and the other sets' proxies): a part too large for its agent is
/// refused before it is made. Complement masks from proxies only (uses_proxies).
struct part_size {
  std::uint64_t own = 0, masks = 0;
};
part_size scene_part_size(const scene& s, const owner_plan& plan, std::uint32_t peer,
                          std::span<const geometry::set_proxy* const> proxies);

/// What to say of a complement mask that could not be simplified (empty when it was).
std::string complement_note(const geometry::complement_mask& m, std::uint32_t peer, const cluster_config& config);

/// A mask block's triangles with their own vertices, as a renderer uploads them.
struct mask_geometry {
  std::vector<glm::dvec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};
mask_geometry geometry_of(const mask_block& m);

/// Bytes a block occupies in memory (payload only).
std::uint64_t block_bytes(const face_block& b);
std::uint64_t block_bytes(const mask_block& b);
/// The whole mesh as a node would hold it: positions (f64), normals (f32), triangles (u32).
std::uint64_t whole_mesh_bytes(const scene& s);

} // namespace ecove::actors
