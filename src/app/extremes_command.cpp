#include "app/extremes_command.hpp"

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <random>

#include <nlohmann/json.hpp>

#include "app/enum_option.hpp"
#include "geometry/mesh_source.hpp"
#include "geometry/write_file_atomically.hpp"
#include "render/egl_context.hpp"

namespace ecove::app {
namespace fs = std::filesystem;

extremes_command::extremes_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("extremes",
                               "Move and scale a mesh to the extremes (through written files) and compare its partition, "
                               "owner sets and frames with the mesh at the origin");
  cmd_->add_option("input", input_, "Mesh file or gaea-sphere:N")->required();
  cmd_->add_option("--offsets", options_.offsets, "Offsets, each applied on x alone and on x, y and z")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 1e15));
  cmd_->add_option("--scales", options_.scales, "Scale factors (about the origin)")->delimiter(',')->check(CLI::Range(1e-12, 1e12));
  cmd_->add_option("-p,--agents", options_.agents, "Rendering agents")->check(CLI::Range(1u, 64u));
  cmd_->add_option("--width", options_.width, "Image width")->check(CLI::Range(1, 4096));
  cmd_->add_option("--height", options_.height, "Image height")->check(CLI::Range(1, 4096));
  cmd_->add_option("--views", options_.orbit_views, "Orbit views (plus one close to the surface)")->check(CLI::Range(1u, 360u));
  cmd_->add_flag("--no-close-view", no_close_, "Orbit views only");
  add_enum_option(cmd_, "--masks", options_.masks, "Jigsaw masks");
  cmd_->add_option("--schema", options_.schema, "Gaea schema");
  cmd_->add_option("--json", json_, "Also write the rows as JSON");
}

int extremes_command::run() {
  fs::path work;
  try {
    const auto mesh = geometry::load_mesh_source(input_);
    std::random_device rd;
    work = fs::temp_directory_path() / ("ecove-extremes-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(work);
    options_.work_dir = work;
    options_.close_view = !no_close_;
    render::egl_context context;
    std::cerr << "ecove extremes: " << input_ << ", " << mesh.faces.size() << " faces, " << options_.agents << " agents, "
              << options_.width << "x" << options_.height << ", " << options_.orbit_views << " orbit views + 1 close\n";
    const auto rows = check_extremes(mesh, options_, [](const extremes_row& r) {
      std::cerr << "  " << r.name << ": " << r.check_ms / 1000.0 << " s\n";
    });
    fs::remove_all(work);
    (json_ == "-" ? std::cerr : std::cout) << extremes_table(rows); // --json -: standard output is the JSON alone
    if (!json_.empty()) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& r : rows)
        j.push_back({{"variant", r.name}, {"file_format", r.file_format}, {"offset", {r.offset.x, r.offset.y, r.offset.z}},
                     {"scale", r.scale}, {"read_exact", r.read_exact}, {"faces", r.faces}, {"fragments", r.fragments},
                     {"codes_changed", r.codes_changed}, {"fragments_same", r.fragments_same},
                     {"owner_sets_same", r.owner_sets_same}, {"pixels_per_view", r.pixels},
                     {"reference_wrong_pixels", r.reference_wrong}, {"jigsaw_wrong_pixels", r.jigsaw_wrong},
                     {"close_reference_wrong_pixels", r.close_reference_wrong},
                     {"close_jigsaw_wrong_pixels", r.close_jigsaw_wrong},
                     {"jigsaw_vs_own_reference_pixels", r.jigsaw_vs_own_reference},
                     {"close_view_covered_pixels", r.close_view_covered}, {"load_ms", r.load_ms}});
      geometry::write_file_atomically(json_, nlohmann::json{{"mesh", input_}, {"agents", options_.agents},
                                                            {"width", options_.width}, {"height", options_.height},
                                                            {"masks", name_of(options_.masks)}, {"rows", j}}
                                                 .dump(2) + "\n");
    }
    return 0;
  } catch (const std::exception& e) {
    std::error_code ec;
    if (!work.empty()) fs::remove_all(work, ec);
    std::cerr << "ecove extremes: error: " << e.what() << "\n";
    return 1;
  }
}

} // namespace ecove::app
