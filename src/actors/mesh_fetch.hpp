#pragma once
/// A standby data server's copy of the scene's mesh (issue 16). Before it loads the scene, the
/// standby asks the primary for the file the primary loaded (mesh_request), offering the digests
/// of the copies it holds: its own (scene.mesh, or its node's mesh) and those it fetched before.
/// The primary names its digest; a copy with that digest is loaded, else the primary's bytes come
/// in chunks (bulk_transfer.hpp: flow-controlled, acknowledged) and are kept in the cache folder
/// (runtime.cache_dir), written atomically, for the next start. So a standby never takes over
/// with another scene than the primary's, and a host needs no copy of its own.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "actors/cluster_config.hpp"
#include "actors/messages.hpp"

namespace ecove::actors {

/// BLAKE2b-256 of `bytes` (libsodium's generichash), 64 lowercase hex digits.
std::string mesh_digest(const std::vector<std::uint8_t>& bytes);

/// The whole file; std::runtime_error naming it and the reason when it cannot be read.
std::vector<std::uint8_t> read_whole_file(const std::filesystem::path& path);

/// runtime.cache_dir resolved (against the config file's folder), else $XDG_CACHE_HOME/ecove/meshes,
/// else $HOME/.cache/ecove/meshes, else /tmp/ecove-meshes.
std::filesystem::path mesh_cache_dir(const cluster_config& c);

/// Where a fetched file with `digest` and base name `name` is kept: cache/DIGEST/NAME (the name
/// is kept, so the scene's format and name are the primary's).
std::filesystem::path cached_mesh_path(const cluster_config& c, const std::string& digest, const std::string& name);

/// Empty when `name` may be a cached file's base name (1..255 of A-Z a-z 0-9 . _ -, not "." or
/// ".."), else what is wrong: a primary's answer is checked before anything is written.
std::string mesh_name_error(const std::string& name);

/// What the primary answers a request offering `have` with, for the mesh it loaded under
/// `config` (its scene.mesh already the node's own): a built mesh (gaea-sphere:N) with no
/// bytes; else the file's digest and, unless `have` holds it, its bytes. `error` set (no throw)
/// when the file cannot be read any more.
struct mesh_offer {
  mesh_file file;                 ///< bulk left 0: the caller sets it when it sends `bytes`
  std::vector<std::uint8_t> bytes; ///< to send; empty when the requester holds them or none exist
};
mesh_offer offer_mesh(const cluster_config& config, const std::vector<std::string>& have);

/// The mesh a standby of `primary` loads, as a scene.mesh value (a path, or the built mesh's
/// name). `mine`: the config as this node sees it (cluster_config::as_seen_by). Blocks while it
/// asks the primary and, when it must, fetches the file (progress on stderr as `who`); no chunk
/// for `timeout_s` or the primary's loss ends the wait. std::runtime_error saying what failed.
std::string standby_mesh(caf::actor_system& sys, const data_server_actor& primary, const cluster_config& mine,
                         const std::string& who, double timeout_s);

} // namespace ecove::actors
