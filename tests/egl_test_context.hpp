#pragma once
// The one EGL context of the test process, shared by every render test file (an inline
// function's static is one object across translation units).

#include "render/egl_context.hpp"

namespace ecove::testing {

inline render::egl_context& egl_test_context() {
  static render::egl_context c;
  return c;
}

} // namespace ecove::testing
