#include "geometry/write_colored_ply.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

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
  const std::filesystem::path tmp = file.string() + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(file.string() + ": cannot write (" + std::strerror(errno) + ")");
    out << "ply\nformat binary_little_endian 1.0\ncomment written by ecove partition\n"
        << "element vertex " << mesh.vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
        << "element face " << mesh.faces.size() << "\nproperty list uchar int vertex_indices\n"
        << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
    std::vector<char> buf;
    buf.reserve(mesh.vertices.size() * 12);
    for (const auto& v : mesh.vertices) {
      const float xyz[3] = {static_cast<float>(v.x), static_cast<float>(v.y), static_cast<float>(v.z)};
      buf.insert(buf.end(), reinterpret_cast<const char*>(xyz), reinterpret_cast<const char*>(xyz) + 12);
    }
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    buf.clear();
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      char rec[16];
      rec[0] = 3;
      for (int k = 0; k < 3; ++k) {
        const auto idx = static_cast<std::int32_t>(mesh.faces[f][k]);
        std::memcpy(rec + 1 + 4 * k, &idx, 4);
      }
      const auto c = label_color(labels[f]);
      std::memcpy(rec + 13, c.data(), 3);
      buf.insert(buf.end(), rec, rec + 16);
    }
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    out.close();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw std::runtime_error(file.string() + ": write failed (disk full?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(file.string() + ": cannot replace (" + ec.message() + ")");
  }
}

} // namespace ecove::geometry
