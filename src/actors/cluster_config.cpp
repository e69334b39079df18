#include "actors/cluster_config.hpp"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <arpa/inet.h>
#include <netdb.h>
#include <sys/socket.h>

#include <toml++/toml.h>

#include "geometry/code_book.hpp"

#include "geometry/mesh_dir.hpp"
#include "geometry/mesh_source.hpp"

namespace ecove::actors {
namespace {

std::string where(const std::string& source, const toml::node& n) {
  const auto& s = n.source();
  return s.begin.line ? source + ":" + std::to_string(s.begin.line) : source;
}

[[noreturn]] void fail(const std::string& at, const std::string& key, const std::string& what) {
  throw config_error(at + ": " + key + ": " + what);
}

// While a file is parsed: "file:line" of each key read ("scene.masks"), so that value checks
// (validate) name the line too. Null otherwise (overrides from the command line have no line).
thread_local std::map<std::string, std::string>* key_places = nullptr;

template <class E> E enum_value(const std::string& at, const std::string& key, const std::string& v) {
  if (auto e = find_enum<E>(v)) return *e;
  fail(at, key, "expected " + enum_choices<E>() + ", got \"" + printable(v) + "\"");
}

/// ssh users and options go on an ssh command line (deploy/cluster.sh): printable ASCII only,
/// and a user cannot start with '-' (ssh would read it as an option). Empty: fine.
std::string ssh_user_error(const std::string& u) {
  if (u.size() > 64) return "expected a user name of at most 64 characters";
  if (!u.empty() && u[0] == '-') return "expected a user name, not \"" + printable(u) + "\" (starts with '-')";
  for (const char ch : u)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '_' && ch != '-')
      return "expected a user name of ASCII letters, digits, '.', '_' or '-', not \"" + printable(u) + "\"";
  return {};
}

std::string ssh_options_error(const std::vector<std::string>& options) {
  if (options.size() > 64) return "expected at most 64 arguments";
  for (const auto& o : options) {
    if (o.empty()) return "expected non-empty arguments (an empty one would be the destination to ssh)";
    for (const unsigned char ch : o)
      if (ch < 0x20 || ch >= 0x7f) return "expected printable ASCII arguments, not \"" + printable(o) + "\"";
  }
  return {};
}

/// Reads each known key of one table with its type, rejecting unknown keys.
class table_reader {
public:
  table_reader(const toml::table& t, std::string name, const std::string& source)
      : t_(t), name_(std::move(name)), source_(source) {}
  ~table_reader() noexcept(false) {
    if (std::uncaught_exceptions()) return;
    for (const auto& [k, v] : t_)
      if (!seen_.count(std::string(k.str())))
        fail(where(source_, v), name_ + "." + std::string(k.str()), "unknown key (see config/defaults.toml)");
  }

