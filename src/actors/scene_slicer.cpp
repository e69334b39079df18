#include "actors/scene_slicer.hpp"

#include <algorithm>
#include <chrono>
#include <random>
#include <stdexcept>
#include <thread>
#include <utility>

#include "actors/frame_assembler.hpp"
#include "geometry/local_numbering.hpp"
#include "geometry/choose_owner_sets.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/mesh_source.hpp"
#include "geometry/release_memory.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/slice_owners.hpp"
#include "render/footprint.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::actors {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

} // namespace

scene load_scene(const cluster_config& config, const std::function<void(std::string_view, double)>& progress) {
  scene s;
  s.name = config.mesh;
  auto t0 = std::chrono::steady_clock::now();
  geometry::mesh_load_report report;
  std::function<void(double)> reading;
  if (progress) reading = [&](double f) { progress("load", f); };
  s.mesh = geometry::load_mesh_source(config.resolved_mesh(), &report, reading);
  s.load_ms = ms_since(t0);
  if (progress) progress("load", 1.0);
  s.load_warnings = std::move(report.warnings);
  if (std::string w = geometry::precision_warning(s.mesh); !w.empty()) s.load_warnings.push_back(std::move(w));
  t0 = std::chrono::steady_clock::now();
  geometry::partition_options o;
  o.schema = geometry::gaea_schema::parse(config.schema);
  o.weeding = geometry::weeding_options{};
  o.threads = 0; // every core: the same partition, sooner
  if (progress) o.progress = [&](std::string_view stage, double f) { progress(std::string("partition: ") + std::string(stage), f); };
  const auto p = geometry::partition_mesh(s.mesh, o);
  // Complement masks are built per owner set when the sets are planned (make_scene_part);
  // only flattened masks come from the fragments.
  geometry::mask_set masks;
  masks.masks.resize(p.fragments.count());
  geometry::mask_options mo;
  mo.tolerance = config.mask_tolerance;
  if (config.masks == mask_mode::flattened) masks = geometry::flatten_fragments(s.mesh, p.fragments, mo);
  s.data = geometry::make_partition_data(s.mesh, o.schema, o.rule, o.connectivity, p.fragments, p.codes.codes, masks);
  s.partition_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  if (progress) progress("normals and closure", 0.0);
  geometry::release_free_memory(); // the partition's transients, before two more passes
  s.bounds = render::bounds_of(s.mesh);
  // One after the other: each holds about 36 bytes a vertex or 12 a face beside the mesh. At
  // dragon x64 the two at once peaked at 3.3 x the mesh, and were no faster on two cores (3.0 s
  // against 2.7 s one after the other: both are bound by memory).
  s.closure = geometry::measure_closure(s.mesh);
  geometry::release_free_memory();
  s.normals = render::smooth_vertex_normals(s.mesh);
  s.normals_ms = ms_since(t0);
  if (progress) progress("normals and closure", 1.0);
  geometry::release_free_memory(); // the reader's and the partition's transients
  return s;
}

cull_choice choose_cull(cull_mode cull, const geometry::mesh_closure& c) {
  cull_choice out;
  // The volume's sign says the winding only for a closed mesh (for an open one it depends on the
  // point it is taken about): open meshes are taken as wound counter-clockwise, OpenGL's default.
  out.front_ccw = !c.closed() || c.signed_volume >= 0.0;
  const std::string open = std::to_string(c.unpaired_edges) + " unpaired edges, " + std::to_string(c.boundary_edges) + " on a boundary";
  if (cull == cull_mode::back) {
    out.back = true;
    if (!c.closed())
      out.note = "warning: render.cull = back on an open mesh (" + open +
                 "): back faces seen through its holes will be missing, in the reference too";
  } else if (cull == cull_mode::automatic) {
    out.back = c.closed();
    out.note = c.closed() ? std::string("back faces culled (the mesh is closed)")
                          : "back faces drawn (the mesh is open: " + open + ")";
  }
  return out;
}

namespace {

/// A complement mask as sent: one surface, offsets {0, total}; `report` gets the rest of `m`.
mask_block block_of(geometry::complement_mask m, geometry::complement_mask* report) {
  mask_block b;
  b.positions.reserve(m.vertices.size() * 3);
  for (const auto& v : m.vertices) b.positions.insert(b.positions.end(), {v.x, v.y, v.z});
  b.triangles.reserve(m.triangles.size() * 3);
  for (const auto& t : m.triangles) b.triangles.insert(b.triangles.end(), t.begin(), t.end());
  b.offsets = {0, static_cast<std::uint32_t>(m.triangles.size())};
  if (report) {
    m.vertices.clear();
    m.triangles.clear();
    *report = std::move(m);
  }
  return b;
}

} // namespace

