#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <png.h>
#include <unistd.h>

#include "render/image.hpp"

namespace ecove::render {

void write_png(const std::filesystem::path& file, const rgba_image& image) {
  if (image.width <= 0 || image.height <= 0) throw std::runtime_error(file.string() + ": empty image");
  const std::filesystem::path tmp = file.string() + ".tmp." + std::to_string(::getpid());
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw std::runtime_error(file.string() + ": cannot write (" + std::strerror(errno) + ")");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  volatile bool ok = png && info; // volatile: survives libpng's longjmp on error
  if (ok && setjmp(png_jmpbuf(png))) ok = false;
  else if (ok) {
    png_init_io(png, f);
    png_set_compression_level(png, 1); // speed over size: these are inspection images
    png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
                 PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < image.height; ++y) png_write_row(png, const_cast<png_bytep>(image.at(0, y)));
    png_write_end(png, nullptr);
  }
  png_destroy_write_struct(png ? &png : nullptr, info ? &info : nullptr);
  const bool closed = std::fclose(f) == 0;
  std::error_code ec;
  if (!ok || !closed) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(file.string() + ": PNG write failed");
  }
  std::filesystem::rename(tmp, file, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(file.string() + ": cannot replace (" + ec.message() + ")");
  }
}

rgba_image read_png(const std::filesystem::path& file) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, file.c_str()))
    throw std::runtime_error(file.string() + ": cannot read as PNG (" + img.message + ")");
  img.format = PNG_FORMAT_RGBA;
  rgba_image out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.pixels.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, out.pixels.data(), 0, nullptr)) {
    const std::string why = img.message;
    png_image_free(&img);
    throw std::runtime_error(file.string() + ": cannot read as PNG (" + why + ")");
  }
  return out;
}

std::size_t covered_pixels(const rgba_image& image) {
  std::size_t n = 0;
  for (std::size_t i = 3; i < image.pixels.size(); i += 4) n += image.pixels[i] == alpha_owned;
  return n;
}

std::size_t remove_frame_files(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  const auto is_frame_file = [](const std::string& name) {
    for (const char* what : {"frame_", "reference_", "diff_"}) {
      const std::string prefix = what;
      if (name.size() <= prefix.size() + 4 || name.compare(0, prefix.size(), prefix) != 0) continue;
      if (name.compare(name.size() - 4, 4, ".png") != 0) continue;
      const auto digits = name.substr(prefix.size(), name.size() - prefix.size() - 4);
      if (!digits.empty() && std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return true;
    }
    return false;
  };
  std::vector<fs::path> old;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file(ec) && is_frame_file(e.path().filename().string())) old.push_back(e.path());
  for (const auto& p : old)
    if (!fs::remove(p, ec) && ec) throw std::runtime_error(p.string() + ": cannot remove an earlier run's frame: " + ec.message());
  return old.size();
}

std::string frame_file_name(const char* what, std::uint64_t frame) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%04llu.png", what, static_cast<unsigned long long>(frame));
  return buf;
}

} // namespace ecove::render
