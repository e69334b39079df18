#pragma once
/// A cluster described in TOML (config/defaults.toml documents every key): the scene, how it is
/// rendered, where the output goes, the runtime's knobs and the nodes. CAF-free.

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "actors/modes.hpp"
#include "geometry/build_clusters.hpp"
#include "geometry/complement_mask.hpp"
#include "render/camera.hpp"

namespace ecove::actors {

/// Bad configuration: the message names the file, the line where known, and the key.
class config_error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct node_config {
  std::string name;
  std::vector<node_role> roles;
  /// The node's IPv4 address, dotted. A config file may give a host name: it is resolved
  /// (getaddrinfo, IPv4, first answer) where the file is read, and kept in host_name.
  std::string host = "127.0.0.1";
  std::uint16_t port = 0;
  std::string host_name;                               ///< host as the file wrote it (ssh goes there); "" = host
  std::optional<std::string> ssh_user;                 ///< overrides [ssh].user for this node
  std::optional<std::vector<std::string>> ssh_options; ///< overrides [ssh].options for this node
  /// Where this node's host keeps the scene's mesh, in place of scene.mesh (resolved the same
  /// way). A standby data server with no file there fetches the primary's (mesh_fetch.hpp).
  std::optional<std::string> mesh;
  bool has(node_role role) const;
  const std::string& ssh_host() const { return host_name.empty() ? host : host_name; }
};

struct cluster_config {
  std::string source = "(built-in defaults)"; ///< the file it came from

  // [scene]
  std::string mesh = "bunny.ply"; ///< file (relative to the config file, else in the mesh folder) or gaea-sphere:N
  std::string schema = "gaea-3";
  owner_mode owners = owner_mode::camp;
  mask_mode masks = mask_mode::complement;
  double mask_tolerance = 0.005;  ///< flattened: of the bounding diagonal
  double mask_budget = 0.15;      ///< complement: triangles per agent, fraction of its own faces, > 0 (docs/large_meshes.md)
  double mask_error = 1.0;        ///< complement: simplifier's error bound, pixels at the run's resolution and home view (mask_simplification_of)
  /// complement: a mesh of at most this many faces keeps exact masks: simplifying them saves
  /// under a millisecond of an agent's frame on one llvmpipe thread (blade.off, 16,222 faces,
  /// P = 4: 3.1-3.3 ms exact against 2.2-2.7 ms), and costs accuracy.
  std::uint64_t mask_exact_faces = 20000;
  geometry::mask_simplifier mask_simplifier = geometry::mask_simplifier::meshopt; ///< complement

  // [render]
  render_mode mode = render_mode::jigsaw;
  split_mode split = split_mode::random; ///< classic
  int width = 640, height = 480;
  // The camera (render/camera.hpp's orbit): frame f of N is seen from yaw + 360 f / N.
  double yaw = 0.0;            ///< degrees about the up axis, of the first frame
  double pitch = 20.0;         ///< degrees of elevation towards the up axis
  double distance = 0.0;       ///< eye to the scene's centre, in bounding radii; 0: zoom to fit (view_distance())
  double fov = 40.0;           ///< vertical field of view, degrees
  render::up_axis up = render::up_axis::pos_y;
  std::uint64_t frames = 36;     ///< 0: until stopped (a signal), with no frame PNGs
  token_mode token = token_mode::overlap;
  bool scissor = true;           ///< jigsaw agents draw only inside their own faces' screen rectangle
  cull_mode cull = cull_mode::automatic;
  bool depth_cull = false;       ///< jigsaw: skip mask clusters behind the agent's own surface (coarse depth test)
  bool occlusion = true;         ///< occlusion culling of clusters in two passes (no pixel changes; issue 27)
  lod_mode lod = lod_mode::automatic; ///< level of detail for the own triangles (issue 27)
  double lod_error = 0.25;       ///< pixels: the most a level's error may project to (0: full detail; docs/lod.md)
  geometry::cluster_builder clusters = geometry::cluster_builder::grid; ///< how agents group triangles for culling

  // [output]
  std::string out_dir = "out/cluster";
  bool png = true;       ///< write frame PNGs
  bool reference = true; ///< compositor renders the single-node reference: diff images, mismatch counts

  // [runtime]
  unsigned threads = 2;            ///< CAF scheduler threads per process
  unsigned window = 2;             ///< frames in flight (viewpoints dispatched ahead)
  unsigned tokens = 1;             ///< frames going round the ring at once (token_logic); > window gains nothing
  bool rebalance = true;           ///< after a takeover, re-plan the owner sets with CAMP
  double frame_timeout = 10.0;     ///< s: a frame still incomplete after this (+ 5 us a triangle of the busiest agent) fails the run
  double startup_timeout = 60.0;   ///< s: to connect to the data server and complete the ring (from the last transfer progress once it formed)
  unsigned heartbeat_interval = 100; ///< ms: a sealed link idle this long sends a keepalive (0: none, no silence check)
  unsigned connection_timeout = 500; ///< ms: the least silence before a link counts as lost (security::silence_for)
  gossip_profile gossip = gossip_profile::fast;
  /// Agents link to their next agent and the compositor directly (peer_links.hpp); false: every
  /// message between them is relayed through the data server's node, as over a star.
  bool direct_links = true;
  /// The cluster key sealing every message between nodes (ecove keygen --out F). Relative paths
  /// are against the config file's folder; empty: "cluster.key" there. resolved_key_file().
  std::string key_file;
  std::vector<std::string> accept_key_files; ///< older keys still accepted while a rotation rolls out
  /// Where a standby data server keeps the meshes it fetched from a primary (mesh_fetch.hpp).
  /// Relative paths are against the config file's folder; empty: $XDG_CACHE_HOME/ecove/meshes,
  /// else $HOME/.cache/ecove/meshes.
  std::string cache_dir;