double mask_error_fraction(const render::bounding_sphere& bounds, double extent, const cluster_config& config) {
  // A pixel at view depth z spans 2 z tan(fov / 2) / height; the sphere's nearest point is
  // home distance - 1 radii away (0.05 from inside it: a zoomed-in live view magnifies).
  const double nearest = std::max(config.view_distance() - 1.0, 0.05) * bounds.radius;
  const double pixel = 2.0 * nearest * std::tan(config.fov * std::acos(-1.0) / 360.0) / double(config.height);
  return extent > 0.0 ? std::min(config.mask_error * pixel / extent, 1.0) : 0.0;
}

mask_simplification mask_simplification_of(const scene& s, const cluster_config& config, std::uint32_t peers) {
  if (s.mesh.faces.size() <= config.mask_exact_faces) return mask_simplification_of(s, config, peers, geometry::proxy_frame{});
  return mask_simplification_of(s, config, peers, geometry::frame_of(s.mesh));
}

mask_simplification mask_simplification_of(const scene& s, const cluster_config& config, std::uint32_t peers,
                                           const geometry::proxy_frame& frame) {
  mask_simplification m;
  m.options.budget = config.mask_budget;
  m.options.with = config.mask_simplifier;
  m.options.error = 0.0;
  geometry::check_complement_options(m.options); // the budget, named
  if (s.mesh.faces.size() <= config.mask_exact_faces) return m; // error 0, fraction 1: kept exact
  m.options.error = mask_error_fraction(s.bounds, frame.extent, config);
  m.fraction = geometry::proxy_fraction(config.mask_budget, peers);
  return m;
}

mask_block complement_block(const scene& s, const cluster_config& config, const std::vector<std::uint32_t>& faces,
                            geometry::complement_mask* report) {
  std::vector<std::uint8_t> owned(s.mesh.faces.size(), 0);
  for (auto f : faces) owned[f] = 1;
  geometry::complement_options o = mask_simplification_of(s, config, 2).options;
  if (s.mesh.faces.size() <= config.mask_exact_faces) o.budget = 1e6; // nothing to simplify: kept as it is
  return block_of(geometry::build_complement_mask(s.mesh, owned, o), report);
}

mask_block complement_block(const scene& s, std::span<const geometry::set_proxy* const> others,
                            geometry::complement_mask* report) {
  return block_of(geometry::complement_from_proxies(s.mesh, others), report);
}

bool uses_proxies(const cluster_config& config) {
  return config.mode == render_mode::jigsaw && config.masks == mask_mode::complement &&
         config.mask_simplifier == geometry::mask_simplifier::meshopt;
}

std::vector<geometry::set_proxy> build_proxies(const scene& s, const cluster_config& config, const owner_plan& plan,
                                               const std::function<void(double)>& progress) {
  if (!uses_proxies(config)) return {};
  const geometry::proxy_frame frame = geometry::frame_of(s.mesh); // once, for the bound and the proxies
  const auto m = mask_simplification_of(s, config, static_cast<std::uint32_t>(plan.faces_of.size()), frame);
  const std::vector<std::span<const std::uint32_t>> sets(plan.faces_of.begin(), plan.faces_of.end());
  return geometry::build_set_proxies(s.mesh, frame, sets, m.fraction, m.options, 0, progress);
}

std::vector<const geometry::set_proxy*> refs_of(const std::vector<geometry::set_proxy>& proxies) {
  std::vector<const geometry::set_proxy*> out;
  for (const auto& p : proxies) out.push_back(&p);
  return out;
}

