#include "app/extremes_check.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <stdexcept>

#include <glm/geometric.hpp>

#include "actors/scene_slicer.hpp"
#include "geometry/mesh_io.hpp"
#include "geometry/write_file_atomically.hpp"
#include "render/agent_scene.hpp"
#include "render/camera.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/encode_active_pixels.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::app {
namespace {

namespace fs = std::filesystem;
using geometry::triangle_mesh;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::string number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

/// What one file gave: its scene and plan as the data server has them, and the frames.
struct run_result {
  actors::scene scene;
  actors::owner_plan plan;
  std::vector<render::rgba_image> references, jigsaws;
  std::size_t jigsaw_vs_reference = 0; ///< worst view
  std::size_t close_view_covered = 0;
};

/// The largest face of the origin's mesh: the close view looks at it (the same face in every
/// variant, so the views correspond).
std::uint32_t largest_face(const triangle_mesh& m) {
  std::uint32_t best = 0;
  double area = -1.0;
  for (std::uint32_t f = 0; f < m.faces.size(); ++f) {
    const auto& t = m.faces[f];
    const double a = glm::length(glm::cross(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]));
    if (a > area) area = a, best = f;
  }
  return best;
}

/// Orbit views, then the close view: 1e-3 of the bounding diagonal off face `face`, along its
/// normal, looking at its centroid (positions relative to the bounds' centre, as uploaded).
std::vector<render::camera> views_of(const triangle_mesh& m, const render::bounding_sphere& b, std::uint32_t face,
                                     const extremes_options& o) {
  const double aspect = double(o.width) / o.height;
  std::vector<render::camera> out;
  const double fit = render::fit_distance(render::orbit_lens{}.fov_degrees, aspect); // the default view's
  for (unsigned k = 0; k < o.orbit_views; ++k) out.push_back(render::orbit_camera(b, 360.0 * k / o.orbit_views, 20.0, aspect, fit));
  if (o.close_view) {
    const auto& t = m.faces[face];
    const glm::dvec3 a = m.vertices[t[0]] - b.center, p = m.vertices[t[1]] - b.center, q = m.vertices[t[2]] - b.center;
    const glm::dvec3 n = glm::normalize(glm::cross(p - a, q - a));
    const glm::dvec3 centroid = (a + p + q) / 3.0;
    const glm::dvec3 up = std::abs(n.y) < 0.9 ? glm::dvec3(0, 1, 0) : glm::dvec3(1, 0, 0);
    out.push_back(render::look_at_camera(b, centroid + n * (1e-3 * 2.0 * b.radius), centroid, up, 60.0, aspect));
  }
  return out;
}

run_result run_once(const fs::path& file, std::uint32_t close_face, const extremes_options& o) {
  run_result r;
  actors::cluster_config c;
  c.mesh = file.string();
  c.schema = o.schema;
  c.masks = o.masks;
  c.width = o.width;
  c.height = o.height;
  r.scene = actors::load_scene(c);
  const actors::scene& sc = r.scene;
  r.plan = actors::plan_owners(sc, c, o.agents);
  const actors::cull_choice cull = actors::choose_cull(c.cull, sc.closure);

  render::gl_renderer renderer(o.width, o.height), reference(o.width, o.height);
  for (auto* g : {&renderer, &reference}) {
    g->set_scene(sc.mesh, sc.normals, sc.bounds);
    g->set_cull(cull.back, cull.front_ccw);
  }
  std::vector<std::uint32_t> face_owner(sc.mesh.faces.size(), 0);
  for (std::uint32_t a = 0; a < r.plan.faces_of.size(); ++a)
    for (auto f : r.plan.faces_of[a]) face_owner[f] = a;
  renderer.set_owners(face_owner);
  const bool exact = o.masks == actors::mask_mode::exact;
  std::vector<glm::vec3> centred(sc.mesh.vertices.size());
  for (std::size_t v = 0; v < centred.size(); ++v) centred[v] = render::render_space_f(sc.bounds, sc.mesh.vertices[v]);
  render::agent_scene_options ao;
  ao.cull_back = cull.back;
  ao.front_ccw = cull.front_ccw;
  std::vector<std::unique_ptr<render::agent_scene>> agents(o.agents);
  const auto proxies = exact ? std::vector<geometry::set_proxy>{} : actors::build_proxies(sc, c, r.plan);
  const auto proxy_refs = actors::refs_of(proxies);
  if (!exact)
    for (unsigned a = 0; a < o.agents; ++a) {
      const auto part = actors::make_scene_part(sc, c, r.plan, a, proxy_refs);
      std::vector<std::array<std::uint32_t, 3>> own;
      for (auto f : r.plan.faces_of[a]) own.push_back(sc.mesh.faces[f]);
      const auto masks = actors::geometry_of(part.masks);
      agents[a] = std::make_unique<render::agent_scene>(renderer, centred, own, masks.vertices, masks.triangles,
                                                        sc.bounds, ao);
    }
  for (const auto& cam : views_of(sc.mesh, sc.bounds, close_face, o)) {
    std::vector<render::encoded_sub_image> parts;
    for (unsigned a = 0; a < o.agents; ++a)
      parts.push_back(render::encode_active_pixels(exact ? renderer.render_agent_exact(cam, a) : agents[a]->render(cam)));
    render::jigsaw_counts counts;
    r.jigsaws.push_back(render::composite_jigsaw(parts, &counts));
    r.references.push_back(reference.render_reference(cam));
    r.jigsaw_vs_reference =
        std::max(r.jigsaw_vs_reference, render::compare_images(r.references.back(), r.jigsaws.back()).mismatched);
  }
  if (o.close_view)
    for (std::size_t i = 0; i < r.references.back().pixels.size(); i += 4)
      r.close_view_covered += r.references.back().pixels[i + 3] == render::alpha_owned;
  return r;
}

