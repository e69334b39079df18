#pragma once
/// `ecove partition`: EMP on one mesh, the thesis's density table, fragments, timings.

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "geometry/code_book.hpp"
#include "geometry/group_polygons.hpp"

namespace ecove::app {

/// --color-by: what the --colored-mesh's colors tell apart.
enum class color_by { fragment, code };

} // namespace ecove::app

template <> struct ecove::enum_table<ecove::app::color_by> {
  static constexpr std::string_view what = "color-by";
  static constexpr enum_names_of<app::color_by, 2> names{{{app::color_by::fragment, "fragment"}, {app::color_by::code, "code"}}};
};

namespace ecove::app {

class partition_command {
public:
  explicit partition_command(CLI::App& parent);
  bool parsed() const { return cmd_->parsed(); }
  /// Runs the command; returns the process exit code. Errors go to stderr, naming the input.
  int run() const;

private:
  CLI::App* cmd_;
  std::string mesh_;
  std::vector<std::string> schemas_{"gaea-3"};
  geometry::adjacency adjacency_ = geometry::adjacency::edge;
  geometry::code_vector_rule rule_ = geometry::code_vector_rule::quad_normal;
  std::string json_;
  std::string colored_mesh_;
  color_by color_by_ = color_by::fragment;
  bool progress_ = false;
  bool weed_ = false;
  std::size_t weed_to_ = 0;
  std::size_t merge_to_ = 0;
  double weed_below_ = 0.0;
  std::vector<double> weights_{0.5, 0.5};
  bool distortion_ = false;
  bool masks_ = false;
  double mask_tolerance_ = 0.002;
  std::string mask_mesh_;
  std::string out_;
  unsigned owners_ = 0;
  std::string owners_png_;
};

} // namespace ecove::app
