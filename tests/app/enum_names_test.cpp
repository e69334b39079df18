// Every mode's one parse and one print (geometry/enum_names.hpp): the tables of all of ecove's
// named enums, checked the same way, and the command-line option built on them.
#include <catch2/catch.hpp>

#include <set>
#include <string>

#include <CLI/CLI.hpp>

#include "actors/modes.hpp"
#include "app/enum_option.hpp"
#include "app/partition_command.hpp"
#include "app/render_command.hpp"
#include "geometry/code_book.hpp"
#include "geometry/complement_mask.hpp"
#include "geometry/group_polygons.hpp"

namespace {

// A table's values are 0..n-1 with no gap (they travel as one byte and are checked with
// is_named), every name parses back to its value, no name is given to two values, and the
// byte after the last value is refused.
template <class E> void check_table(const std::string& expected_choices) {
  using ecove::enum_table;
  INFO(enum_table<E>::what);
  std::set<std::string> names;
  std::set<unsigned> values;
  for (const auto& [v, n] : enum_table<E>::names) {
    CHECK(names.insert(std::string(n)).second);
    values.insert(static_cast<unsigned>(v));
    CHECK(ecove::parse_enum<E>(n) == v);
    CHECK(ecove::is_named(v));
  }
  REQUIRE(!values.empty());
  CHECK(*values.begin() == 0);
  CHECK(*values.rbegin() + 1 == values.size());
  CHECK_FALSE(ecove::is_named(static_cast<E>(values.size())));
  CHECK(ecove::name_of(static_cast<E>(values.size())) == "?");
  for (unsigned v = 0; v < values.size(); ++v) {
    const auto name = ecove::name_of(static_cast<E>(v));
    CHECK(ecove::parse_enum<E>(name) == static_cast<E>(v));
  }
  CHECK(ecove::enum_choices<E>() == expected_choices);
  CHECK_THROWS_WITH(ecove::parse_enum<E>("no such"),
                    std::string(enum_table<E>::what) + " 'no such': expected " + expected_choices);
}

} // namespace

TEST_CASE("enum names: every mode's table parses what it prints, and refuses anything else by its choices", "[app]") {
  using namespace ecove::actors;
  check_table<render_mode>("jigsaw or classic");
  check_table<mask_mode>("complement, flattened or exact");
  check_table<token_mode>("chain or overlap");
  check_table<owner_mode>("camp or slices");
  check_table<split_mode>("random or slices");
  check_table<cull_mode>("auto, back or none");
  check_table<gossip_profile>("fast or lan");
  check_table<node_role>("data-server, compositor or agent");
  check_table<ecove::geometry::mask_simplifier>("meshopt or openmesh");
  check_table<ecove::geometry::adjacency>("vertex or edge");
  check_table<ecove::geometry::code_vector_rule>("quad-normal, corner-mean or cell-centre");
  check_table<ecove::app::color_by>("fragment or code");
  check_table<ecove::app::index_order>("none or cache");
  check_table<ecove::app::on_off>("off or on");
}

TEST_CASE("enum names: exact spelling only, aliases parse but never print", "[app]") {
  using ecove::geometry::code_vector_rule;
  for (const char* s : {"", "Jigsaw", "jigsaw ", " jigsaw", "jig"})
    CHECK_THROWS_AS(ecove::parse_enum<ecove::actors::render_mode>(s), std::invalid_argument);
  CHECK(ecove::parse_enum<code_vector_rule>("quad_normal") == code_vector_rule::quad_normal);
  CHECK(ecove::parse_enum<code_vector_rule>("cell-center") == code_vector_rule::cell_centre);
  CHECK(ecove::name_of(code_vector_rule::cell_centre) == "cell-centre");
  CHECK(ecove::name_of(ecove::actors::cull_mode::automatic) == "auto");
  CHECK(ecove::name_of(ecove::actors::node_role::data_server) == "data-server");
}

TEST_CASE("enum names: a command-line option takes a name, keeps its default, and lists the choices when refused",
          "[app]") {
  using ecove::actors::mask_mode;
  CLI::App app("t");
  mask_mode masks = mask_mode::complement;
  std::optional<ecove::actors::render_mode> mode;
  auto* opt = ecove::app::add_enum_option(&app, "--masks", masks, "masks");
  ecove::app::add_enum_option(&app, "--mode", mode, "mode");
  CHECK(opt->get_default_str() == "complement");
  app.parse("--masks exact", false);
  CHECK(masks == mask_mode::exact);
  CHECK_FALSE(mode);
  app.parse("--mode classic", false);
  CHECK(mode == ecove::actors::render_mode::classic);
  CHECK(masks == mask_mode::exact); // not given this time: left as it was
  try {
    app.parse("--masks approximate", false);
    FAIL("--masks approximate was accepted");
  } catch (const CLI::ValidationError& e) {
    const std::string what = e.what();
    CHECK_THAT(what, Catch::Contains("approximate") && Catch::Contains("complement") && Catch::Contains("exact"));
  }
}
