#include "app/render_command.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "actors/scene_slicer.hpp"
#include "geometry/flatten_fragment.hpp"
#include "geometry/mesh_source.hpp"
#include "geometry/partition_file.hpp"
#include "geometry/partition_mesh.hpp"
#include "geometry/write_file_atomically.hpp"
#include "render/compare_images.hpp"
#include "render/composite.hpp"
#include "render/egl_context.hpp"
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

} // namespace

render_command::render_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("render", "Render with P agents in one process: depth-free jigsaw or classical "
                                         "sort-last; PNG frames, accuracy against the single-node reference, timings "
                                         "split as the thesis's eq. 3.3");
  cmd_->add_option("input", input_, "Mesh file, gaea-sphere:N, or a partition file (.ecp, with --mesh)")->required();
  cmd_->add_option("--mesh", mesh_, "The source mesh of a partition file");
  cmd_->add_option("--agents,-p", agents_, "Rendering agents P")->check(CLI::Range(1u, 256u))->capture_default_str();
  cmd_->add_option("--frames,-n", frames_, "Frames; frame f is seen from yaw 360 f / N degrees")
      ->check(CLI::Range(1u, 100000u))
      ->capture_default_str();
  cmd_->add_option("--mode", mode_, "jigsaw (no depth) or classic (color + depth, z-compositing)")
      ->check(CLI::IsMember({"jigsaw", "classic"}))
      ->capture_default_str();
  cmd_->add_option("--masks", masks_, "jigsaw masks: flattened (real, approximate) or exact (the fragments themselves)")
      ->check(CLI::IsMember({"flattened", "exact"}))
      ->capture_default_str();
  cmd_->add_option("--mask-tolerance", mask_tolerance_, "Flattening tolerance (fraction of the bounding diagonal)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd_->add_option("--split", split_, "classic polygon split: random (the thesis's baseline) or slices (ParaView)")
      ->check(CLI::IsMember({"random", "slices"}))
      ->capture_default_str();
  cmd_->add_option("--owners", owners_, "jigsaw owner sets: camp (thesis 3.2) or slices along the longest axis")
      ->check(CLI::IsMember({"camp", "slices"}))
      ->capture_default_str();
  cmd_->add_option("--schema", schema_, "Schema when partitioning a mesh here")->capture_default_str();
  cmd_->add_option("--width", width_, "Image width in pixels")->capture_default_str();
  cmd_->add_option("--height", height_, "Image height in pixels")->capture_default_str();
  cmd_->add_option("--pitch", pitch_, "Camera elevation in degrees")->capture_default_str();
  cmd_->add_option("--out,-o", out_, "Output folder for frames, reference, diff images and timings.json")->required();
  cmd_->add_flag("--no-png", no_png_, "Skip writing PNGs (timing runs)");
}

int render_command::run() const {
  try {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::create_directories(out_, ec);
    if (ec || !fs::is_directory(out_)) throw std::runtime_error(out_ + ": cannot create the output folder");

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
      mesh = load_mesh_source(input_);
      partition_options o;
      o.schema = gaea_schema::parse(schema_);
      o.weeding = weeding_options{};
      const auto p = partition_mesh(mesh, o);
      mask_options mo;
      mo.tolerance = masks_ == "exact" ? 0.0 : mask_tolerance_;
      const auto masks = flatten_fragments(mesh, p.fragments, mo);
      data = make_partition_data(mesh, o.schema, o.rule, o.connectivity, p.fragments, p.codes.codes, masks);
    }
    const bounding_sphere bounds = bounds_of(mesh);
    // Owner sets as the cluster's data server plans them: jigsaw, CAMP (thesis 3.2) on the first
    // view or slices along the longest axis; classic, random polygons or index slices.
    sc.bounds = bounds;
    actors::cluster_config plan_config;
    plan_config.mode = mode_;
    plan_config.split = split_;
    plan_config.owners = owners_;
    plan_config.width = width_;
    plan_config.height = height_;
    plan_config.pitch = pitch_;
    const auto plan = actors::plan_owners(sc, plan_config, agents_);
    std::vector<std::uint32_t> fragment_owner(data.fragments.size(), 0);
    for (std::uint32_t a = 0; a < plan.fragments_of.size(); ++a)
      for (auto k : plan.fragments_of[a]) fragment_owner[k] = a;

    egl_context context;
    gl_renderer renderer(width_, height_);
    renderer.set_scene(mesh, bounds);
    std::vector<std::uint32_t> face_owner(mesh.faces.size(), 0);
    for (std::size_t k = 0; k < data.fragments.size(); ++k)
      for (std::uint32_t f : data.fragments[k].faces) face_owner[f] = fragment_owner[k];
    renderer.set_owners(face_owner);
    const bool classic = mode_ == "classic", exact = masks_ == "exact";
    std::vector<std::shared_ptr<gl_renderer::triangle_set>> own(agents_), others(agents_);
    std::size_t mask_triangles = 0;
    if (classic) {
      for (unsigned a = 0; a < agents_; ++a) own[a] = renderer.scene_faces(plan.faces_of[a]);
    } else if (!exact) {
      for (unsigned a = 0; a < agents_; ++a) {
        std::vector<std::array<std::uint32_t, 3>> masks;
        for (std::size_t k = 0; k < data.fragments.size(); ++k)
          if (fragment_owner[k] != a) masks.insert(masks.end(), data.fragments[k].mask.begin(), data.fragments[k].mask.end());
        own[a] = renderer.scene_faces(plan.faces_of[a]); // ascending: mesh order, as the reference draws them
        others[a] = renderer.mask_triangles(data.mask_vertices, masks);
        mask_triangles += masks.size();
      }
    }

    nlohmann::json frames = nlohmann::json::array();
    const double aspect = double(width_) / double(height_);
    std::vector<double> rt_max_all, clt_all, cmp_all;
    for (unsigned f = 0; f < frames_; ++f) {
      // DS: the data server dispatches the frame's viewpoint (an 8-byte yaw angle).
      const auto t0 = clock_type::now();
      const double yaw = 360.0 * f / frames_;
      const camera cam = orbit_camera(bounds, yaw, pitch_, aspect);
      const double ds = ms(t0, clock_type::now());
      // RT (render + readback) and CLT (encode the active pixels: what would cross the network).
      std::vector<encoded_sub_image> parts;
      double rt_max = 0.0, rt_sum = 0.0, readback_max = 0.0, encode = 0.0;
      std::size_t bytes = 0;
      for (unsigned a = 0; a < agents_; ++a) {
        rgba_image color;
        depth_image depth;
        if (classic) color = renderer.render_with_depth(cam, *own[a], depth);
        else if (exact) color = renderer.render_agent_exact(cam, a);
        else color = renderer.render_agent(cam, *own[a], others[a].get());
        const auto& t = renderer.last_timing();
        rt_max = std::max(rt_max, t.draw + t.readback);
        rt_sum += t.draw + t.readback;
        readback_max = std::max(readback_max, t.readback);
        const auto e0 = clock_type::now();
        parts.push_back(classic ? encode_color_depth(color, depth) : encode_active_pixels(color));
        encode += ms(e0, clock_type::now());
        bytes += parts.back().bytes.size();
      }
      // CMP.
      const auto c0 = clock_type::now();
      jigsaw_counts counts;
      const rgba_image frame = classic ? composite_depth(parts) : composite_jigsaw(parts, &counts);
      const double cmp = ms(c0, clock_type::now());
      const rgba_image reference = renderer.render_reference(cam);
      const auto diff = compare_images(reference, frame);
      if (!no_png_) {
        write_png(fs::path(out_) / frame_file_name("frame", f), frame);
        write_png(fs::path(out_) / frame_file_name("reference", f), reference);
        write_png(fs::path(out_) / frame_file_name("diff", f), difference_image(reference, frame));
      }
      rt_max_all.push_back(rt_max);
      clt_all.push_back(encode);
      cmp_all.push_back(cmp);
      frames.push_back({{"frame", f}, {"yaw_degrees", yaw},
                        {"timings_ms", {{"DS", ds}, {"RT_max", rt_max}, {"RT_sum", rt_sum}, {"readback_max", readback_max},
                                        {"CLT_encode", encode}, {"CMP", cmp}}},
                        {"bytes", bytes}, {"bytes_uncompressed_rgba", std::size_t(width_) * height_ * 4 * agents_},
                        {"conflicts", counts.conflicts}, {"holes", counts.holes},
                        {"mismatched_pixels", diff.mismatched}, {"mismatched_share", diff.mismatched_share},
                        {"max_channel_error", diff.max_channel_error},
                        {"psnr_db", std::isfinite(diff.psnr_db) ? nlohmann::json(diff.psnr_db) : nlohmann::json("inf")}});
      if (::isatty(STDERR_FILENO)) std::cerr << "\rframe " << f + 1 << "/" << frames_ << std::flush;
    }
    if (::isatty(STDERR_FILENO)) std::cerr << "\r\033[K";
    const auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    nlohmann::json doc = {{"input", input_}, {"mode", mode_}, {"masks", classic ? "-" : masks_},
                          {"owners", classic ? "-" : owners_},
                          {"split", classic ? split_ : "-"}, {"agents", agents_}, {"width", width_}, {"height", height_},
                          {"faces", mesh.faces.size()}, {"fragments", data.fragments.size()},
                          {"mask_triangles_per_agent", agents_ ? mask_triangles / agents_ : 0},
                          {"renderer", context.renderer()}, {"frames", frames}};
    write_file_atomically(fs::path(out_) / "timings.json", doc.dump(2) + "\n");
    std::size_t mismatched = 0, conflicts = 0, holes = 0, bytes = 0;
    for (const auto& fr : frames) {
      mismatched += fr["mismatched_pixels"].get<std::size_t>();
      conflicts += fr["conflicts"].get<std::size_t>();
      holes += fr["holes"].get<std::size_t>();
      bytes += fr["bytes"].get<std::size_t>();
    }
    std::printf("%s, %s%s, %u agents, %dx%d, %u frames, %zu faces in %zu fragments (%s)\n", input_.c_str(), mode_.c_str(),
                classic ? (" (" + split_ + " split)").c_str() : (" (" + masks_ + " masks)").c_str(), agents_, width_,
                height_, frames_, mesh.faces.size(), data.fragments.size(), context.renderer().c_str());
    std::printf("median per frame: RT (slowest agent) %.1f ms, CLT encode %.2f ms, CMP %.2f ms, %.0f bytes\n",
                median(rt_max_all), median(clt_all), median(cmp_all), double(bytes) / frames_);
    std::printf("against the reference: %zu mismatched pixels in all (%.4f%%), conflicts %zu, holes %zu\n", mismatched,
                100.0 * double(mismatched) / (double(width_) * height_ * frames_), conflicts, holes);
    std::printf("wrote %s/timings.json%s\n", out_.c_str(), no_png_ ? "" : " and frame_, reference_, diff_NNNN.png");
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "ecove render: error: " << e.what() << "\n";
    return 1;
  }
}

} // namespace ecove::app