namespace {

/// CAMP's inputs (thesis 3.2) on the first view: polygon counts as the render-time estimate and
/// bounding-box footprints. 0.4 us a polygon is what one llvmpipe thread measured at 1024x768
/// (bunny: 17.4 k faces in 6.7 ms; the dragon's smaller faces 0.2 us): its ratio to a footprint
/// cell's send time decides how far Algorithm 3.2 evens out render time. (0.1 us, the earlier
/// guess, left the largest bunny set at 1.2x the mean polygons.) A cell's send time C_T is a
/// quarter of its pixels' 3 bytes at 1 Gbit/s: the sub-images cross the compositor's link in
/// sum, which eq. 3.1's second term counts, and a node's own send overlaps the others' renders
/// (overlap token). At full weight Algorithm 3.2 traded polygons for footprint: the largest set
/// held 1.20x (bunny, P = 4) and 1.31x (P = 8) the mean polygons; at a quarter 1.03x and 1.15x.
std::vector<geometry::camp_fragment> camp_inputs(const scene& s, const cluster_config& config, geometry::camp_options& co,
                                                 std::uint32_t peers) {
  const render::camera first = render::orbit_camera(s.bounds, config.yaw, config.pitch, double(config.width) / config.height,
                                                    config.view_distance(), config.lens());
  const render::footprint_grid grid{10, 8};
  std::vector<geometry::camp_fragment> cf;
  for (const auto& f : s.data.fragments) {
    geometry::camp_fragment c;
    c.centroid = f.centroid - s.bounds.center; // CAMP sums centroids: relative ones stay exact far from the origin
    c.render_ms = 4e-4 * double(f.faces.size());
    c.cells = render::footprint_cells(f.bbox_min, f.bbox_max, first, s.bounds, grid);
    cf.push_back(std::move(c));
  }
  co.nodes = peers;
  co.grid_cells = 80;
  co.cell_ms = 0.25 * double(config.width) / 10 * double(config.height) / 8 * 3.0 / 125e3; // see above
  return cf;
}

/// The plan of a fragment -> peer assignment.
owner_plan plan_of(const scene& s, const std::vector<std::uint32_t>& owner, std::uint32_t peers) {
  owner_plan plan;
  plan.faces_of.resize(peers);
  plan.fragments_of.resize(peers);
  const auto& frags = s.data.fragments;
  // Faces in ascending order by one pass over a face -> peer table (no sort of n faces).
  std::vector<std::uint32_t> peer_of(s.mesh.faces.size(), peers);
  std::vector<std::size_t> count(peers, 0);
  for (std::uint32_t k = 0; k < frags.size(); ++k) {
    plan.fragments_of[owner[k]].push_back(k);
    for (auto f : frags[k].faces) peer_of[f] = owner[k];
    count[owner[k]] += frags[k].faces.size();
  }
  for (std::uint32_t p = 0; p < peers; ++p) plan.faces_of[p].reserve(count[p]);
  for (std::uint32_t f = 0; f < peer_of.size(); ++f)
    if (peer_of[f] < peers) plan.faces_of[peer_of[f]].push_back(f);
  for (std::uint32_t p = 0; p < peers; ++p) plan.digests.push_back(owner_set_digest(plan.fragments_of[p]));
  return plan;
}

} // namespace

owner_plan plan_owners(const scene& s, const cluster_config& config, std::uint32_t peers) {
  if (config.mode == render_mode::classic) {
    // The thesis's sort-last baseline: polygons dealt at random (fixed seed), or in index slices.
    owner_plan plan;
    plan.faces_of.resize(peers);
    std::mt19937 rng(1);
    const std::size_t n = s.mesh.faces.size();
    for (std::uint32_t f = 0; f < n; ++f)
      plan.faces_of[config.split == split_mode::random ? rng() % peers : static_cast<std::size_t>(std::uint64_t{f} * peers / n)]
          .push_back(f);
    for (const auto& faces : plan.faces_of) plan.digests.push_back(owner_set_digest(faces));
    return plan;
  }
  const auto& frags = s.data.fragments;
  if (config.owners == owner_mode::camp) {
    geometry::camp_options co;
    const auto cf = camp_inputs(s, config, co, peers);
    return plan_of(s, geometry::choose_owner_sets(cf, co).set_of, peers);
  }
  std::vector<glm::dvec3> centroids;
  std::vector<std::uint32_t> sizes;
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const auto& f : frags) {
    centroids.push_back(f.centroid - s.bounds.center);
    sizes.push_back(static_cast<std::uint32_t>(f.faces.size()));
  }
  for (const auto& v : s.mesh.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const glm::dvec3 e = hi - lo;
  return plan_of(s, geometry::slice_owners(centroids, sizes, peers, e.x >= e.y && e.x >= e.z ? 0 : e.y >= e.z ? 1 : 2), peers);
}

owner_plan replan_owners(const scene& s, const cluster_config& config, const owner_plan& before, std::uint32_t peers) {
  const auto had = static_cast<std::uint32_t>(before.fragments_of.size());
  if (config.mode != render_mode::jigsaw || config.owners != owner_mode::camp || had == 0 || (peers != had && peers != had + 1))
    return plan_owners(s, config, peers);
  std::vector<std::uint32_t> set_of(s.data.fragments.size(), had);
  for (std::uint32_t p = 0; p < had; ++p)
    for (auto k : before.fragments_of[p]) set_of[k] = p;
  for (auto o : set_of)
    if (o == had) return plan_owners(s, config, peers); // `before` does not cover the scene
  geometry::camp_options co;
  const auto cf = camp_inputs(s, config, co, had);
  if (peers == had) return plan_of(s, geometry::rebalance_owner_sets(cf, std::move(set_of), co).set_of, peers);
  geometry::owner_sets old;
  old.set_of = std::move(set_of);
  return plan_of(s, geometry::owner_sets_after_join(cf, old, co).set_of, peers);
}

