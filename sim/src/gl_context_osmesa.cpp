// The OSMesa backend of GlContext: libOSMesa opened with dlopen (so.8 is Mesa's
// gallium OSMesa, so.6 the older name), a compatibility-profile context per GlContext.
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <stdexcept>
#include <vector>

#include "gl_context.h"

namespace mlr::sim {
namespace {

// the library, opened once per process and never closed: Mesa does not promise to
// survive being unloaded and loaded again
struct OsmesaLibrary {
  std::string error;  // why it cannot be used; empty if it can
  decltype(&OSMesaCreateContextExt) create_context_ext = nullptr;
  decltype(&OSMesaMakeCurrent) make_current = nullptr;
  decltype(&OSMesaGetCurrentContext) get_current_context = nullptr;
  decltype(&OSMesaDestroyContext) destroy_context = nullptr;
  decltype(&OSMesaGetProcAddress) get_proc_address = nullptr;
};

template <typename F>
bool load_symbol(void* handle, const char* name, F& out, std::string& error) {
  out = reinterpret_cast<F>(dlsym(handle, name));
  if (!out && error.empty()) error = std::string(name) + " missing from libOSMesa";
  return out != nullptr;
}

OsmesaLibrary open_osmesa() {
  OsmesaLibrary lib;
  void* handle = nullptr;
  std::string first_error;
  for (const char* file : {"libOSMesa.so.8", "libOSMesa.so.6"}) {
    handle = dlopen(file, RTLD_NOW | RTLD_LOCAL);
    if (handle) break;
    const char* why = dlerror();
    if (first_error.empty()) first_error = why ? why : file;
  }
  if (!handle) {
    lib.error = "libOSMesa.so.8 and libOSMesa.so.6 not found (" + first_error + ")";
    return lib;
  }
  load_symbol(handle, "OSMesaCreateContextExt", lib.create_context_ext, lib.error);
  load_symbol(handle, "OSMesaMakeCurrent", lib.make_current, lib.error);
  load_symbol(handle, "OSMesaGetCurrentContext", lib.get_current_context, lib.error);
  load_symbol(handle, "OSMesaDestroyContext", lib.destroy_context, lib.error);
  load_symbol(handle, "OSMesaGetProcAddress", lib.get_proc_address, lib.error);
  return lib;
}

const OsmesaLibrary& osmesa() {
  static const OsmesaLibrary lib = open_osmesa();
  return lib;
}

class OsmesaContext final : public GlContext {
 public:
  explicit OsmesaContext(OSMesaContext context) : context_(context) {}
  ~OsmesaContext() override {
    if (osmesa().get_current_context() == context_) osmesa().make_current(nullptr, nullptr, 0, 0, 0);
    if (last_made_current() == this) last_made_current() = nullptr;
    osmesa().destroy_context(context_);
  }

  void make_current() override {
    check_not_forked();
    // OSMesa asks whether this context is current at Mesa's level (shared with EGL's
    // contexts in the same process), so the check is exact and skipping is safe
    if (osmesa().get_current_context() != context_ &&
        !osmesa().make_current(context_, buffer_.data(), GL_UNSIGNED_BYTE, 1, 1)) {
      throw std::runtime_error("OSMesaMakeCurrent failed");
    }
    last_made_current() = this;
  }

  void release() noexcept override {
    if (osmesa().get_current_context() == context_) osmesa().make_current(nullptr, nullptr, 0, 0, 0);
    if (last_made_current() == this) last_made_current() = nullptr;
  }

  void* get_proc_address(const char* name) const override {
    return reinterpret_cast<void*>(osmesa().get_proc_address(name));
  }

  std::string name() const override { return "osmesa"; }

 private:
  OSMesaContext context_;
  // OSMesa wants a colour buffer for its default framebuffer; drawing goes to the
  // caller's framebuffer object, so one pixel is enough
  std::vector<uint8_t> buffer_ = std::vector<uint8_t>(4);
};

}  // namespace

std::unique_ptr<GlContext> create_osmesa_context(int /*width*/, int /*height*/) {
  const OsmesaLibrary& lib = osmesa();
  if (!lib.error.empty()) throw std::runtime_error(lib.error);
  OSMesaContext context = lib.create_context_ext(OSMESA_RGBA, 0, 0, 0, nullptr);
  if (!context) throw std::runtime_error("OSMesaCreateContextExt failed");
  auto result = std::make_unique<OsmesaContext>(context);
  result->make_current();
  return result;
}

}  // namespace mlr::sim
