#include "render/egl_context.hpp"

#include <mutex>
#include <vector>

#define EGL_EGLEXT_PROTOTYPES
#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

namespace ecove::render {

namespace {

struct egl_handles {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
};

std::string egl_error_name(EGLint e) {
  switch (e) {
  case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
  case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
  case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
  case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
  case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
  case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
  default: return "EGL error " + std::to_string(e);
  }
}

// Creates a 4.5 core context on the initialized display `d` and makes it current; false (and
// `why`) on failure.
bool try_context(EGLDisplay d, egl_handles& out, std::string& why) {
  if (!eglBindAPI(EGL_OPENGL_API)) {
    why = "eglBindAPI(OpenGL): " + egl_error_name(eglGetError());
    return false;
  }
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                                   EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8,
                                   EGL_DEPTH_SIZE, 24, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint configs = 0;
  if (!eglChooseConfig(d, config_attribs, &config, 1, &configs) || configs < 1) {
    // Surfaceless drawing needs no config at all where EGL_KHR_no_config_context exists.
    config = EGL_NO_CONFIG_KHR;
  }
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  const EGLContext c = eglCreateContext(d, config, EGL_NO_CONTEXT, context_attribs);
  if (c == EGL_NO_CONTEXT) {
    why = "eglCreateContext(OpenGL 4.5 core): " + egl_error_name(eglGetError());
    return false;
  }
  if (!eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, c)) {
    why = "eglMakeCurrent: " + egl_error_name(eglGetError());
    eglDestroyContext(d, c);
    return false;
  }
  out.display = d;
  out.context = c;
  return true;
}

// Initializes `d` and creates a context on it; terminates it again on failure.
bool try_display(EGLDisplay d, egl_handles& out, std::string& why) {
  if (d == EGL_NO_DISPLAY) {
    why = "no display";
    return false;
  }
  EGLint major = 0, minor = 0;
  if (!eglInitialize(d, &major, &minor)) {
    why = "eglInitialize: " + egl_error_name(eglGetError());
    return false;
  }
  if (try_context(d, out, why)) return true;
  eglTerminate(d);
  return false;
}

// The process's one EGL display, shared by every context: eglTerminate ends every context on a
// display, so one thread's teardown would pull it from the others. Initialized with the first
// context and kept to the process's end (never terminated: the driver stays loaded, and what it
// holds is freed by the exit).
struct shared_display {
  std::mutex mutex;
  EGLDisplay display = EGL_NO_DISPLAY;
  std::string platform;
};

shared_display& the_display() {
  static shared_display d;
  return d;
}

} // namespace

struct egl_context::impl : egl_handles {
  std::string platform;
};

egl_context::egl_context() : impl_(std::make_unique<impl>()) {
  shared_display& shared = the_display();
  std::lock_guard lock(shared.mutex);
  if (shared.display != EGL_NO_DISPLAY) { // the display is up: one more context on it
    std::string why;
    if (!try_context(shared.display, *impl_, why)) throw egl_error("another OpenGL 4.5 core context: " + why);
    impl_->platform = shared.platform;
    return;
  }
  std::string why_surfaceless, why_device = "no EGL device found";
  if (try_display(eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr), *impl_,
                  why_surfaceless)) {
    impl_->platform = "surfaceless";
  } else if (const auto query_devices =
                 reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"))) {
    EGLDeviceEXT devices[16];
    EGLint count = 0;
    if (query_devices(16, devices, &count))
      for (EGLint i = 0; i < count && impl_->platform.empty(); ++i)
        if (try_display(eglGetPlatformDisplay(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr), *impl_, why_device))
          impl_->platform = "device";
  }
  if (impl_->platform.empty())
    throw egl_error("no EGL display for OpenGL 4.5 core: surfaceless platform: " + why_surfaceless +
                    "; EGL devices: " + why_device + " (install libegl-mesa0 and libgl1-mesa-dri, or a GPU driver)");
  shared.display = impl_->display;
  shared.platform = impl_->platform;
}

egl_context::~egl_context() {
  if (impl_->display == EGL_NO_DISPLAY) return;
  eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (impl_->context != EGL_NO_CONTEXT) eglDestroyContext(impl_->display, impl_->context);
  // Frees this thread's EGL state now, on its own thread (EGL 1.4, 3.11), rather than in a
  // thread-exit destructor that may run while the process's exit tears the driver down (an
  // agent's thread outlives the count CAF awaits by its exit code).
  eglReleaseThread();
}

const std::string& egl_context::platform() const { return impl_->platform; }

std::string egl_context::renderer() const {
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* v = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(r ? r : "?") + ", OpenGL " + (v ? v : "?");
}

} // namespace ecove::render
