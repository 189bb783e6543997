// An offscreen OpenGL context without a display: OSMesa, or EGL on Mesa's surfaceless
// platform. Both libraries are opened with dlopen, so that nothing here is linked.
#pragma once

#include <memory>
#include <string>

namespace mlr::sim {

/// A desktop OpenGL context (compatibility profile) that draws offscreen. Its default
/// framebuffer may not exist (EGL surfaceless): callers render into a framebuffer
/// object of their own. One thread at a time may use it.
class GlContext {
 public:
  virtual ~GlContext() = default;

  /// A context for images of width x height pixels (drawn into the caller's
  /// framebuffer object: the backends keep no buffer of that size). backend: "auto"
  /// tries OSMesa, then EGL (the environment variable MLR_GL_BACKEND=osmesa|egl picks
  /// one instead); "osmesa" or "egl" tries that one only. Throws std::invalid_argument
  /// for a bad size or name, std::runtime_error naming each backend tried and why it
  /// failed.
  static std::unique_ptr<GlContext> create(int width, int height, const std::string& backend);

  /// Makes the context current on the calling thread. Throws std::runtime_error.
  virtual void make_current() = 0;
  /// Makes no context current on the calling thread if this one is, so that another
  /// thread may take it next (EGL refuses a context current elsewhere).
  virtual void release() noexcept = 0;
  /// The address of a GL function (core or extension), or nullptr.
  virtual void* get_proc_address(const char* name) const = 0;
  /// "osmesa" or "egl".
  virtual std::string name() const = 0;

 protected:
  // the GlContext made current last on the calling thread: contexts of both backends
  // share Mesa's dispatch, and EGL's own bookkeeping does not see OSMesa's switches
  static const GlContext*& last_made_current();
  // llvmpipe's rasterizer threads, started with the first context of a process, do
  // not survive fork: a forked child's first draw would wait for them forever. Throws
  // std::runtime_error in such a child instead (unless LP_NUM_THREADS was 0 then).
  static void check_not_forked();
};

// the backends (gl_context_osmesa.cpp, gl_context_egl.cpp): each throws
// std::runtime_error with a reason that reads well after "osmesa: " or "egl: "
std::unique_ptr<GlContext> create_osmesa_context(int width, int height);
std::unique_ptr<GlContext> create_egl_context(int width, int height);

}  // namespace mlr::sim
