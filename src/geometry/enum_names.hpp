#pragma once
/// Names for ecove's enums: one table per enum gives each value its name, and everything that
/// reads or writes a mode (configs, command lines, stats.json, logs) goes through it: one parse,
/// one print, one list of choices.
///
/// A specialization of enum_table<E> declares `what` (the thing named, for errors) and `names`,
/// in the order choices are listed. The first entry for a value is its name; later entries for
/// the same value are aliases that parse but are never printed.

#include <array>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace ecove {

template <class E> struct enum_table; // specialized next to each enum

template <class E, std::size_t N> using enum_names_of = std::array<std::pair<E, std::string_view>, N>;

/// The value's name; "?" for a value outside the table (only unchecked bytes can hold one).
template <class E> constexpr std::string_view name_of(E e) {
  for (const auto& [v, n] : enum_table<E>::names)
    if (v == e) return n;
  return "?";
}

/// Whether e is one of the table's values (check enums that arrive as bytes before use).
template <class E> constexpr bool is_named(E e) {
  for (const auto& [v, n] : enum_table<E>::names)
    if (v == e) return true;
  return false;
}

/// The value named `text` (a name or an alias), exactly as written.
template <class E> constexpr std::optional<E> find_enum(std::string_view text) {
  for (const auto& [v, n] : enum_table<E>::names)
    if (n == text) return v;
  return std::nullopt;
}

/// The names, without aliases: "a, b or c".
template <class E> std::string enum_choices() {
  std::string out;
  std::size_t listed = 0, count = 0;
  const auto& names = enum_table<E>::names;
  for (std::size_t i = 0; i < names.size(); ++i)
    if (name_of(names[i].first) == names[i].second) ++count;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (name_of(names[i].first) != names[i].second) continue; // an alias
    if (listed) out += listed + 1 == count ? " or " : ", ";
    out += names[i].second;
    ++listed;
  }
  return out;
}

/// The value named `text`; std::invalid_argument "<what> '<text>': expected a, b or c" otherwise.
template <class E> E parse_enum(std::string_view text) {
  if (auto v = find_enum<E>(text)) return *v;
  throw std::invalid_argument(std::string(enum_table<E>::what) + " '" + std::string(text) + "': expected " +
                              enum_choices<E>());
}

/// Streams print the name (log lines, test messages).
template <class E>
  requires requires { enum_table<E>::names; }
std::ostream& operator<<(std::ostream& out, E e) {
  return out << name_of(e);
}

} // namespace ecove

// ecove's enums live in these namespaces: argument-dependent lookup finds the functions there.
namespace ecove::geometry {
using ecove::enum_choices, ecove::find_enum, ecove::is_named, ecove::name_of, ecove::parse_enum, ecove::operator<<;
}
namespace ecove::actors {
using ecove::enum_choices, ecove::find_enum, ecove::is_named, ecove::name_of, ecove::parse_enum, ecove::operator<<;
}
namespace ecove::render {
using ecove::enum_choices, ecove::find_enum, ecove::is_named, ecove::name_of, ecove::parse_enum, ecove::operator<<;
}
namespace ecove::app {
using ecove::enum_choices, ecove::find_enum, ecove::is_named, ecove::name_of, ecove::parse_enum, ecove::operator<<;
}