/// Per face, the Gaea code of its fragment.
std::vector<std::uint32_t> codes_of(const actors::scene& s) {
  std::vector<std::uint32_t> code(s.mesh.faces.size(), 0);
  for (const auto& f : s.data.fragments)
    for (auto face : f.faces) code[face] = f.code;
  return code;
}

} // namespace

triangle_mesh transformed(const triangle_mesh& mesh, const glm::dvec3& offset, double scale) {
  triangle_mesh out = mesh;
  for (auto& v : out.vertices) v = scale * v + offset;
  return out;
}

void write_mesh_exact(const fs::path& file, const triangle_mesh& mesh) {
  const std::string ext = file.extension().string();
  std::string out;
  char line[96];
  if (ext == ".ply") {
    out = "ply\nformat binary_little_endian 1.0\ncomment written by ecove extremes\nelement vertex " +
          std::to_string(mesh.vertices.size()) + "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
          std::to_string(mesh.faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& v : mesh.vertices) out.append(reinterpret_cast<const char*>(&v[0]), 24); // x86: little-endian
    for (const auto& f : mesh.faces) {
      out += char(3);
      for (auto i : f) {
        const std::int32_t k = static_cast<std::int32_t>(i);
        out.append(reinterpret_cast<const char*>(&k), 4);
      }
    }
  } else if (ext == ".obj" || ext == ".off") {
    const bool obj = ext == ".obj";
    if (!obj) out = "OFF\n" + std::to_string(mesh.vertices.size()) + " " + std::to_string(mesh.faces.size()) + " 0\n";
    for (const auto& v : mesh.vertices) {
      std::snprintf(line, sizeof line, "%s%.17g %.17g %.17g\n", obj ? "v " : "", v.x, v.y, v.z);
      out += line;
    }
    for (const auto& f : mesh.faces) {
      if (obj) std::snprintf(line, sizeof line, "f %u %u %u\n", f[0] + 1, f[1] + 1, f[2] + 1);
      else std::snprintf(line, sizeof line, "3 %u %u %u\n", f[0], f[1], f[2]);
      out += line;
    }
  } else {
    throw std::invalid_argument(file.string() + ": write_mesh_exact writes .ply, .obj or .off");
  }
  geometry::write_file_atomically(file, out);
}

