#pragma once
/// The run's modes, as enums with one name each (enum_names.hpp): configs and command lines
/// parse them, stats.json and logs print them, and render_settings carries them on the wire as
/// one byte each (check_received refuses a byte outside the table). CAF-free.

#include <cstddef>
#include <cstdint>

#include "geometry/enum_names.hpp"

namespace ecove::actors {

/// render.mode: depth-free jigsaw (owner set + masks of the rest) or classic sort-last (color +
/// depth, z-composited).
enum class render_mode : std::uint8_t { jigsaw, classic };

/// scene.masks (jigsaw): what an agent draws, depth only, for every fragment it does not own.
enum class mask_mode : std::uint8_t {
  complement, ///< one simplified surface of everything outside the owner set
  flattened,  ///< each other fragment flattened (section 2.5)
  exact,      ///< every other face as it is: pixel-exact, the most to draw
};

/// render.token: the chain-reaction frame token (thesis 3.4), serialized or overlapped.
enum class token_mode : std::uint8_t { chain, overlap };

/// scene.owners (jigsaw): CAMP on the first view, or contiguous slices of the fragment order.
enum class owner_mode : std::uint8_t { camp, slices };

/// render.split (classic): random polygons (the thesis's baseline) or contiguous slices.
enum class split_mode : std::uint8_t { random, slices };

/// render.cull: back faces culled when the mesh is closed (automatic), always, or never.
enum class cull_mode : std::uint8_t { automatic, back, none };

/// render.lod: level of detail for the own triangles (issue 27). automatic: where an agent owns
/// more triangles than its image has pixels, and more than lod_auto_triangles, and the masks
/// are not exact (pixel-exact promises no pixel changed); on; off.
enum class lod_mode : std::uint8_t { automatic, on, off };

/// Below this many own triangles `auto` draws full detail: a million take about 100 ms a frame on
/// one llvmpipe thread here (docs/lod.md), and building levels costs more than it saves.
inline constexpr std::size_t lod_auto_triangles = std::size_t{1} << 20;

/// The pixels of error an agent draws with (render.lod_error), 0 for full detail: off, or
/// automatic with at most max(pixels, lod_auto_triangles) own triangles or with exact masks.
inline double effective_lod_error(lod_mode mode, double lod_error, std::size_t own_triangles, std::size_t pixels, bool exact_masks) {
  const bool few = own_triangles <= pixels || own_triangles <= lod_auto_triangles;
  if (mode == lod_mode::off || (mode == lod_mode::automatic && (few || exact_masks))) return 0.0;
  return lod_error;
}

/// runtime.gossip: the SWIM profile.
enum class gossip_profile : std::uint8_t {
  fast, ///< loopback or one switch
  lan,  ///< memberlist's LAN defaults
};

/// Live view (web.camera): one camera everyone moves, or each viewer's own, rendered in turn.
enum class camera_mode : std::uint8_t { shared, own };

/// How the live view sends frames (web.image).
enum class image_format : std::uint8_t { jpeg, png };

/// A node's roles ([[node]].roles); a join_request names the joiner's.
enum class node_role : std::uint8_t { data_server, compositor, agent };

} // namespace ecove::actors

namespace ecove {

template <> struct enum_table<actors::render_mode> {
  static constexpr std::string_view what = "render mode";
  static constexpr enum_names_of<actors::render_mode, 2> names{
      {{actors::render_mode::jigsaw, "jigsaw"}, {actors::render_mode::classic, "classic"}}};
};
template <> struct enum_table<actors::mask_mode> {
  static constexpr std::string_view what = "masks";
  static constexpr enum_names_of<actors::mask_mode, 3> names{{{actors::mask_mode::complement, "complement"},
                                                              {actors::mask_mode::flattened, "flattened"},
                                                              {actors::mask_mode::exact, "exact"}}};
};
template <> struct enum_table<actors::token_mode> {
  static constexpr std::string_view what = "token";
  static constexpr enum_names_of<actors::token_mode, 2> names{
      {{actors::token_mode::chain, "chain"}, {actors::token_mode::overlap, "overlap"}}};
};
template <> struct enum_table<actors::owner_mode> {
  static constexpr std::string_view what = "owners";
  static constexpr enum_names_of<actors::owner_mode, 2> names{
      {{actors::owner_mode::camp, "camp"}, {actors::owner_mode::slices, "slices"}}};
};
template <> struct enum_table<actors::split_mode> {
  static constexpr std::string_view what = "split";
  static constexpr enum_names_of<actors::split_mode, 2> names{
      {{actors::split_mode::random, "random"}, {actors::split_mode::slices, "slices"}}};
};
template <> struct enum_table<actors::cull_mode> {
  static constexpr std::string_view what = "cull";
  static constexpr enum_names_of<actors::cull_mode, 3> names{{{actors::cull_mode::automatic, "auto"},
                                                              {actors::cull_mode::back, "back"},
                                                              {actors::cull_mode::none, "none"}}};
};
template <> struct enum_table<actors::lod_mode> {
  static constexpr std::string_view what = "lod";
  static constexpr enum_names_of<actors::lod_mode, 3> names{
      {{actors::lod_mode::automatic, "auto"}, {actors::lod_mode::on, "on"}, {actors::lod_mode::off, "off"}}};
};
template <> struct enum_table<actors::gossip_profile> {
  static constexpr std::string_view what = "gossip profile";
  static constexpr enum_names_of<actors::gossip_profile, 2> names{
      {{actors::gossip_profile::fast, "fast"}, {actors::gossip_profile::lan, "lan"}}};
};
template <> struct enum_table<actors::camera_mode> {
  static constexpr std::string_view what = "camera mode";
  static constexpr enum_names_of<actors::camera_mode, 2> names{
      {{actors::camera_mode::shared, "shared"}, {actors::camera_mode::own, "own"}}};
};
template <> struct enum_table<actors::image_format> {
  static constexpr std::string_view what = "image format";
  static constexpr enum_names_of<actors::image_format, 2> names{
      {{actors::image_format::jpeg, "jpeg"}, {actors::image_format::png, "png"}}};
};
template <> struct enum_table<actors::node_role> {
  static constexpr std::string_view what = "role";
  static constexpr enum_names_of<actors::node_role, 3> names{{{actors::node_role::data_server, "data-server"},
                                                              {actors::node_role::compositor, "compositor"},
                                                              {actors::node_role::agent, "agent"}}};
};

} // namespace ecove
