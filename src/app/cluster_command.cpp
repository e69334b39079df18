#include "app/cluster_command.hpp"

#include <cstdio>
#include <filesystem>
#include <iostream>

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>

#include "actors/cluster_config.hpp"
#include "app/enum_option.hpp"
#include "actors/runtime.hpp"
#include "render/image.hpp"

namespace ecove::app {
namespace {

/// The config with the command line's overrides, validated. `check_mesh`: a missing scene file is
/// reported now, before anything starts (only nodes that read it check: see node_command).
actors::cluster_config load(const config_overrides& o, bool check_mesh = true) {
  actors::cluster_config c;
  if (!o.config.empty()) c = actors::read_cluster_config(o.config);
  if (!o.mesh.empty()) c.mesh = o.mesh;
  if (o.mode) c.mode = *o.mode;
  if (o.masks) c.masks = *o.masks;
  if (o.cull) c.cull = *o.cull;
  if (o.lod) c.lod = *o.lod;
  if (o.lod_error) c.lod_error = *o.lod_error;
  o.camera_view.apply(c);
  if (o.token) c.token = *o.token;
  if (o.owners) c.owners = *o.owners;
  if (!o.out.empty()) c.out_dir = o.out;
  if (o.frames) c.frames = *o.frames;
  if (o.width) c.width = *o.width;
  if (o.height) c.height = *o.height;
  if (o.no_png) c.png = false;
  if (o.no_reference) c.reference = false;
  if (o.no_scissor) c.scissor = false;
  if (o.serve) c.serve = *o.serve;
  if (o.view_token) c.view_token = *o.view_token;
  if (o.camera) c.camera = *o.camera;
  if (o.image) c.image = *o.image;
  if (o.jpeg_quality) c.jpeg_quality = *o.jpeg_quality;
  if (o.agents) c.nodes = actors::default_nodes(*o.agents);
  else if (c.nodes.empty()) c.nodes = actors::default_nodes(4);
  actors::validate(c);
  if (check_mesh) c.resolved_mesh();
  return c;
}

} // namespace

void config_overrides::add_to(CLI::App& cmd, bool with_agents) {
  cmd.add_option("--config,-c", config, "Cluster config (TOML; every key in config/defaults.toml)");
  if (with_agents)
    cmd.add_option("--agents,-p", agents, "Agents (replaces the config's nodes with agent-1..N and ds)")
        ->check(CLI::Range(1u, 64u));
  cmd.add_option("--mesh", mesh, "scene.mesh: mesh file, a name in the mesh folder, or gaea-sphere:N");
  cmd.add_option("--frames,-n", frames, "render.frames (0: until Ctrl-C)")->check(CLI::Range(0u, 1000000u));
  add_enum_option(&cmd, "--mode", mode, "render.mode");
  add_enum_option(&cmd, "--masks", masks, "scene.masks");
  add_enum_option(&cmd, "--cull", cull, "render.cull");
  add_enum_option(&cmd, "--lod", lod, "render.lod");
  cmd.add_option("--lod-error", lod_error, "render.lod_error, pixels")->check(CLI::Range(0.0, 1000.0));
  add_enum_option(&cmd, "--token", token, "render.token");
  add_enum_option(&cmd, "--owners", owners, "scene.owners");
  cmd.add_option("--width", width, "render.width, pixels")->check(CLI::Range(1, 16384));
  cmd.add_option("--height", height, "render.height, pixels")->check(CLI::Range(1, 16384));
  camera_view.add_to(cmd);
  cmd.add_option("--out,-o", out, "output.dir: frames, diff images, stats.json");
  cmd.add_flag("--no-png", no_png, "output.png = false");
  cmd.add_flag("--no-reference", no_reference, "output.reference = false (no single-node check)");
  cmd.add_flag("--no-scissor", no_scissor, "render.scissor = false (agents draw masks over the whole frame)");
  cmd.add_option("--serve", serve, "web.serve: [HOST:]PORT for the live view in a browser (the compositor's node; "
                                   "HOST 127.0.0.1 by default, PORT 0: any free one)");
  add_enum_option(&cmd, "--camera", camera, "web.camera");
  add_enum_option(&cmd, "--image", image, "web.image");
  cmd.add_option("--jpeg-quality", jpeg_quality, "web.jpeg_quality")->check(CLI::Range(1, 100));
  cmd.add_option("--view-token", view_token, "web.token: what viewers must give (?token=)");
}

cluster_command::cluster_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("cluster", "Run a whole cluster in one process: data server, agents, buddy monitors "
                                          "and compositor as CAF actors; frames, diff images and stats.json");
  o_.add_to(*cmd_, true);
}