std::size_t fragments_moved(const owner_plan& before, const owner_plan& after) {
  std::vector<std::uint32_t> owner_before;
  for (std::uint32_t p = 0; p < before.fragments_of.size(); ++p)
    for (auto k : before.fragments_of[p]) {
      if (owner_before.size() <= k) owner_before.resize(k + 1, UINT32_MAX);
      owner_before[k] = p;
    }
  std::size_t moved = 0;
  for (std::uint32_t p = 0; p < after.fragments_of.size(); ++p)
    for (auto k : after.fragments_of[p]) moved += k >= owner_before.size() || owner_before[k] != p;
  return moved;
}

face_block make_face_block(const scene& s, const std::vector<std::uint32_t>& faces, bool with_normals) {
  face_block b;
  b.face_ids = faces;
  if (!std::is_sorted(b.face_ids.begin(), b.face_ids.end())) std::sort(b.face_ids.begin(), b.face_ids.end()); // plans' are
  geometry::local_numbering local(s.mesh.vertices.size());
  b.triangles.reserve(faces.size() * 3);
  // At most this many vertices: reserved once instead of doubled into (pages never written are
  // never resident, so the unused rest costs address space only).
  const std::size_t most = std::min(faces.size() * 3, s.mesh.vertices.size());
  b.positions.reserve(most * 3);
  if (with_normals) b.normals.reserve(most * 3);
  const bool with_colours = with_normals && !s.mesh.colors.empty() && s.mesh.colors.size() == s.mesh.vertices.size(); // drawn blocks only
  if (with_colours) b.colors.reserve(most);
  for (std::uint32_t f : b.face_ids)
    for (std::uint32_t v : s.mesh.faces[f]) {
      const auto [l, fresh] = local.add(v);
      if (fresh) {
        const auto& p = s.mesh.vertices[v];
        b.positions.insert(b.positions.end(), {p.x, p.y, p.z});
        if (with_normals) b.normals.insert(b.normals.end(), {s.normals[v].x, s.normals[v].y, s.normals[v].z});
        if (with_colours) {
          const auto& c = s.mesh.colors[v];
          b.colors.push_back(std::uint32_t{c[0]} << 16 | std::uint32_t{c[1]} << 8 | c[2]);
        }
      }
      b.triangles.push_back(l);
    }
  return b;
}

std::string complement_note(const geometry::complement_mask& m, std::uint32_t peer, const cluster_config& config) {
  if (m.simplified || m.source_triangles == 0) return {};
  return "masks of peer " + std::to_string(peer) + " stay exact: its complement (" + std::to_string(m.source_triangles) +
         " triangles) is within scene.mask_budget already, or the mesh has at most " + std::to_string(config.mask_exact_faces) +
         " faces (scene.mask_exact_faces), too few for simplifying to save anything";
}

