#include "app/render_command.hpp"

#include "actors/stop_signal.hpp"

#include <algorithm>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "actors/packed_block.hpp"
#include "actors/progress_report.hpp"
#include "app/enum_option.hpp"
#include "actors/scene_slicer.hpp"
#include "geometry/complement_mask.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/mesh_closure.hpp"
#include "geometry/mesh_source.hpp"
#include "geometry/partition_file.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/write_file_atomically.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/egl_context.hpp"
#include "render/agent_scene.hpp"
#include "render/gl_renderer.hpp"

namespace ecove::app {
namespace {

using namespace ecove::geometry;
using namespace ecove::render;
using clock_type = std::chrono::steady_clock;

double ms(clock_type::time_point a, clock_type::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

bool is_partition_file(const std::string& path) {
  return path.size() > 4 && path.substr(path.size() - 4) == ".ecp";
}

/// A new folder render-STEM-N in the current folder, N the first free from 1 (STEM: the input's
/// name without folders and extensions, anything but letters, digits, '-' and '_' as '-').
std::string fresh_output_folder(const std::string& input) {
  namespace fs = std::filesystem;
  std::string stem = fs::path(input).filename().string();
  stem = stem.substr(0, stem.find('.'));
  for (char& c : stem)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '-';
  if (stem.empty()) stem = "mesh";
  for (unsigned n = 1; n < 100000; ++n) {
    const std::string name = "render-" + stem + "-" + std::to_string(n);
    std::error_code ec;
    if (fs::create_directory(name, ec)) return name;
    if (ec) throw std::runtime_error(name + ": cannot create the output folder here: " + ec.message());
  }
  throw std::runtime_error("render-" + stem + "-N: no free name for an output folder here");
}

} // namespace

render_command::render_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("render", "Render with P agents in one process: depth-free jigsaw or classical "
                                         "sort-last; PNG frames, accuracy against the single-node reference, timings "
                                         "split as the thesis's eq. 3.3");
  cmd_->add_option("input", input_, "Mesh file, gaea-sphere:N, or a partition file (.ecp, with --mesh)")->required();
  cmd_->add_option("--mesh", mesh_, "The source mesh of a partition file");
  cmd_->add_option("--agents,-p", agents_, "Rendering agents P")->check(CLI::Range(1u, 256u))->capture_default_str();
  cmd_->add_option("--frames,-n", frames_, "Frames; frame f is seen from yaw + 360 f / N degrees")
      ->check(CLI::Range(1u, 100000u))
      ->capture_default_str();
  add_enum_option(cmd_, "--mode", mode_, "jigsaw (no depth) or classic (color + depth, z-compositing)");
  add_enum_option(cmd_, "--masks", masks_,
                  "jigsaw masks: complement (everything not owned, simplified away from the own border), flattened "
                  "(every other fragment's flattened mask) or exact (the fragments themselves)");
  cmd_->add_option("--mask-tolerance", mask_tolerance_, "flattened: tolerance (fraction of the bounding diagonal)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd_->add_option("--mask-budget", mask_budget_, "complement: mask triangles per agent, fraction of its own faces (> 0)")
      ->capture_default_str();
  cmd_->add_option("--mask-exact-faces", mask_exact_faces_, "complement: a mesh of at most this many faces keeps exact masks")
      ->capture_default_str();
  cmd_->add_option("--mask-error", mask_error_,
                   "complement: simplifier's error bound, pixels at the run's resolution from the home view (0 to 1000)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  add_enum_option(cmd_, "--mask-simplifier", simplifier_, "complement: meshopt or openmesh");
  add_enum_option(cmd_, "--cull", cull_,
                  "auto (back faces culled when the mesh is closed), back or none; the reference is drawn the same way");
  add_enum_option(cmd_, "--depth-cull", depth_cull_,
                  "on: skip mask clusters behind the agent's own surface (coarse depth test); off");
  add_enum_option(cmd_, "--occlusion", occlusion_,
                  "on: occlusion culling of clusters in two passes (last frame's first, then those a depth pyramid "
                  "of that pass says may show; no pixel changes); off");
  add_enum_option(cmd_, "--lod", lod_,
                  "level of detail for the own triangles: auto (where an agent owns more triangles than the image has "
                  "pixels and more than 2^20, masks not exact), on or off");
  cmd_->add_option("--lod-error", lod_error_, "the most a level's error may project to, in pixels (0: full detail)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  cmd_->add_flag("--visibility", visibility_,
                 "Also count each agent's own triangles in clusters with a pixel on the visible surface (one occlusion query a "
                 "cluster, after the frame): the least that culling whole clusters can draw");
  cmd_->add_option("--cluster-triangles", cluster_triangles_, "Most triangles in a culling cluster (4 to 512)")
      ->check(CLI::Range(4u, 512u))
      ->capture_default_str();
  cmd_->add_flag("--no-scissor", no_scissor_, "Agents draw the whole frame, not just their own faces' rectangle");
  cmd_->add_flag("--no-clusters", no_clusters_, "Draw every triangle (no per-view cluster culling)");
  add_enum_option(cmd_, "--index-order", index_order_,
                  "Triangle order before clustering: cache (meshoptimizer's vertex-cache order) or none");
  add_enum_option(cmd_, "--clusters", cluster_builder_,
                  "How own and mask triangles are grouped for culling: meshlets (meshoptimizer) or grid (cells and normal directions, O(n))");
  add_enum_option(cmd_, "--split", split_, "classic polygon split: random (the thesis's baseline) or slices (ParaView)");
  add_enum_option(cmd_, "--owners", owners_, "jigsaw owner sets: camp (thesis 3.2) or slices along the longest axis");
  cmd_->add_option("--schema", schema_, "Schema when partitioning a mesh here")->capture_default_str();
  cmd_->add_option("--width", width_, "Image width in pixels")->capture_default_str();
  cmd_->add_option("--height", height_, "Image height in pixels")->capture_default_str();
  camera_.add_to(*cmd_, defaults_);
  cmd_->add_option("--out,-o", out_,
                   "Output folder for frames, reference, diff images and timings.json; an earlier run's frame images in "
                   "it are removed first (default: a fresh folder render-MESH-N here)");
  cmd_->add_flag("--no-png", no_png_, "Skip writing PNGs (timing runs)");
  cmd_->add_flag("--no-reference", no_reference_,
                 "Draw no single-node reference: no reference_ or diff_ images and no accuracy figures");
}

int render_command::run() const {
  // A stop signal, from here on, ends the frame loop (before its first frame if it comes during
  // the setup): timings.json then has the frames done.
  actors::stop_signal::set_handler([](int) {});
  std::string fresh; // the folder made for this run, removed again if the run fails before writing to it
  try {
    namespace fs = std::filesystem;
    const std::string out = out_.empty() ? (fresh = fresh_output_folder(input_)) : out_;
    if (out_.empty()) {
      std::printf("ecove render: writing to %s/\n", out.c_str());
    } else {
      std::error_code ec;
      fs::create_directories(out, ec);
      if (ec || !fs::is_directory(out)) throw std::runtime_error(out + ": cannot create the output folder");
      if (const std::size_t n = remove_frame_files(out))
        std::printf("ecove render: removed %zu frame images of an earlier run from %s/\n", n, out.c_str());
    }

    // The setup's stages, shown as they run (in place on a terminal, else a line a stage that
    // takes over a second), cleared before the frames' progress.
    actors::progress_report setup("ecove render");
    const auto say = [&](const std::string& what) { // a note, on a line of its own
      setup.clear();
      std::cerr << "ecove render: " << what << "\n";
    };
    // Data server: the scene, its fragments and masks.
    actors::scene sc; // what the data server holds: the scene is built in place
    triangle_mesh& mesh = sc.mesh;
    partition_data& data = sc.data;
    if (is_partition_file(input_)) {
      if (mesh_.empty()) throw std::invalid_argument(input_ + ": a partition file needs --mesh (its source mesh)");
      data = read_partition_file(input_);
      mesh = load_mesh_source(mesh_);
      check_partition_matches(data, mesh, input_);
    } else {
      mesh_load_report report;
      mesh = load_mesh_source(input_, &report, [&](double f) { setup("load", f); });
      for (const auto& w : report.warnings) say(w);
      if (const std::string w = precision_warning(mesh); !w.empty()) say(w);
      partition_options o;
      o.schema = gaea_schema::parse(schema_);
      o.weeding = weeding_options{};
      o.threads = 0;
      o.progress = [&](std::string_view stage, double f) { setup("partition: " + std::string(stage), f); };
      const auto p = partition_mesh(mesh, o);
      mask_options mo;
      mo.tolerance = mask_tolerance_;
      mask_set masks; // only flattened masks come from the fragments
      masks.masks.resize(p.fragments.count());
      if (masks_ == actors::mask_mode::flattened && mode_ != actors::render_mode::classic) masks = flatten_fragments(mesh, p.fragments, mo);
      data = make_partition_data(mesh, o.schema, o.rule, o.connectivity, p.fragments, p.codes.codes, masks);
    }
    const bool classic = mode_ == actors::render_mode::classic;
    const bounding_sphere bounds = bounds_of(mesh);
    // Owner sets, masks and culling as the cluster's data server plans them: jigsaw, CAMP
    // (thesis 3.2) on the first view or slices along the longest axis; classic, random polygons
    // or index slices. Each agent's share is the scene part an agent node would be sent.
    sc.bounds = bounds;
    sc.normals = smooth_vertex_normals(mesh);
    sc.closure = measure_closure(mesh);
    actors::cluster_config plan_config;
    plan_config.mode = mode_;
    plan_config.split = split_;
    plan_config.owners = owners_;
    plan_config.width = width_;
    plan_config.height = height_;
    camera_.apply(plan_config); // the command line checked each value's range
    plan_config.masks = masks_;
    plan_config.mask_tolerance = mask_tolerance_;
    plan_config.mask_budget = mask_budget_;
    plan_config.mask_error = mask_error_;
    plan_config.mask_exact_faces = mask_exact_faces_;
    plan_config.mask_simplifier = simplifier_;
    plan_config.cull = cull_;
    bool exact_said = false; // then each agent's note would say it again
    if (masks_ == actors::mask_mode::complement && !classic) {
      const auto m = actors::mask_simplification_of(sc, plan_config, agents_);
      check_complement_options(m.options);
      if ((exact_said = m.exact()))
        say("masks stay exact: " + std::to_string(mesh.faces.size()) + " faces, at most scene.mask_exact_faces (" +
            std::to_string(plan_config.mask_exact_faces) + ")");
    }
    const actors::cull_choice cull = actors::choose_cull(cull_, sc.closure);
    if (!cull.note.empty()) say(cull.note);
    setup("owner sets (CAMP)", 0.0);
    const auto plan = actors::plan_owners(sc, plan_config, agents_);
    std::vector<std::uint32_t> fragment_owner(data.fragments.size(), 0);
    for (std::uint32_t a = 0; a < plan.fragments_of.size(); ++a)
      for (auto k : plan.fragments_of[a]) fragment_owner[k] = a;

    egl_context context;
    gl_renderer renderer(width_, height_);
    renderer.set_scene(mesh, sc.normals, bounds);
    renderer.set_cull(cull.back, cull.front_ccw);
    // The single-node reference has a renderer of its own, as the compositor's node has.
    std::optional<gl_renderer> reference_renderer;
    if (!no_reference_) {
      reference_renderer.emplace(width_, height_);
      reference_renderer->set_scene(mesh, sc.normals, bounds);
      reference_renderer->set_cull(cull.back, cull.front_ccw);
    }
    // With back faces culled, also what the user loses against the mesh drawn whole.
    std::unique_ptr<gl_renderer> whole_renderer;
    if (cull.back && !no_reference_) {
      whole_renderer = std::make_unique<gl_renderer>(width_, height_);
      whole_renderer->set_scene(mesh, sc.normals, bounds);
    }
    std::vector<std::uint32_t> face_owner(mesh.faces.size(), 0);
    if (classic) {
      for (std::uint32_t a = 0; a < plan.faces_of.size(); ++a)
        for (auto f : plan.faces_of[a]) face_owner[f] = a;
    } else {
      for (std::size_t k = 0; k < data.fragments.size(); ++k)
        for (std::uint32_t f : data.fragments[k].faces) face_owner[f] = fragment_owner[k];
    }
    renderer.set_owners(face_owner);
    const bool exact = !classic && masks_ == actors::mask_mode::exact;
    std::vector<glm::vec3> centred(mesh.vertices.size());
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) centred[v] = render_space_f(bounds, mesh.vertices[v]);
    agent_scene_options view_options;
    view_options.cull_back = cull.back;
    view_options.front_ccw = cull.front_ccw;
    view_options.scissor = !no_scissor_;
    view_options.depth_cull = depth_cull_ == on_off::on;
    view_options.occlusion = occlusion_ == on_off::on;
    view_options.clusters.optimize_vertex_cache = index_order_ == index_order::cache;
    view_options.clusters.builder = cluster_builder_;
    view_options.clusters.max_triangles = cluster_triangles_;
    std::vector<std::unique_ptr<agent_scene>> views(agents_);
    std::size_t mask_triangles_max = 0;
    std::vector<double> holds(agents_, 0.0); // own + buddy + masks, share of the whole mesh's bytes
    nlohmann::json nodes = nlohmann::json::array();
    const double whole = double(actors::whole_mesh_bytes(sc));
    std::vector<actors::scene_part> parts(agents_);
    std::vector<double> part_ms(agents_); // the data server's work per agent: its share and its masks
    // Complement masks: every owner set's proxy once, on the machine's cores; each agent's
    // share of that time is counted in its part.
    const auto q0 = clock_type::now();
    const auto proxies = actors::build_proxies(sc, plan_config, plan, [&](double f) { setup("mask proxies", f); });
    const auto proxy_refs = actors::refs_of(proxies);
    const double proxies_ms = ms(q0, clock_type::now());
    for (unsigned a = 0; a < agents_; ++a) {
      std::string note;
      const auto p0 = clock_type::now();
      parts[a] = actors::make_scene_part(sc, plan_config, plan, a, proxy_refs, &note);
      part_ms[a] = ms(p0, clock_type::now()) + proxies_ms / agents_;
      if (!note.empty() && !exact_said) say(note);
    }
    for (unsigned a = 0; a < agents_; ++a) {
      const auto& part = parts[a];
      std::vector<std::array<std::uint32_t, 3>> own;
      for (auto f : plan.faces_of[a]) own.push_back(mesh.faces[f]);
      const auto masks = actors::geometry_of(part.masks);
      const std::size_t mask_tris = exact ? mesh.faces.size() - own.size() : masks.triangles.size();
      mask_triangles_max = std::max(mask_triangles_max, mask_tris);
      agent_scene_options o = view_options;
      o.cull_clusters = !no_clusters_;
      o.lod_error = actors::effective_lod_error(lod_, lod_error_, own.size(), std::size_t(width_) * std::size_t(height_), exact);
      setup("agent scenes", double(a) / agents_);
      const auto s0 = clock_type::now();
      if (exact) { // every face it does not own, at the mesh's own positions: it rasterizes as the reference does
        std::vector<std::array<std::uint32_t, 3>> others;
        others.reserve(mesh.faces.size() - own.size());
        for (std::size_t f = 0; f < mesh.faces.size(); ++f)
          if (face_owner[f] != a) others.push_back(mesh.faces[f]);
        views[a] = std::make_unique<agent_scene>(renderer, centred, own, mesh.vertices, others, bounds, o);
      } else {
        views[a] = std::make_unique<agent_scene>(renderer, centred, own, masks.vertices, masks.triangles, bounds, o);
      }
      const double scene_ms = ms(s0, clock_type::now()); // clusters (and the level of detail) built, uploaded
      const double own_b = double(actors::block_bytes(part.own));
      // The buddy set is held packed, as an agent holds it until it takes it over.
      const double buddy_b = agents_ > 1 ? double(actors::block_bytes(actors::pack_block(parts[(a + 1) % agents_].own))) : 0.0;
      const double mask_b = double(actors::block_bytes(part.masks) + actors::block_bytes(part.exact_masks));
      holds[a] = (own_b + buddy_b + mask_b) / whole;
      nodes.push_back({{"agent", a}, {"own_faces", own.size()}, {"mask_triangles", mask_tris},
                       {"mask_to_own", own.empty() ? 0.0 : double(mask_tris) / double(own.size())},
                       {"own_bytes", own_b}, {"buddy_bytes", buddy_b}, {"mask_bytes", mask_b},
                       {"share_of_whole_mesh", holds[a]}, {"scene_part_ms", part_ms[a]},
                       {"own_clusters", views[a] ? views[a]->own_clusters() : 0},
                       {"mask_clusters", views[a] ? views[a]->mask_clusters() : 0}, {"agent_scene_ms", scene_ms},
                       {"lod_error", o.lod_error}, {"lod_groups", views[a] ? views[a]->lod_groups() : 0},
                       {"lod_levels", views[a] ? views[a]->lod_levels() : 0}});
    }

    setup.clear();
    nlohmann::json frames = nlohmann::json::array();
    const double aspect = double(width_) / double(height_);
    std::vector<double> rt_max_all, clt_all, cmp_all;
    for (unsigned f = 0; f < frames_ && !actors::stop_signal::received(); ++f) {
      // DS: the data server dispatches the frame's viewpoint (an 8-byte yaw angle).
      const auto t0 = clock_type::now();
      const double yaw = plan_config.yaw + 360.0 * f / frames_;
      const camera cam = orbit_camera(bounds, yaw, plan_config.pitch, aspect, plan_config.view_distance(), plan_config.lens());
      const double ds = ms(t0, clock_type::now());
      // RT (render + readback) and CLT (encode the active pixels: what would cross the network).
      std::vector<encoded_sub_image> parts;
      double rt_max = 0.0, rt_sum = 0.0, readback_max = 0.0, encode = 0.0;
      std::size_t bytes = 0;
      std::size_t drawn_max = 0;
      double encode_max = 0.0;
      nlohmann::json per_agent = nlohmann::json::array();
      for (unsigned a = 0; a < agents_; ++a) {
        rgba_image color;
        depth_image depth;
        if (classic) {
          color = views[a]->render_with_depth(cam, depth);
        } else {
          color = views[a]->render(cam);
        }
        render_timing t = renderer.last_timing();
        // The least any culling of whole clusters could draw (one occlusion query per cluster).
        const auto v0 = clock_type::now();
        const std::size_t showing = visibility_ && views[a] ? views[a]->own_triangles_showing() : 0;
        const double visibility_ms = ms(v0, clock_type::now());
        if (views[a]) t.draw += views[a]->last_counts().cull_ms; // choosing the clusters is part of the draw
        drawn_max = std::max(drawn_max, t.triangles);
        rt_max = std::max(rt_max, t.draw + t.readback);
        rt_sum += t.draw + t.readback;
        readback_max = std::max(readback_max, t.readback);
        const auto e0 = clock_type::now();
        parts.push_back(classic ? encode_color_depth(color, depth) : encode_active_pixels(color));
        const double e = ms(e0, clock_type::now());
        encode += e;
        encode_max = std::max(encode_max, e);
        bytes += parts.back().bytes.size();
        const auto counts = views[a] ? views[a]->last_counts() : agent_draw_counts{t.triangles, 0};
        per_agent.push_back({{"draw_ms", t.draw}, {"readback_ms", t.readback}, {"encode_ms", e},
                             {"bytes", parts.back().bytes.size()}, {"own_triangles", counts.own},
                             {"mask_triangles", counts.masks}, {"own_triangles_first_pass", counts.own_first},
                             {"pyramid_ms", counts.pyramid_ms}, {"clusters_tested", counts.clusters},
                             {"culled_frustum", counts.culled_frustum}, {"culled_cone", counts.culled_cone},
                             {"culled_occlusion", counts.culled_occlusion}, {"own_triangles_showing", showing}, {"visibility_ms", visibility_ms},
                             {"own_cut", counts.own_cut}, {"lod_level", counts.lod_level}});
      }
      // CMP.
      const auto c0 = clock_type::now();
      jigsaw_counts counts;
      const rgba_image frame = classic ? composite_depth(parts) : composite_jigsaw(parts, &counts);
      const double cmp = ms(c0, clock_type::now());
      const rgba_image reference = no_reference_ ? rgba_image{} : reference_renderer->render_reference(cam);
      const auto diff = no_reference_ ? image_difference{} : compare_images(reference, frame);
      nlohmann::json unculled = nullptr;
      if (whole_renderer && !no_reference_) {
        const auto d = compare_images(whole_renderer->render_reference(cam), frame);
        unculled = {{"mismatched_pixels", d.mismatched}, {"mismatched_share", d.mismatched_share},
                    {"psnr_db", std::isfinite(d.psnr_db) ? nlohmann::json(d.psnr_db) : nlohmann::json("inf")}};
      }
      if (!no_png_) {
        write_png(fs::path(out) / frame_file_name("frame", f), frame);
        if (!no_reference_) {
          write_png(fs::path(out) / frame_file_name("reference", f), reference);
          write_png(fs::path(out) / frame_file_name("diff", f), difference_image(reference, frame));
        }
      }
      rt_max_all.push_back(rt_max);
      clt_all.push_back(encode);
      cmp_all.push_back(cmp);
      frames.push_back({{"frame", f}, {"yaw_degrees", yaw},
                        {"timings_ms", {{"DS", ds}, {"RT_max", rt_max}, {"RT_sum", rt_sum}, {"readback_max", readback_max},
                                        {"CLT_encode", encode}, {"encode_max", encode_max}, {"CMP", cmp}}},
                        {"agents", per_agent},
                        {"triangles_submitted_max", drawn_max},
                        {"bytes", bytes}, {"bytes_uncompressed_rgba", std::size_t(width_) * height_ * 4 * agents_},
                        {"conflicts", counts.conflicts}, {"holes", counts.holes},
                        {"mismatched_pixels", diff.mismatched}, {"mismatched_share", diff.mismatched_share},
                        {"max_channel_error", diff.max_channel_error}, {"visibly_wrong_pixels", diff.visibly_wrong},
                        {"model_pixels_empty", diff.holes}, {"wide_hole_blocks", diff.wide_hole_blocks},
                        {"psnr_db", std::isfinite(diff.psnr_db) ? nlohmann::json(diff.psnr_db) : nlohmann::json("inf")},
                        {"against_unculled", unculled}});
      if (no_reference_) // nothing to compare with: no figure rather than a zero
        for (const char* k : {"mismatched_pixels", "mismatched_share", "max_channel_error", "visibly_wrong_pixels", "psnr_db",
                              "model_pixels_empty", "wide_hole_blocks"})
          frames.back()[k] = nullptr;
      // Progress as the compositor shows it: in place on a terminal, else a line every tenth of
      // the run (at most every 100 frames) and at the end.
      const unsigned n = f + 1;
      if (::isatty(STDERR_FILENO)) std::cerr << "\rframe " << n << "/" << frames_ << std::flush;
      else if (n == frames_ || n % std::clamp(frames_ / 10, 1u, 100u) == 0) std::cerr << "frame " << n << "/" << frames_ << "\n";
    }
    if (::isatty(STDERR_FILENO)) std::cerr << "\r\033[K";
    const auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v.empty() ? 0.0 : v[v.size() / 2];
    };
    const int stopped_by = actors::stop_signal::received();
    const unsigned done = static_cast<unsigned>(frames.size());
    nlohmann::json doc = {{"input", input_}, {"mode", name_of(mode_)}, {"masks", classic ? "-" : name_of(masks_)},
                          {"owners", classic ? "-" : name_of(owners_)},
                          {"split", classic ? name_of(split_) : "-"}, {"agents", agents_}, {"width", width_}, {"height", height_},
                          {"faces", mesh.faces.size()}, {"fragments", data.fragments.size()},
                          {"mask_triangles_max", mask_triangles_max}, {"cull", cull.back ? "back" : "none"},
                          {"depth_cull", depth_cull_ == on_off::on}, {"occlusion", occlusion_ == on_off::on}, {"lod", name_of(lod_)}, {"lod_error", lod_error_}, {"scissor", !no_scissor_}, {"index_order", name_of(index_order_)}, {"cluster_builder", name_of(cluster_builder_)},
                          {"mask_budget", mask_budget_}, {"mask_error_px", mask_error_}, {"mask_exact_faces", mask_exact_faces_}, {"mask_simplifier", name_of(simplifier_)},
                          {"camera", {{"yaw", plan_config.yaw}, {"pitch", plan_config.pitch}, {"distance", plan_config.view_distance()},
                                      {"fov", plan_config.fov}, {"up", name_of(plan_config.up)}}},
                          {"share_of_whole_mesh_max", *std::max_element(holds.begin(), holds.end())},
                          {"nodes", nodes}, {"renderer", context.renderer()}, {"frames", frames}};
    if (stopped_by)
      doc["stopped_early"] = {{"signal", actors::stop_signal::name(stopped_by)}, {"frames_done", done}, {"frames_asked", frames_}};
    write_file_atomically(fs::path(out) / "timings.json", doc.dump(2) + "\n");
    std::size_t mismatched = 0, conflicts = 0, holes = 0, bytes = 0, empty = 0, wide = 0;
    for (const auto& fr : frames) {
      if (!no_reference_) {
        mismatched += fr["mismatched_pixels"].get<std::size_t>();
        empty += fr["model_pixels_empty"].get<std::size_t>();
        wide += fr["wide_hole_blocks"].get<std::size_t>();
      }
      conflicts += fr["conflicts"].get<std::size_t>();
      holes += fr["holes"].get<std::size_t>();
      bytes += fr["bytes"].get<std::size_t>();
    }
    const std::string variant = classic ? " (" + std::string(name_of(split_)) + " split)" : " (" + std::string(name_of(masks_)) + " masks)";
    std::printf("%s, %s%s, %u agents, %dx%d, %u frames, %zu faces in %zu fragments (%s)\n", input_.c_str(),
                std::string(name_of(mode_)).c_str(), variant.c_str(), agents_, width_,
                height_, done, mesh.faces.size(), data.fragments.size(), context.renderer().c_str());
    std::printf("per agent: at most %zu mask triangles, holds at most %.3f of the whole mesh (own + buddy + masks)\n",
                mask_triangles_max, *std::max_element(holds.begin(), holds.end()));
    std::printf("median per frame: RT (slowest agent) %.1f ms, CLT encode %.2f ms, CMP %.2f ms, %.0f bytes\n",
                median(rt_max_all), median(clt_all), median(cmp_all), done ? double(bytes) / done : 0.0);
    // Holes are the model's pixels the frame leaves empty; the jigsaw's own "holes" (pixels under
    // some mask that nobody shaded) also count a mask's overhang onto the background.
    const std::string widest = wide ? std::to_string(wide) + " 2x2 blocks of them" : "no hole wider than a pixel";
    if (no_reference_)
      std::printf("no reference drawn (--no-reference): conflicts %zu, masked but unshaded %zu\n", conflicts, holes);
    else
      std::printf("against the reference: %zu mismatched pixels in all (%.4f%%), %zu pixels of the model left empty (%s); "
                  "conflicts %zu, masked but unshaded %zu\n",
                  mismatched, done ? 100.0 * double(mismatched) / (double(width_) * height_ * done) : 0.0, empty, widest.c_str(),
                  conflicts, holes);
    std::printf("wrote %s/timings.json%s\n", out.c_str(),
                no_png_ ? "" : no_reference_ ? " and frame_NNNN.png" : " and frame_, reference_, diff_NNNN.png");
    if (stopped_by) {
      std::fprintf(stderr, "ecove render: stopped by %s after %u of %u frames (timings.json has them)\n",
                   actors::stop_signal::name(stopped_by).c_str(), done, frames_);
      return 128 + stopped_by;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "ecove render: error: " << e.what() << "\n";
    std::error_code ec;
    if (!fresh.empty()) std::filesystem::remove(fresh, ec); // only while empty
    return 1;
  }
}

} // namespace ecove::app
