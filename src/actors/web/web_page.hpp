#pragma once
/// The live view's page, built into the binary from src/actors/web/page/ (embed_page.cmake):
/// the server can hand out these files and nothing else.

#include <cstddef>
#include <string>

namespace ecove::web {

struct page_file {
  const char* path;         ///< "/index.html", "/view.js"
  const char* content_type;
  const unsigned char* bytes;
  std::size_t size;
};

/// The file at exactly `path`, or null.
const page_file* find_page_file(const std::string& path);

} // namespace ecove::web