  void get(const char* key, std::string& out) {
    if (auto* n = find(key)) {
      if (!n->is_string()) fail(where(source_, *n), full(key), "expected a string");
      out = n->as_string()->get();
    }
  }
  void get(const char* key, bool& out) {
    if (auto* n = find(key)) {
      if (!n->is_boolean()) fail(where(source_, *n), full(key), "expected true or false");
      out = n->as_boolean()->get();
    }
  }
  void get(const char* key, double& out) {
    if (auto* n = find(key)) {
      if (n->is_integer()) out = double(n->as_integer()->get());
      else if (n->is_floating_point()) out = n->as_floating_point()->get();
      else fail(where(source_, *n), full(key), "expected a number");
    }
  }
  template <class Int> void get_int(const char* key, Int& out, long long lo, long long hi) {
    if (auto* n = find(key)) {
      if (!n->is_integer()) fail(where(source_, *n), full(key), "expected an integer");
      const long long v = n->as_integer()->get();
      if (v < lo || v > hi)
        fail(where(source_, *n), full(key), "expected " + std::to_string(lo) + " to " + std::to_string(hi) + ", got " +
                                                 std::to_string(v));
      out = static_cast<Int>(v);
    }
  }
  /// One of E's names (enum_names.hpp), refused with the line and the choices otherwise.
  template <class E> void get_enum(const char* key, E& out) {
    if (auto* n = find(key)) {
      if (!n->is_string()) fail(where(source_, *n), full(key), "expected a string: " + enum_choices<E>());
      out = enum_value<E>(where(source_, *n), full(key), n->as_string()->get());
    }
  }
  /// [[node]].roles: an array of role names, for the node called `node`.
  void get_roles(const std::string& node, std::vector<node_role>& out) {
    const std::string key = "node \"" + node + "\".roles";
    if (auto* n = find("roles")) {
      if (!n->is_array()) fail(where(source_, *n), key, "expected an array of strings: " + enum_choices<node_role>());
      out.clear();
      for (const auto& e : *n->as_array()) {
        if (!e.is_string()) fail(where(source_, e), key, "expected an array of strings: " + enum_choices<node_role>());
        out.push_back(enum_value<node_role>(where(source_, e), key, e.as_string()->get()));
      }
    }
  }
  void get(const char* key, std::vector<std::string>& out) {
    if (auto* n = find(key)) {
      if (!n->is_array()) fail(where(source_, *n), full(key), "expected an array of strings");
      out.clear();
      for (const auto& e : *n->as_array()) {
        if (!e.is_string()) fail(where(source_, e), full(key), "expected an array of strings");
        out.push_back(e.as_string()->get());
      }
    }
  }
  /// A string or string array that `check` accepts (empty result), else refused with its line
  /// under the name `shown`.
  template <class T, class Check> bool get_checked(const char* key, T& out, const std::string& shown, Check check) {
    const toml::node* n = t_.get(key);
    if (!n) {
      seen_.insert(key);
      return false;
    }
    try {
      get(key, out);
    } catch (const config_error& e) {
      // The type error, under the shown name.
      const std::string what = e.what();
      fail(where(source_, *n), shown, what.substr(what.rfind(": ") + 2));
    }
    if (const std::string e = check(out); !e.empty()) fail(where(source_, *n), shown, e);
    return true;
  }
  const toml::node* find(const char* key) {
    seen_.insert(key);
    const toml::node* n = t_.get(key);
    if (n && key_places && name_ != "node") (*key_places)[full(key)] = where(source_, *n);
    return n;
  }
  std::string full(const char* key) const { return name_ + "." + key; }

private:
  const toml::table& t_;
  std::string name_;
  const std::string& source_;
  std::set<std::string> seen_;
};

} // namespace

bool node_config::has(node_role role) const {
  for (const auto& r : roles)
    if (r == role) return true;
  return false;
}

std::vector<const node_config*> cluster_config::agents() const {
  std::vector<const node_config*> out;
  for (const auto& n : nodes)
    if (n.has(node_role::agent)) out.push_back(&n);
  return out;
}

const node_config& cluster_config::data_server() const {
  for (const auto& n : nodes)
    if (n.has(node_role::data_server)) return n;
  throw config_error(source + ": node: no node has the role \"data-server\"");
}

std::vector<const node_config*> cluster_config::standby_data_servers() const {
  std::vector<const node_config*> out;
  for (const auto& n : nodes)
    if (n.has(node_role::data_server) && &n != &data_server()) out.push_back(&n);
  return out;
}

std::vector<const node_config*> cluster_config::standby_compositors() const {
  std::vector<const node_config*> out;
  bool first = true;
  for (const auto& n : nodes)
    if (n.has(node_role::compositor)) {
      if (!first) out.push_back(&n);
      first = false;
    }
  return out;
}

const node_config* cluster_config::compositor() const {
  for (const auto& n : nodes) // the first compositor (standbys come after it)
    if (n.has(node_role::compositor)) return n.has(node_role::data_server) ? nullptr : &n;
  return nullptr;
}

const node_config& cluster_config::node(const std::string& name) const {
  std::string known;
  for (const auto& n : nodes) {
    if (n.name == name) return n;
    known += (known.empty() ? "" : ", ") + n.name;
  }
  throw config_error(source + ": no node named \"" + name + "\" (nodes: " + known + ")");
}

cluster_config cluster_config::as_seen_by(const node_config& n) const {
  cluster_config c = *this;
  if (n.mesh) c.mesh = *n.mesh;
  return c;
}