int cluster_command::run() const {
  try {
    const auto c = load(o_);
    // A mesh found by name (beside the config, in the mesh folder): say which file it is.
    if (const std::string where = c.resolved_mesh(); where != c.mesh)
      std::printf("ecove cluster: scene.mesh \"%s\" is %s\n", c.mesh.c_str(),
                  std::filesystem::absolute(where).lexically_normal().c_str());
    // A shorter run must not leave a longer one's frames beside its own (the compositor only
    // writes; a standby compositor joining later must not clear what this run wrote).
    if (const std::size_t n = render::remove_frame_files(c.out_dir))
      std::printf("ecove cluster: removed %zu frame images of an earlier run from %s/\n", n, c.out_dir.c_str());
    const auto r = actors::run_in_process(c);
    if (r.rc != 0) std::cerr << "ecove cluster: error: " << r.message << "\n";
    return r.rc;
  } catch (const std::exception& e) {
    std::cerr << "ecove cluster: error: " << e.what() << "\n";
    return 1;
  }
}

node_command::node_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("node", "Run one node of a cluster in this process: a gossip member and CAF actors, "
                                       "every message sealed with the cluster key (deploy/cluster.sh starts a config's nodes)");
  o_.add_to(*cmd_, false);
  cmd_->add_option("--id", id_, "The node's name (in the config, or new with --join)");
  cmd_->add_flag("--list", list_, "Print the config's node names, data server first, and exit");
  cmd_->add_flag("--list-standbys", list_standbys_, "Print the standby data servers' names (data-server nodes after the first), one per line");
  cmd_->add_flag("--list-compositor", list_compositor_, "Print the name of the node that composites (and serves a live view)");
  cmd_->add_flag("--list-nodes", list_nodes_,
                 "Print one line per node, data server first, for deploy/cluster.sh: NAME ADDRESS PORT LOCAL "
                 "SSH_HOST SSH_USER ECOVE [SSH_OPTION...], each field single-quoted for a shell (eval \"set -- $line\"); "
                 "LOCAL is 1 when ADDRESS is on one of this machine's interfaces or loopback");
  cmd_->add_flag("--key-path", key_path_, "Print where the config's cluster key is looked for, and exit");
  cmd_->add_option("--join", join_, "HOST:PORT of any member: join through it (an agent not in the config "
                                    "needs --listen; the config, if given, supplies the runtime settings)");
  cmd_->add_option("--listen", listen_, "HOST:PORT this node listens on (UDP gossip), with --join");
  cmd_->add_option("--key", key_, "The cluster key file (overrides runtime.key_file)");
}

namespace {

std::pair<std::string, std::uint16_t> host_port(const std::string& text, const char* option) {
  const auto colon = text.rfind(':');
  int port = 0;
  try {
    if (colon != std::string::npos && colon > 0) port = std::stoi(text.substr(colon + 1));
  } catch (const std::exception&) {
  }
  if (port < 1 || port > 65535)
    throw std::invalid_argument(std::string(option) + " " + text + ": expected HOST:PORT with a port 1 to 65535");
  return {text.substr(0, colon), static_cast<std::uint16_t>(port)};
}

/// Whether `ip` (dotted IPv4) is loopback or an address of one of this machine's interfaces
/// (in this network namespace).
bool is_local_address(const std::string& ip) {
  in_addr a{};
  if (::inet_pton(AF_INET, ip.c_str(), &a) != 1) return false;
  if ((ntohl(a.s_addr) >> 24) == 127) return true;
  ifaddrs* all = nullptr;
  if (::getifaddrs(&all) != 0) throw std::runtime_error("getifaddrs failed: cannot tell which nodes are local");
  bool found = false;
  for (ifaddrs* i = all; i && !found; i = i->ifa_next)
    if (i->ifa_addr && i->ifa_addr->sa_family == AF_INET)
      found = reinterpret_cast<sockaddr_in*>(i->ifa_addr)->sin_addr.s_addr == a.s_addr;
  ::freeifaddrs(all);
  return found;
}

/// `text` in single quotes, each ' as '\'' : a POSIX shell reads it back as the same bytes.
std::string shell_quoted(const std::string& text) {
  std::string out = "'";
  for (const char ch : text) out += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return out + "'";
}

void print_node_line(const actors::cluster_config& c, const actors::node_config& n) {
  std::cout << shell_quoted(n.name) << ' ' << shell_quoted(n.host) << ' ' << shell_quoted(std::to_string(n.port)) << ' '
            << shell_quoted(is_local_address(n.host) ? "1" : "0") << ' ' << shell_quoted(n.ssh_host()) << ' '
            << shell_quoted(c.ssh_user_of(n)) << ' ' << shell_quoted(c.ssh_ecove);
  for (const auto& o : c.ssh_options_of(n)) std::cout << ' ' << shell_quoted(o);
  std::cout << '\n';
}

} // namespace

