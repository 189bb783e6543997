// Picks the GL backend (see gl_context.h): OSMesa first, then EGL surfaceless, and one
// error naming each backend tried when none works.
#include "gl_context.h"

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <stdexcept>
#include <vector>

namespace mlr::sim {

const GlContext*& GlContext::last_made_current() {
  thread_local const GlContext* last = nullptr;
  return last;
}

namespace {

// the process that made the first context, and whether llvmpipe started threads then
std::atomic<pid_t> first_context_process{0};
std::atomic<bool> first_context_threaded{false};

void note_first_context() {
  pid_t none = 0;
  const char* threads = std::getenv("LP_NUM_THREADS");
  const bool threaded = !(threads && *threads && std::strtol(threads, nullptr, 10) == 0);
  if (first_context_process.compare_exchange_strong(none, getpid())) first_context_threaded = threaded;
}

}  // namespace

void GlContext::check_not_forked() {
  const pid_t first = first_context_process.load();
  if (first != 0 && first != getpid() && first_context_threaded) {
    throw std::runtime_error("GL context: this process is a fork of process " + std::to_string(first) +
                             ", whose GL contexts started llvmpipe's threads, and those do not survive "
                             "fork (a draw would hang); make renderers only after forking (spawn or "
                             "forkserver workers), or set LP_NUM_THREADS=0 before the first one");
  }
}

std::unique_ptr<GlContext> GlContext::create(int width, int height, const std::string& backend) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("GlContext: size is " + std::to_string(width) + " x " +
                                std::to_string(height) + ", expected both positive");
  }
  std::vector<std::string> order;
  if (backend == "auto") {
    const char* forced = std::getenv("MLR_GL_BACKEND");
    const std::string env = forced ? forced : "";
    if (env.empty() || env == "auto") {
      order = {"osmesa", "egl"};
    } else if (env == "osmesa" || env == "egl") {
      order = {env};
    } else {
      throw std::invalid_argument("GlContext: MLR_GL_BACKEND is '" + env + "', expected osmesa or egl");
    }
  } else if (backend == "osmesa" || backend == "egl") {
    order = {backend};
  } else {
    throw std::invalid_argument("GlContext: backend is '" + backend + "', expected auto, osmesa or egl");
  }

  check_not_forked();
  // each failure is kept, so that the final error says why every backend failed
  std::string reasons;
  for (const std::string& name : order) {
    try {
      auto context =
          name == "osmesa" ? create_osmesa_context(width, height) : create_egl_context(width, height);
      note_first_context();
      return context;
    } catch (const std::runtime_error& e) {
      reasons += (reasons.empty() ? "" : "; ") + name + ": " + e.what();
    }
  }
  throw std::runtime_error("no GL context: " + reasons);
}

}  // namespace mlr::sim