std::string cluster_config::resolved_mesh() const {
  namespace fs = std::filesystem;
  if (geometry::is_built_mesh(mesh)) return mesh;
  std::error_code ec;
  const fs::path p(mesh);
  if (p.is_absolute() && fs::is_regular_file(p, ec)) return mesh;
  if (source.front() != '(') {
    const fs::path beside = fs::path(source).parent_path() / p;
    if (fs::is_regular_file(beside, ec)) return beside.string();
  }
  if (fs::is_regular_file(p, ec)) return mesh;
  if (auto found = geometry::find_mesh(mesh)) return found->string();
  throw config_error(source + ": scene.mesh: no file \"" + mesh +
                     "\" (looked beside the config file, in the working folder and in the mesh folder: "
                     "ECOVE_MESH_DIR, ../shared/meshes, data/meshes)");
}

std::string cluster_config::resolved_key_file(const std::string& file) const {
  namespace fs = std::filesystem;
  const fs::path p(file.empty() ? (key_file.empty() ? "cluster.key" : key_file) : file);
  if (p.is_absolute() || source.front() == '(') return p.string();
  return (fs::path(source).parent_path() / p).string();
}

serve_address parse_serve_address(const std::string& text) {
  serve_address a;
  const auto colon = text.rfind(':');
  const std::string port = colon == std::string::npos ? text : text.substr(colon + 1);
  if (colon != std::string::npos) a.host = text.substr(0, colon);
  const auto expected = [&](const std::string& what) {
    return std::invalid_argument("\"" + printable(text) + "\": " + what + " (expected [HOST:]PORT, e.g. 8080 or 0.0.0.0:8080)");
  };
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos || std::stoul(port) > 65535)
    throw expected("the port is not a number 0 to 65535");
  a.port = static_cast<std::uint16_t>(std::stoul(port));
  if (a.host == "localhost") a.host = "127.0.0.1";
  in_addr ip{};
  if (::inet_pton(AF_INET, a.host.c_str(), &ip) != 1) throw expected("the host is not a dotted IPv4 address or localhost");
  return a;
}