scene_part make_scene_part(const scene& s, const cluster_config& config, const owner_plan& plan, std::uint32_t peer,
                           std::span<const geometry::set_proxy* const> proxies, std::string* note) {
  scene_part part;
  const auto peers = static_cast<std::uint32_t>(plan.faces_of.size());
  part.peer = peer;
  part.agents = peers;
  part.version = 1;
  part.digest = plan.digests[peer];
  auto& st = part.settings;
  st.mode = config.mode;
  st.masks = config.masks;
  st.token = config.token;
  st.tokens = config.tokens;
  st.width = config.width;
  st.height = config.height;
  st.pitch = config.pitch;
  st.fov = config.fov;
  st.up = config.up;
  st.scissor = config.scissor;
  const cull_choice cull = choose_cull(config.cull, s.closure);
  st.cull_back = cull.back;
  st.front_ccw = cull.front_ccw;
  st.depth_cull = config.depth_cull;
  st.occlusion = config.occlusion;
  st.lod = config.lod;
  st.lod_error = config.lod_error;
  st.grid_clusters = config.clusters == geometry::cluster_builder::grid;
  st.cx = s.bounds.center.x;
  st.cy = s.bounds.center.y;
  st.cz = s.bounds.center.z;
  st.radius = s.bounds.radius;
  part.own = make_face_block(s, plan.faces_of[peer], true);
  if (!plan.fragments_of.empty()) part.own.fragments = plan.fragments_of[peer];
  if (config.mode != render_mode::jigsaw) return part;
  if (config.masks == mask_mode::exact) {
    std::vector<std::uint32_t> others;
    for (std::uint32_t q = 0; q < peers; ++q)
      if (q != peer) others.insert(others.end(), plan.faces_of[q].begin(), plan.faces_of[q].end());
    part.exact_masks = make_face_block(s, others, false);
    return part;
  }
  if (config.masks == mask_mode::complement) {
    geometry::complement_mask report;
    if (uses_proxies(config)) {
      if (proxies.size() != peers)
        throw std::logic_error("make_scene_part: " + std::to_string(proxies.size()) + " proxies for " + std::to_string(peers) +
                               " owner sets");
      std::vector<const geometry::set_proxy*> others;
      for (std::uint32_t q = 0; q < peers; ++q)
        if (q != peer) others.push_back(proxies[q]);
      part.masks = complement_block(s, others, &report);
    } else {
      part.masks = complement_block(s, config, plan.faces_of[peer], &report);
    }
    if (note) *note = complement_note(report, peer, config);
    return part;
  }
  // Flattened masks of every fragment outside the owner set, their vertices renumbered.
  geometry::local_numbering local(s.data.mask_vertices.size());
  for (std::uint32_t q = 0; q < peers; ++q) {
    if (q == peer) continue;
    for (std::uint32_t k : plan.fragments_of[q]) {
      part.masks.fragments.push_back(k);
      part.masks.offsets.push_back(static_cast<std::uint32_t>(part.masks.triangles.size() / 3));
      for (const auto& t : s.data.fragments[k].mask)
        for (std::uint32_t v : t) {
          const auto [l, fresh] = local.add(v);
          if (fresh) {
            const auto& p = s.data.mask_vertices[v];
            part.masks.positions.insert(part.masks.positions.end(), {p.x, p.y, p.z});
          }
          part.masks.triangles.push_back(l);
        }
    }
  }
  part.masks.offsets.push_back(static_cast<std::uint32_t>(part.masks.triangles.size() / 3));
  return part;
}

mask_geometry geometry_of(const mask_block& m) {
  mask_geometry g;
  g.vertices.reserve(m.positions.size() / 3);
  for (std::size_t v = 0; v * 3 < m.positions.size(); ++v)
    g.vertices.emplace_back(m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]);
  g.triangles.reserve(m.triangles.size() / 3);
  for (std::size_t t = 0; t * 3 < m.triangles.size(); ++t)
    g.triangles.push_back({m.triangles[3 * t], m.triangles[3 * t + 1], m.triangles[3 * t + 2]});
  return g;
}

part_size scene_part_size(const scene& s, const owner_plan& plan, std::uint32_t peer,
                          std::span<const geometry::set_proxy* const> proxies) {
  std::vector<std::uint8_t> seen(s.mesh.vertices.size(), 0);
  std::uint64_t vertices = 0;
  for (std::uint32_t f : plan.faces_of[peer])
    for (std::uint32_t v : s.mesh.faces[f]) vertices += std::exchange(seen[v], 1) == 0;
  part_size out;
  const std::uint64_t faces = plan.faces_of[peer].size();
  const std::uint64_t fragments = plan.fragments_of.empty() ? 0 : plan.fragments_of[peer].size();
  out.own = 4 * (fragments + faces + 3 * faces + 3 * vertices) + 8 * 3 * vertices; // ids, triangles, normals; positions
  std::fill(seen.begin(), seen.end(), 0);
  std::uint64_t mask_vertices = 0, mask_triangles = 0;
  for (std::uint32_t q = 0; q < proxies.size(); ++q) {
    if (q == peer) continue;
    mask_triangles += proxies[q]->triangles.size();
    for (const auto& t : proxies[q]->triangles)
      for (std::uint32_t v : t) mask_vertices += std::exchange(seen[v], 1) == 0;
  }
  out.masks = 8 * 3 * mask_vertices + 4 * (3 * mask_triangles + 2); // offsets {0, total}
  return out;
}

std::uint64_t block_bytes(const face_block& b) {
  return 4 * (b.fragments.size() + b.face_ids.size() + b.triangles.size() + b.normals.size() + b.colors.size()) +
         8 * b.positions.size();
}

std::uint64_t block_bytes(const mask_block& b) {
  return 8 * b.positions.size() + 4 * (b.triangles.size() + b.fragments.size() + b.offsets.size());
}

std::uint64_t whole_mesh_bytes(const scene& s) {
  return s.mesh.vertices.size() * (24 + 12) + s.mesh.faces.size() * 12;
}

} // namespace ecove::actors
