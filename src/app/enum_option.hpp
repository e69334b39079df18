#pragma once
/// A command-line option whose value is one of an enum's names (geometry/enum_names.hpp): CLI11
/// checks the name, lists the choices in --help and shows the default by name.

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "geometry/enum_names.hpp"

namespace ecove::app {

template <class E> std::vector<std::string> names_and_aliases() {
  std::vector<std::string> names;
  for (const auto& [v, n] : enum_table<E>::names) names.emplace_back(n);
  return names;
}

/// `value` keeps its default unless the option is given.
template <class E> CLI::Option* add_enum_option(CLI::App* cmd, const std::string& flag, E& value, const std::string& help) {
  return cmd->add_option_function<std::string>(flag, [&value](const std::string& s) { value = parse_enum<E>(s); }, help)
      ->check(CLI::IsMember(names_and_aliases<E>()))
      ->default_str(std::string(name_of(value)));
}

/// An override: empty unless the option is given.
template <class E>
CLI::Option* add_enum_option(CLI::App* cmd, const std::string& flag, std::optional<E>& value, const std::string& help) {
  return cmd->add_option_function<std::string>(flag, [&value](const std::string& s) { value = parse_enum<E>(s); }, help)
      ->check(CLI::IsMember(names_and_aliases<E>()));
}

} // namespace ecove::app