  // [web] (the live view, served by the compositor's node: web/web_view.hpp)
  std::string serve;             ///< "[HOST:]PORT" to serve it on ("" : no view); HOST defaults to 127.0.0.1
  camera_mode camera = camera_mode::shared;
  image_format image = image_format::jpeg; ///< what a viewer gets until it asks for the other
  int jpeg_quality = 80;         ///< 1..100
  std::string view_token;        ///< web.token: viewers must give it (?token=); required (made up if empty) off loopback
  unsigned max_viewers = 16;     ///< further viewers are turned away
  /// Frames in flight while a live view is on (read by the data server, in place of
  /// runtime.window): a viewer's input waits behind at most this many dispatched frames.
  unsigned live_window = 1;

  // [ssh] (deploy/cluster.sh starts a node whose host is not this machine over ssh)
  std::string ssh_user;                 ///< "" : ssh's own default (the local user, or ssh_config's User)
  std::vector<std::string> ssh_options; ///< arguments given to ssh before the destination
  std::string ssh_ecove;                ///< the ecove binary on remote hosts; "" : the same path as here

  // [faults] (fault injection, for tests of failure handling)
  std::vector<std::string> silent_agents; ///< these agents render every frame and never send it

  std::vector<node_config> nodes;

  /// The camera's distance: `distance`, or with 0 the zoom to fit at the run's field of view and
  /// aspect (render::fit_distance: the whole bounding sphere in view, 3% free at each edge).
  double view_distance() const {
    return distance > 0.0 ? distance : render::fit_distance(fov, double(width) / double(height));
  }
  render::orbit_lens lens() const { return {fov, up}; }

  std::vector<const node_config*> agents() const;
  const node_config& data_server() const; ///< the primary: the first node with the data-server role
  /// The data-server nodes after the first, in config order: standbys (issue 16).
  std::vector<const node_config*> standby_data_servers() const;
  /// The compositor nodes after the first, in config order: standbys (issue 16).
  std::vector<const node_config*> standby_compositors() const;
  const node_config* compositor() const; ///< nullptr: the data server's node composites
  const node_config& node(const std::string& name) const; ///< config_error naming the known nodes
  /// This config as node `n` reads the scene: scene.mesh replaced by the node's own mesh path.
  cluster_config as_seen_by(const node_config& n) const;
  /// The mesh as load_mesh_source takes it (path resolved against the config file's folder,
  /// then the mesh folder); config_error when no such file.
  std::string resolved_mesh() const;
  /// The node's ssh user and options: its own ssh_user / ssh_options, else [ssh]'s.
  const std::string& ssh_user_of(const node_config& n) const { return n.ssh_user ? *n.ssh_user : ssh_user; }
  const std::vector<std::string>& ssh_options_of(const node_config& n) const {
    return n.ssh_options ? *n.ssh_options : ssh_options;
  }
  /// runtime.key_file (or accept_key_files[i]) against the config file's folder.
  std::string resolved_key_file(const std::string& file = "") const;
};

/// Where the live view listens (web.serve, --serve): "[HOST:]PORT", HOST a dotted IPv4 address
/// or "localhost" (default 127.0.0.1), PORT 0..65535 (0: any free port, printed when it listens).
struct serve_address {
  std::string host = "127.0.0.1";
  std::uint16_t port = 0;
  bool loopback() const { return host.rfind("127.", 0) == 0; }
};
/// config_error-free parse: empty when `text` is an address as above, else what is wrong.
std::string serve_address_error(const std::string& text);
/// The address of `text`; std::invalid_argument (serve_address_error's text) when it is not one.
serve_address parse_serve_address(const std::string& text);

/// n agents named agent-1..agent-n, one data server + compositor "ds", loopback ports from
/// base_port: the embedded default.
std::vector<node_config> default_nodes(unsigned agents, std::uint16_t base_port = 4700);

cluster_config parse_cluster_config(const std::string& text, const std::string& source);
cluster_config read_cluster_config(const std::string& path);

/// Checks ranges and cross-field rules (also after command-line overrides).
void validate(const cluster_config& c);

/// Node names are 1 to 64 ASCII letters, digits, '.', '_' or '-' (they appear in logs, file
/// names, JSON and on the wire). Empty when `name` is one, else what is wrong, quoting it
/// printably ("\"a\\xff\" has a byte other than ...").
std::string node_name_error(const std::string& name);

/// A host as a config may give it (a dotted IPv4 address, or a name that resolves to one) as a
/// dotted IPv4 address; config_error naming `at` and `key` when it is neither.
std::string resolve_host(const std::string& host, const std::string& at, const std::string& key);

/// `text` with every byte outside printable ASCII written as \xNN (for logs and errors).
std::string printable(const std::string& text);

} // namespace ecove::actors
