#include "actors/web/encode_image.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <png.h>
#include <turbojpeg.h>

namespace ecove::web {

jpeg_encoder::jpeg_encoder() : handle_(tjInitCompress()) {
  if (!handle_) throw std::runtime_error(std::string("libturbojpeg: ") + tjGetErrorStr2(nullptr));
}

jpeg_encoder::~jpeg_encoder() { tjDestroy(handle_); }

std::vector<std::uint8_t> jpeg_encoder::encode(const render::rgba_image& image, int quality) {
  if (image.width <= 0 || image.height <= 0) throw std::runtime_error("JPEG: empty image");
  unsigned char* out = nullptr;
  unsigned long size = 0;
  if (tjCompress2(handle_, image.pixels.data(), image.width, 0, image.height, TJPF_RGBX, &out, &size, TJSAMP_420,
                  std::clamp(quality, 1, 100), TJFLAG_FASTDCT) != 0) {
    const std::string why = tjGetErrorStr2(handle_);
    tjFree(out);
    throw std::runtime_error("JPEG: " + why);
  }
  std::vector<std::uint8_t> bytes(out, out + size);
  tjFree(out);
  return bytes;
}

std::vector<std::uint8_t> encode_png(const render::rgba_image& image) {
  if (image.width <= 0 || image.height <= 0) throw std::runtime_error("PNG: empty image");
  std::vector<std::uint8_t> out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  volatile bool ok = png && info; // volatile: survives libpng's longjmp on error
  std::vector<std::uint8_t> row(3 * static_cast<std::size_t>(image.width));
  if (ok && setjmp(png_jmpbuf(png))) ok = false;
  else if (ok) {
    png_set_write_fn(
        png, &out,
        [](png_structp p, png_bytep data, png_size_t n) {
          auto* v = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(p));
          v->insert(v->end(), data, data + n);
        },
        nullptr);
    png_set_compression_level(png, 1);
    png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
                 PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < image.height; ++y) {
      const std::uint8_t* s = image.at(0, y);
      for (int x = 0; x < image.width; ++x) std::copy_n(s + 4 * x, 3, row.data() + 3 * x);
      png_write_row(png, row.data());
    }
    png_write_end(png, nullptr);
  }
  png_destroy_write_struct(png ? &png : nullptr, info ? &info : nullptr);
  if (!ok) throw std::runtime_error("PNG: encoding failed");
  return out;
}

const std::vector<std::uint32_t>& owner_palette() {
  // Tableau's ten: distinct at a glance, and the page draws its legend from the same list.
  static const std::vector<std::uint32_t> p{0x4e79a7, 0xf28e2b, 0xe15759, 0x76b7b2, 0x59a14f,
                                            0xedc948, 0xb07aa1, 0xff9da7, 0x9c755f, 0xbab0ac};
  return p;
}

render::rgba_image tint_by_owner(const render::rgba_image& image, const std::vector<std::uint8_t>& owners) {
  render::rgba_image out = image;
  const auto& pal = owner_palette();
  const std::size_t n = std::min(owners.size(), out.pixels.size() / 4);
  for (std::size_t i = 0; i < n; ++i) {
    if (owners[i] == 255) continue;
    std::uint8_t* p = out.pixels.data() + 4 * i;
    const unsigned luma = (77u * p[0] + 150u * p[1] + 29u * p[2]) >> 8; // 0..255
    const unsigned shade = 64 + luma * 3 / 4;                         // never black: the owner stays visible
    const std::uint32_t c = pal[owners[i] % pal.size()];
    p[0] = static_cast<std::uint8_t>(((c >> 16) & 0xff) * shade / 255);
    p[1] = static_cast<std::uint8_t>(((c >> 8) & 0xff) * shade / 255);
    p[2] = static_cast<std::uint8_t>((c & 0xff) * shade / 255);
  }
  return out;
}

} // namespace ecove::web