std::vector<extremes_row> check_extremes(const triangle_mesh& mesh, const extremes_options& o,
                                         const std::function<void(const extremes_row&)>& progress) {
  if (o.work_dir.empty() || !fs::is_directory(o.work_dir))
    throw std::invalid_argument("check_extremes: work_dir '" + o.work_dir.string() + "' is not a folder");
  struct variant {
    std::string name, ext;
    glm::dvec3 offset;
    double scale;
  };
  std::vector<variant> variants{{"origin", ".ply", glm::dvec3(0.0), 1.0}};
  for (double d : o.offsets) {
    variants.push_back({"x + " + number(d), ".ply", {d, 0.0, 0.0}, 1.0});
    variants.push_back({"xyz + " + number(d), ".obj", glm::dvec3(d), 1.0});
  }
  for (double s : o.scales) variants.push_back({"x " + number(s), ".off", glm::dvec3(0.0), s});

  const std::uint32_t close_face = largest_face(mesh);
  std::vector<extremes_row> rows;
  run_result origin;
  std::vector<std::uint32_t> origin_codes;
  for (std::size_t i = 0; i < variants.size(); ++i) {
    const variant& v = variants[i];
    const auto t0 = std::chrono::steady_clock::now();
    extremes_row row;
    row.name = v.name;
    row.file_format = v.ext.substr(1);
    row.offset = v.offset;
    row.scale = v.scale;
    const triangle_mesh moved = transformed(mesh, v.offset, v.scale);
    const fs::path file = o.work_dir / ("variant_" + std::to_string(i) + v.ext);
    write_mesh_exact(file, moved);
    run_result r = run_once(file, close_face, o);
    fs::remove(file);
    row.read_exact = r.scene.mesh.vertices == moved.vertices && r.scene.mesh.faces == moved.faces;
    row.load_ms = r.scene.load_ms;
    row.faces = r.scene.mesh.faces.size();
    row.fragments = r.scene.data.fragments.size();
    row.pixels = static_cast<std::size_t>(o.width) * o.height;
    row.jigsaw_vs_own_reference = r.jigsaw_vs_reference;
    row.close_view_covered = r.close_view_covered;
    const auto codes = codes_of(r.scene);
    if (i == 0) {
      origin = std::move(r);
      origin_codes = codes;
      row.fragments_same = row.owner_sets_same = true;
    } else {
      for (std::size_t f = 0; f < codes.size() && f < origin_codes.size(); ++f) row.codes_changed += codes[f] != origin_codes[f];
      row.codes_changed += codes.size() != origin_codes.size() ? std::max(codes.size(), origin_codes.size()) : 0;
      const auto& a = r.scene.data.fragments;
      const auto& b = origin.scene.data.fragments;
      row.fragments_same = a.size() == b.size() &&
                           std::equal(a.begin(), a.end(), b.begin(), [](const auto& x, const auto& y) { return x.faces == y.faces; });
      row.owner_sets_same = r.plan.faces_of == origin.plan.faces_of;
      for (std::size_t k = 0; k < r.references.size(); ++k) {
        const bool close = k == o.orbit_views;
        auto& ref = close ? row.close_reference_wrong : row.reference_wrong;
        auto& jig = close ? row.close_jigsaw_wrong : row.jigsaw_wrong;
        ref = std::max(ref, render::compare_images(origin.references[k], r.references[k]).mismatched);
        jig = std::max(jig, render::compare_images(origin.jigsaws[k], r.jigsaws[k]).mismatched);
      }
    }
    row.check_ms = ms_since(t0);
    if (progress) progress(row);
    rows.push_back(std::move(row));
  }
  return rows;
}

std::string extremes_table(const std::vector<extremes_row>& rows) {
  std::ostringstream s;
  char line[256];
  s << "pixels that differ from the origin's run, worst view (orbit views; close view 1e-3 of the extent off a face)\n";
  std::snprintf(line, sizeof line, "%-12s %-4s %-5s %9s %8s %-5s %-5s %13s %13s %13s %13s %13s\n", "variant", "file", "exact",
                "fragments", "codes +-", "frags", "owner", "ref wrong", "jigsaw wrong", "close ref", "close jigsaw",
                "vs own ref");
  s << line;
  for (const auto& r : rows) {
    const auto share = [&](std::size_t n) {
      char t[32];
      std::snprintf(t, sizeof t, "%zu (%.3f%%)", n, r.pixels ? 100.0 * double(n) / double(r.pixels) : 0.0);
      return std::string(t);
    };
    std::snprintf(line, sizeof line, "%-12s %-4s %-5s %9zu %8zu %-5s %-5s %13s %13s %13s %13s %13s\n", r.name.c_str(),
                  r.file_format.c_str(), r.read_exact ? "yes" : "NO", r.fragments, r.codes_changed,
                  r.fragments_same ? "same" : "DIFF", r.owner_sets_same ? "same" : "DIFF", share(r.reference_wrong).c_str(),
                  share(r.jigsaw_wrong).c_str(), share(r.close_reference_wrong).c_str(), share(r.close_jigsaw_wrong).c_str(),
                  share(r.jigsaw_vs_own_reference).c_str());
    s << line;
  }
  return s.str();
}

} // namespace ecove::app
