#pragma once
/// Writing a whole output file so that readers see the old file or the new one, never half.

#include <filesystem>
#include <string_view>

namespace ecove::geometry {

/// Writes `contents` to a temporary file beside `file`, then renames it over `file`.
/// Throws std::runtime_error naming the file; on failure `file` is untouched.
void write_file_atomically(const std::filesystem::path& file, std::string_view contents);

} // namespace ecove::geometry
