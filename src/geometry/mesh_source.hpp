#pragma once
/// What a command line names as a mesh: a file, or a generated model.

#include <string>
#include <string_view>

#include "geometry/mesh_io.hpp"

namespace ecove::geometry {

/// "gaea-sphere:N" generates gaea_sphere_mesh(N) (the thesis's Gaea-5 sphere is
/// "gaea-sphere:5", 300 triangles), "torus-knot:N", "pipe:N", "plate:N" and "filleted-box:N"
/// the CAD-like shapes of cad_shapes.hpp; anything else is a file for read_mesh. Throws
/// mesh_error. `progress` as read_mesh's (a generated model reports nothing).
/// Whether `spec` names a generated model (above): built from its name, never read or sent.
bool is_built_mesh(std::string_view spec);

triangle_mesh load_mesh_source(std::string_view spec, mesh_load_report* report = nullptr,
                               const std::function<void(double)>& progress = {});

} // namespace ecove::geometry
