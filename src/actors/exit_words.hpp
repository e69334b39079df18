#pragma once
/// Why an actor went away, in words a user reads in a log or on the live page ("its node's
/// connection dropped"), CAF's own term kept in brackets for searching.

#include <string>

#include <caf/error.hpp>
#include <caf/exit_reason.hpp>

namespace ecove::actors {

inline std::string exit_in_words(const caf::error& e) {
  if (!e) return "it ended"; // no error: a normal exit (and category() of an empty error crashes CAF 0.17)
  const std::string term = caf::to_string(e);
  if (e.category() != caf::atom("exit")) return term;
  const char* words = nullptr;
  switch (static_cast<caf::exit_reason>(e.code())) {
  case caf::exit_reason::normal: words = "it ended"; break;
  case caf::exit_reason::unhandled_exception: words = "it failed with an error"; break;
  case caf::exit_reason::user_shutdown: words = "it was shut down"; break;
  case caf::exit_reason::kill: words = "it was killed"; break;
  case caf::exit_reason::remote_link_unreachable: words = "its node's connection dropped"; break;
  case caf::exit_reason::unreachable: words = "its node stopped answering"; break;
  default: return term;
  }
  return std::string(words) + " [" + term + "]";
}

} // namespace ecove::actors
