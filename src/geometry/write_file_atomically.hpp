#pragma once
/// Writing a whole output file so that readers see the old file or the new one, never half.

#include <filesystem>
#include <string_view>

namespace ecove::geometry {

/// Writes `contents` as the file `file` names:
/// - "-": standard output;
/// - a symlink: the file it points to (the link stays a link);
/// - an existing FIFO, device or socket (say /dev/stdout): written in place, never replaced;
/// - a regular file or a new name: a temporary file beside it, then renamed over it, so that
///   on failure the old file is untouched.
/// Throws std::runtime_error naming the file (and saying so for a directory).
void write_file_atomically(const std::filesystem::path& file, std::string_view contents);

} // namespace ecove::geometry