std::string serve_address_error(const std::string& text) {
  try {
    parse_serve_address(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return {};
}

std::vector<node_config> default_nodes(unsigned agents, std::uint16_t base_port) {
  std::vector<node_config> out;
  out.push_back({"ds", {node_role::data_server, node_role::compositor}, "127.0.0.1", base_port});
  for (unsigned a = 1; a <= agents; ++a)
    out.push_back({"agent-" + std::to_string(a), {node_role::agent}, "127.0.0.1", static_cast<std::uint16_t>(base_port + a)});
  return out;
}

void validate(const cluster_config& c) {
  const std::string& at = c.source;
  // file:line where the file gave the key, else the file.
  const auto at_of = [&](const std::string& key) {
    if (key_places)
      if (auto it = key_places->find(key); it != key_places->end()) return it->second;
    return at;
  };
  const auto bad = [&](const std::string& key, const std::string& what) { fail(at_of(key), key, what); };
  try {
    geometry::gaea_schema::parse(c.schema);
  } catch (const std::invalid_argument& e) {
    bad("scene.schema", e.what());
  }
  if (!(c.mask_budget > 0.0 && c.mask_budget <= 1e6))
    bad("scene.mask_budget", "expected a fraction of the own triangles above 0 (0.1: a tenth)");
  if (!(c.mask_error >= 0.0 && c.mask_error <= 1000.0)) bad("scene.mask_error", "expected 0 <= e <= 1000 pixels");
  if (!(c.lod_error >= 0.0 && c.lod_error <= 1000.0)) bad("render.lod_error", "expected 0 <= e <= 1000 pixels (0: full detail)");
  if (!(c.mask_tolerance >= 0.0 && c.mask_tolerance < 1.0)) bad("scene.mask_tolerance", "expected 0 <= t < 1");
  if (!(c.pitch >= -89.0 && c.pitch <= 89.0)) bad("render.pitch", "expected degrees in [-89, 89]");
  if (!(std::abs(c.yaw) <= 1e9)) bad("render.yaw", "expected a finite angle in degrees (within 1e9)");
  if (!(c.fov >= render::min_fov && c.fov <= render::max_fov)) bad("render.fov", "expected degrees in [5, 120]");
  if (!(c.distance == 0.0 || (c.distance >= 0.5 && c.distance <= 100.0)))
    bad("render.distance", "expected radii in [0.5, 100], or 0 to zoom to fit");
  if (!c.serve.empty())
    if (const std::string e = serve_address_error(c.serve); !e.empty()) bad("web.serve", e);
  if (!(c.jpeg_quality >= 1 && c.jpeg_quality <= 100)) bad("web.jpeg_quality", "expected 1 to 100");
  for (const unsigned char ch : c.view_token)
    if (!std::isalnum(ch) && ch != '-' && ch != '_') {
      bad("web.token", "expected letters, digits, '-' and '_' only (it goes in a URL)");
      break;
    }
  // Bounded: durations become integer nanoseconds (inf or 1e308 overflowed the cast).
  if (!(c.frame_timeout > 0.0 && c.frame_timeout <= 86400.0)) bad("runtime.frame_timeout", "expected seconds in (0, 86400]");
  if (!(c.startup_timeout > 0.0 && c.startup_timeout <= 86400.0))
    bad("runtime.startup_timeout", "expected seconds in (0, 86400]");
  if (c.heartbeat_interval && c.connection_timeout <= c.heartbeat_interval)
    bad("runtime.connection_timeout", "expected more than runtime.heartbeat_interval");
  std::set<std::string> names;
  std::set<std::pair<std::string, std::uint16_t>> ports;
  unsigned servers = 0, compositors = 0, agents = 0;
  for (const auto& n : c.nodes) {
    if (const std::string e = node_name_error(n.name); !e.empty()) bad("node.name", "the name " + e);
    if (!names.insert(n.name).second) bad("node.name", "\"" + n.name + "\" appears twice");
    if (n.port == 0) fail(at, "node \"" + n.name + "\".port", "expected a port 1 to 65535");
    in_addr ipv4{};
    const bool nul = n.host.find('\0') != std::string::npos; // inet_pton would stop there
    if (nul || (n.host != "localhost" && ::inet_pton(AF_INET, n.host.c_str(), &ipv4) != 1))
      fail(at, "node \"" + n.name + "\".host",
           "expected a dotted IPv4 address or localhost, not \"" + printable(n.host) +
               "\" (the gossip overlay names nodes by IPv4 address)");
    if (!ports.insert({n.host, n.port}).second)
      fail(at, "node \"" + n.name + "\".port", n.host + ":" + std::to_string(n.port) + " is given to two nodes");
    if (n.roles.empty()) fail(at, "node \"" + n.name + "\".roles", "expected at least one role");
    servers += n.has(node_role::data_server);
    compositors += n.has(node_role::compositor);
    agents += n.has(node_role::agent);
    if (n.has(node_role::agent) && n.roles.size() > 1)
      fail(at, "node \"" + n.name + "\".roles", "an agent node renders and nothing else");
  }
  for (const auto& s : c.silent_agents)
    if (!names.count(s)) bad("faults.silent_agents", "no node named \"" + s + "\"");
  if (servers < 1) bad("node.roles", "expected one \"data-server\" (and, after it, standbys), found none");
  // Standbys (issue 16): a data-server node after the first keeps the primary's state and takes
  // over on its loss; it serves nothing else (a compositor there would die with no successor).
  bool first = true;
  for (const auto& n : c.nodes) {
    if (!n.has(node_role::data_server)) continue;
    if (!first && n.roles.size() > 1)
      fail(at, "node \"" + n.name + "\".roles", "a standby data server (a \"data-server\" after the first) has no other role");
    first = false;
  }
  if (compositors < 1) bad("node.roles", "expected one \"compositor\" (and, after it, standbys), found none");
  for (const auto* n : c.standby_compositors())
    if (n->roles.size() > 1)
      fail(at, "node \"" + n->name + "\".roles", "a standby compositor (a \"compositor\" after the first) has no other role");
  if (agents < 1 || agents > 64) bad("node.roles", "expected 1 to 64 agents, found " + std::to_string(agents));
}

cluster_config parse_cluster_config(const std::string& text, const std::string& source) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw config_error(source + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description()));
  }
  cluster_config c;
  c.source = source;
  std::map<std::string, std::string> places;
  key_places = &places;
  struct reset {
    ~reset() { key_places = nullptr; }
  } reset_places;
  bool saw_nodes = false;
  unsigned agents_shorthand = 0;
  {
    table_reader top(root, "(top level)", source);
    for (const char* section : {"scene", "render", "output", "runtime", "ssh", "web"}) {
      const toml::node* n = top.find(section);
      if (n && !n->is_table()) fail(where(source, *n), section, "expected a table [" + std::string(section) + "]");
    }
    if (auto* n = root.get("scene")) {
      table_reader r(*n->as_table(), "scene", source);
      r.get("mesh", c.mesh);
      r.get("schema", c.schema);
      r.get_enum("owners", c.owners);
      r.get_enum("masks", c.masks);
      r.get("mask_tolerance", c.mask_tolerance);
      r.get("mask_budget", c.mask_budget);
      r.get("mask_error", c.mask_error);
      r.get_int("mask_exact_faces", c.mask_exact_faces, 0, std::int64_t{1} << 40);
      r.get_enum("mask_simplifier", c.mask_simplifier);
    }
    if (auto* n = root.get("render")) {
      table_reader r(*n->as_table(), "render", source);
      r.get_enum("mode", c.mode);
      r.get_enum("split", c.split);
      r.get_int("width", c.width, 1, 16384);
      r.get_int("height", c.height, 1, 16384);
      r.get("yaw", c.yaw);
      r.get("pitch", c.pitch);
      r.get("distance", c.distance);
      r.get("fov", c.fov);
      r.get_enum("up", c.up);
      r.get_int("frames", c.frames, 0, 1000000);
      r.get_enum("token", c.token);
      r.get("scissor", c.scissor);
      r.get_enum("cull", c.cull);
      r.get("depth_cull", c.depth_cull);
      r.get("occlusion", c.occlusion);
      r.get_enum("lod", c.lod);
      r.get("lod_error", c.lod_error);
      r.get_enum("clusters", c.clusters);
    }
    if (auto* n = root.get("output")) {
      table_reader r(*n->as_table(), "output", source);
      r.get("dir", c.out_dir);
      r.get("png", c.png);
      r.get("reference", c.reference);
    }
    if (auto* n = root.get("runtime")) {
      table_reader r(*n->as_table(), "runtime", source);
      r.get_int("threads", c.threads, 1, 256);
      r.get_int("window", c.window, 1, 64);
      r.get_int("tokens", c.tokens, 1, 64);
      r.get("rebalance", c.rebalance);
      r.get("frame_timeout", c.frame_timeout);
      r.get("startup_timeout", c.startup_timeout);
      r.get_int("heartbeat_interval", c.heartbeat_interval, 0, 600000);
      r.get_int("connection_timeout", c.connection_timeout, 0, 600000);
      r.get_enum("gossip", c.gossip);
      r.get("direct_links", c.direct_links);
      r.get("key_file", c.key_file);
      r.get("accept_key_files", c.accept_key_files);
      r.get("cache_dir", c.cache_dir);
    }
    if (auto* n = root.get("web")) {
      table_reader r(*n->as_table(), "web", source);
      r.get("serve", c.serve);
      r.get_enum("camera", c.camera);
      r.get_enum("image", c.image);
      r.get_int("jpeg_quality", c.jpeg_quality, 1, 100);
      r.get("token", c.view_token);
      r.get_int("max_viewers", c.max_viewers, 1, 256);
      r.get_int("window", c.live_window, 1, 64);
    }
    if (auto* n = root.get("ssh")) {
      table_reader r(*n->as_table(), "ssh", source);
      r.get_checked("user", c.ssh_user, "ssh.user", ssh_user_error);
      r.get_checked("options", c.ssh_options, "ssh.options", ssh_options_error);
      r.get_checked("ecove", c.ssh_ecove, "ssh.ecove", [](const std::string& p) -> std::string {
        if (p.empty()) return {};
        if (p[0] != '/') return "expected an absolute path (on the remote hosts), not \"" + printable(p) + "\"";
        for (const unsigned char ch : p)
          if (ch < 0x20 || ch >= 0x7f) return "expected a path of printable ASCII, not \"" + printable(p) + "\"";
        return {};
      });
    }
    if (auto* n = top.find("faults")) {
      if (!n->is_table()) fail(where(source, *n), "faults", "expected a table [faults]");
      table_reader r(*n->as_table(), "faults", source);
      r.get("silent_agents", c.silent_agents);
    }
    if (const toml::node* n = top.find("agents")) {
      if (!n->is_integer() || n->as_integer()->get() < 1 || n->as_integer()->get() > 64)
        fail(where(source, *n), "agents", "expected an integer 1 to 64 (shorthand for the default nodes)");
      agents_shorthand = static_cast<unsigned>(n->as_integer()->get());
    }
    if (const toml::node* n = top.find("node")) {
      saw_nodes = true;
      if (!n->is_array_of_tables()) fail(where(source, *n), "node", "expected [[node]] tables");
      for (const auto& e : *n->as_array()) {
        node_config nc;
        table_reader r(*e.as_table(), "node", source);
        r.get("name", nc.name);
        r.get_roles(printable(nc.name), nc.roles);
        const std::string shown = "node \"" + printable(nc.name) + "\"";
        if (const toml::node* h = r.find("host")) {
          r.get("host", nc.host);
          nc.host_name = nc.host;
          nc.host = resolve_host(nc.host, where(source, *h), shown + ".host");
        }
        r.get_int("port", nc.port, 1, 65535);
        std::string user;
        if (r.get_checked("ssh_user", user, shown + ".ssh_user", ssh_user_error)) nc.ssh_user = user;
        std::vector<std::string> options;
        if (r.get_checked("ssh_options", options, shown + ".ssh_options", ssh_options_error)) nc.ssh_options = options;
        if (const toml::node* m = r.find("mesh")) {
          if (!m->is_string() || m->as_string()->get().empty())
            fail(where(source, *m), shown + ".mesh", "expected a non-empty string (a path on the node's host)");
          nc.mesh = m->as_string()->get();
        }
        c.nodes.push_back(std::move(nc));
      }
    }
  }
  if (saw_nodes && agents_shorthand) fail(source, "agents", "give either agents = N or [[node]] tables, not both");
  if (!saw_nodes) c.nodes = default_nodes(agents_shorthand ? agents_shorthand : 4);
  validate(c);
  return c;
}

