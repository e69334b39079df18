#pragma once
/// A binary PLY with one RGB color per face (opens in MeshLab).

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// A well-spread, deterministic color for label `k` (golden-ratio hue steps).
std::array<std::uint8_t, 3> label_color(std::uint32_t k);

/// Writes `mesh` with face f colored label_color(labels[f]). Atomic: written to a temporary
/// file beside `file`, then renamed; on any failure `file` is untouched and
/// std::runtime_error names the file.
void write_colored_ply(const std::filesystem::path& file, const triangle_mesh& mesh,
                       std::span<const std::uint32_t> labels);

} // namespace ecove::geometry
