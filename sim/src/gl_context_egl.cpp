// The EGL backend of GlContext: libEGL opened with dlopen, Mesa's surfaceless platform
// (no window system, no pbuffer), a desktop GL context made current with no surface.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <dlfcn.h>

#include <cstring>
#include <stdexcept>

#include "gl_context.h"

#ifndef EGL_PLATFORM_SURFACELESS_MESA
#define EGL_PLATFORM_SURFACELESS_MESA 0x31DD
#endif

namespace mlr::sim {
namespace {

std::string egl_error_name(EGLint code) {
  switch (code) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_CURRENT_SURFACE:
      return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_NATIVE_PIXMAP:
      return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW:
      return "EGL_BAD_NATIVE_WINDOW";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE:
      return "EGL_BAD_SURFACE";
    case EGL_CONTEXT_LOST:
      return "EGL_CONTEXT_LOST";
    default:
      return "EGL error " + std::to_string(code);
  }
}

bool has_extension(const char* list, const char* name) {
  if (!list) return false;
  const size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

// libEGL and the surfaceless display, opened and initialized once per process and
// never closed: a display is shared by all its contexts, and terminating it would
// pull the contexts of other renderers away
struct EglLibrary {
  std::string error;  // why it cannot be used; empty if it can
  EGLDisplay display = EGL_NO_DISPLAY;
  bool no_config = false;  // EGL_KHR_no_config_context
  decltype(&eglGetProcAddress) get_proc_address = nullptr;
  decltype(&eglGetError) get_error = nullptr;
  decltype(&eglBindAPI) bind_api = nullptr;
  decltype(&eglChooseConfig) choose_config = nullptr;
  decltype(&eglCreateContext) create_context = nullptr;
  decltype(&eglDestroyContext) destroy_context = nullptr;
  decltype(&eglMakeCurrent) make_current = nullptr;
  decltype(&eglGetCurrentContext) get_current_context = nullptr;

  std::string last_error() const { return egl_error_name(get_error()); }
};

template <typename F>
void load_symbol(void* handle, const char* name, F& out, std::string& error) {
  out = reinterpret_cast<F>(dlsym(handle, name));
  if (!out && error.empty()) error = std::string(name) + " missing from libEGL.so.1";
}

EglLibrary open_egl() {
  EglLibrary lib;
  void* handle = dlopen("libEGL.so.1", RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* why = dlerror();
    lib.error = std::string("libEGL.so.1 not found (") + (why ? why : "dlopen failed") + ")";
    return lib;
  }
  decltype(&eglQueryString) query_string = nullptr;
  decltype(&eglInitialize) initialize = nullptr;
  load_symbol(handle, "eglQueryString", query_string, lib.error);
  load_symbol(handle, "eglInitialize", initialize, lib.error);
  load_symbol(handle, "eglGetProcAddress", lib.get_proc_address, lib.error);
  load_symbol(handle, "eglGetError", lib.get_error, lib.error);
  load_symbol(handle, "eglBindAPI", lib.bind_api, lib.error);
  load_symbol(handle, "eglChooseConfig", lib.choose_config, lib.error);
  load_symbol(handle, "eglCreateContext", lib.create_context, lib.error);
  load_symbol(handle, "eglDestroyContext", lib.destroy_context, lib.error);
  load_symbol(handle, "eglMakeCurrent", lib.make_current, lib.error);
  load_symbol(handle, "eglGetCurrentContext", lib.get_current_context, lib.error);
  if (!lib.error.empty()) return lib;

  const char* client_extensions = query_string(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!has_extension(client_extensions, "EGL_EXT_platform_base") ||
      !has_extension(client_extensions, "EGL_MESA_platform_surfaceless")) {
    lib.error = "no EGL_MESA_platform_surfaceless (client extensions: " +
                std::string(client_extensions && *client_extensions ? client_extensions : "none") + ")";
    return lib;
  }
  auto get_platform_display =
      reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(lib.get_proc_address("eglGetPlatformDisplayEXT"));
  if (!get_platform_display) {
    lib.error = "eglGetPlatformDisplayEXT missing";
    return lib;
  }
  lib.display = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (lib.display == EGL_NO_DISPLAY) {
    lib.error = "eglGetPlatformDisplayEXT(surfaceless) failed (" + lib.last_error() + ")";
    return lib;
  }
  EGLint major = 0, minor = 0;
  if (!initialize(lib.display, &major, &minor)) {
    lib.error = "eglInitialize failed (" + lib.last_error() + ")";
    return lib;
  }
  const char* extensions = query_string(lib.display, EGL_EXTENSIONS);
  if (!has_extension(extensions, "EGL_KHR_surfaceless_context")) {
    lib.error = "no EGL_KHR_surfaceless_context on the surfaceless display";
    return lib;
  }
  const char* apis = query_string(lib.display, EGL_CLIENT_APIS);
  if (!has_extension(apis, "OpenGL")) {
    lib.error = "the surfaceless display offers no desktop OpenGL (client APIs: " +
                std::string(apis ? apis : "none") + ")";
    return lib;
  }
  lib.no_config = has_extension(extensions, "EGL_KHR_no_config_context");
  return lib;
}

const EglLibrary& egl() {
  static const EglLibrary lib = open_egl();
  return lib;
}

class EglContext final : public GlContext {
 public:
  explicit EglContext(EGLContext context) : context_(context) {}
  ~EglContext() override {
    const EglLibrary& lib = egl();
    lib.bind_api(EGL_OPENGL_API);
    if (lib.get_current_context() == context_) {
      lib.make_current(lib.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    if (last_made_current() == this) last_made_current() = nullptr;
    lib.destroy_context(lib.display, context_);
  }

  void make_current() override {
    check_not_forked();
    const EglLibrary& lib = egl();
    // EGL's bookkeeping does not see an OSMesa context made current in between (both
    // share Mesa's dispatch), so it is trusted only if no other GlContext came since
    if (last_made_current() == this && lib.get_current_context() == context_) return;
    lib.bind_api(EGL_OPENGL_API);  // per thread; eglGetCurrentContext depends on it
    if (lib.get_current_context() == context_) {
      lib.make_current(lib.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    if (!lib.make_current(lib.display, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      throw std::runtime_error("eglMakeCurrent failed (" + lib.last_error() + ")");
    }
    last_made_current() = this;
  }

  void release() noexcept override {
    const EglLibrary& lib = egl();
    lib.bind_api(EGL_OPENGL_API);
    if (lib.get_current_context() == context_) {
      lib.make_current(lib.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    if (last_made_current() == this) last_made_current() = nullptr;
  }

  void* get_proc_address(const char* name) const override {
    return reinterpret_cast<void*>(egl().get_proc_address(name));
  }

  std::string name() const override { return "egl"; }

 private:
  EGLContext context_;
};

}  // namespace

std::unique_ptr<GlContext> create_egl_context(int /*width*/, int /*height*/) {
  const EglLibrary& lib = egl();
  if (!lib.error.empty()) throw std::runtime_error(lib.error);
  if (!lib.bind_api(EGL_OPENGL_API)) throw std::runtime_error("eglBindAPI(EGL_OPENGL_API) failed");
  EGLConfig config = EGL_NO_CONFIG_KHR;
  if (!lib.no_config) {
    const EGLint attributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                                 EGL_NONE};
    EGLint count = 0;
    if (!lib.choose_config(lib.display, attributes, &config, 1, &count) || count < 1) {
      throw std::runtime_error("eglChooseConfig found no desktop OpenGL config (" + lib.last_error() + ")");
    }
  }
  EGLContext context = lib.create_context(lib.display, config, EGL_NO_CONTEXT, nullptr);
  if (context == EGL_NO_CONTEXT)
    throw std::runtime_error("eglCreateContext failed (" + lib.last_error() + ")");
  auto result = std::make_unique<EglContext>(context);
  result->make_current();
  return result;
}

}  // namespace mlr::sim
