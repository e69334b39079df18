#include "geometry/write_colored_ply.hpp"

#include "geometry/write_file_atomically.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace ecove::geometry {

std::array<std::uint8_t, 3> label_color(std::uint32_t k) {
  const double h = std::fmod(0.1 + 0.618033988749895 * k, 1.0) * 6.0;
  const double s = 0.55 + 0.35 * ((k * 7u) % 3) / 2.0, v = 0.95 - 0.2 * ((k * 5u) % 2);
  const int sector = static_cast<int>(h);
  const double f = h - sector, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (sector % 6) {
  case 1: r = q; g = v; b = p; break;
  case 2: r = p; g = v; b = t; break;
  case 3: r = p; g = q; b = v; break;
  case 4: r = t; g = p; b = v; break;
  case 5: r = v; g = p; b = q; break;
  default: break;
  }
  const auto byte = [](double x) { return static_cast<std::uint8_t>(std::lround(255.0 * x)); };
  return {byte(r), byte(g), byte(b)};
}

void write_colored_ply(const std::filesystem::path& file, const triangle_mesh& mesh,
                       std::span<const std::uint32_t> labels) {
  static_assert(std::endian::native == std::endian::little, "binary_little_endian writer");
  if (labels.size() != mesh.faces.size())
    throw std::invalid_argument(file.string() + ": one label per face expected");
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by ecove partition\nelement vertex " +
                    std::to_string(mesh.vertices.size()) +
                    "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
                    std::to_string(mesh.faces.size()) +
                    "\nproperty list uchar int vertex_indices\n"
                    "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  const std::size_t header = out.size();
  // Doubles: a model far from the origin keeps its shape (float steps 1/16 unit at 1e6).
  out.resize(header + mesh.vertices.size() * 24 + mesh.faces.size() * 16);
  char* p = out.data() + header;
  for (const auto& v : mesh.vertices) {
    const double xyz[3] = {v.x, v.y, v.z};
    std::memcpy(p, xyz, 24);
    p += 24;
  }
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    *p = 3;
    for (int k = 0; k < 3; ++k) {
      const auto idx = static_cast<std::int32_t>(mesh.faces[f][k]);
      std::memcpy(p + 1 + 4 * k, &idx, 4);
    }
    const auto c = label_color(labels[f]);
    std::memcpy(p + 13, c.data(), 3);
    p += 16;
  }
  write_file_atomically(file, out);
}

} // namespace ecove::geometry