int node_command::run() const {
  try {
    if (o_.config.empty() && join_.empty()) throw std::invalid_argument("--config FILE is required (or --join HOST:PORT)");
    if (!join_.empty()) host_port(join_, "--join");
    actors::cluster_config c;
    if (o_.config.empty()) {
      c.source = "(command line)";
      c.nodes.clear();
    } else {
      c = load(o_, false);
    }
    if (!key_.empty()) c.key_file = std::filesystem::absolute(key_).string();
    if (key_path_) {
      std::cout << c.resolved_key_file() << "\n";
      return 0;
    }
    if (!id_.empty())
      if (const std::string bad = actors::node_name_error(id_); !bad.empty())
        throw std::invalid_argument("--id: the name " + bad);
    if (!join_.empty() && !id_.empty()) {
      bool known = false;
      for (const auto& n : c.nodes) known |= n.name == id_;
      if (!known) {
        if (listen_.empty()) throw std::invalid_argument("--listen HOST:PORT is required for a node not in the config");
        const auto [host, port] = host_port(listen_, "--listen");
        c.nodes.push_back({id_, {actors::node_role::agent}, host, port});
      }
    }
    if (list_nodes_) {
      print_node_line(c, c.data_server());
      for (const auto* n : c.standby_data_servers()) print_node_line(c, *n);
      for (const auto& n : c.nodes)
        if (!n.has(actors::node_role::data_server)) print_node_line(c, n);
      return 0;
    }
    if (list_) {
      std::cout << c.data_server().name << "\n";
      for (const auto* n : c.standby_data_servers()) std::cout << n->name << "\n";
      for (const auto& n : c.nodes)
        if (!n.has(actors::node_role::data_server)) std::cout << n.name << "\n";
      return 0;
    }
    if (list_standbys_) {
      for (const auto* n : c.standby_data_servers()) std::cout << n->name << "\n";
      return 0;
    }
    if (list_compositor_) {
      std::cout << (c.compositor() ? c.compositor()->name : c.data_server().name) << "\n";
      return 0;
    }
    if (id_.empty()) throw std::invalid_argument("--id NAME is required (or --list)");
    // The view is served where frames are composited; web.serve in a shared config is for that node only.
    if (o_.serve && !c.node(id_).has(actors::node_role::compositor))
      throw std::invalid_argument("--serve: node " + id_ + " does not composite (" +
                                  (c.compositor() ? c.compositor()->name : c.data_server().name) + " does; serve the view there)");
    // Only the data server reads the scene file, and a compositor that renders the reference:
    // an agent's host needs no copy of the mesh, nor a standby data server's (it fetches the
    // primary's when it has none).
    if (!o_.config.empty()) {
      const auto& me = c.node(id_);
      const bool standby = me.has(actors::node_role::data_server) && &me != &c.data_server();
      if ((me.has(actors::node_role::data_server) && !standby) || (me.has(actors::node_role::compositor) && c.reference))
        c.as_seen_by(me).resolved_mesh();
    }
    actors::run_node_and_exit(c, id_, "ecove node", join_.empty() ? std::nullopt : std::optional<std::string>(join_));
  } catch (const std::exception& e) {
    std::cerr << "ecove node: error: " << e.what() << "\n";
    return 1;
  }
}

} // namespace ecove::app