cluster_config read_cluster_config(const std::string& path) {
  // A folder reads as an empty stream and a FIFO blocks: only a regular file of at most 1 MiB.
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (std::filesystem::is_directory(st)) throw config_error(path + ": is a directory, expected a TOML config file");
  if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    throw config_error(path + ": not a regular file, expected a TOML config file");
  if (std::filesystem::is_regular_file(st) && std::filesystem::file_size(path, ec) > (1u << 20))
    throw config_error(path + ": larger than 1 MiB, not a config file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw config_error(path + ": cannot read the config file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_cluster_config(text.str(), path);
}

std::string resolve_host(const std::string& host, const std::string& at, const std::string& key) {
  const std::string why = " (the gossip overlay names nodes by IPv4 address)";
  if (host.find('\0') != std::string::npos) // inet_pton and getaddrinfo would stop there
    fail(at, key, "expected a dotted IPv4 address or a host name, not \"" + printable(host) + "\"" + why);
  in_addr ipv4{};
  if (::inet_pton(AF_INET, host.c_str(), &ipv4) == 1) return host;
  // A host name (RFC 1123 letters, digits, '-' and '.'), so that nothing else is sent to DNS.
  bool name = !host.empty() && host.size() <= 253 && host.front() != '-' && host.front() != '.';
  for (const char ch : host) name = name && (std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '.');
  if (!name) fail(at, key, "expected a dotted IPv4 address or a host name, not \"" + printable(host) + "\"" + why);
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (const int e = ::getaddrinfo(host.c_str(), nullptr, &hints, &found); e != 0 || !found)
    fail(at, key, "cannot resolve \"" + host + "\" to an IPv4 address: " + (e ? ::gai_strerror(e) : "no address") + why);
  char text[INET_ADDRSTRLEN] = "";
  ::inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(found->ai_addr)->sin_addr, text, sizeof text);
  ::freeaddrinfo(found);
  return text;
}

std::string printable(const std::string& text) {
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (const unsigned char ch : text) {
    if (ch >= 0x20 && ch < 0x7f && ch != '\\') {
      out += static_cast<char>(ch);
    } else {
      out += "\\x";
      out += hex[ch >> 4];
      out += hex[ch & 15];
    }
  }
  return out;
}

std::string node_name_error(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name.size() > 64) return "\"" + printable(name.substr(0, 64)) + "...\" is longer than 64 characters";
  for (const char ch : name)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '_' && ch != '-')
      return "\"" + printable(name) + "\" has a character other than ASCII letters, digits, '.', '_' or '-'";
  return {};
}

} // namespace ecove::actors
