// A persistent thread pool for run_team() and parallel_for(), and the thread count.
#include <sched.h>

#include <algorithm>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "mlr/parallel.h"
#include "parallel_for.h"

namespace mlr {
namespace {

int default_threads() {
  if (const char* env = std::getenv("MLR_NUM_THREADS")) {
    char* end = nullptr;
    const long n = std::strtol(env, &end, 10);
    if (end != env && *end == '\0' && n >= 1 && n <= 1024) return static_cast<int>(n);
  }
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

std::atomic<int> g_threads{0};

}  // namespace

int num_threads() {
  const int n = g_threads.load(std::memory_order_relaxed);
  return n > 0 ? n : default_threads();
}

void set_num_threads(int n) {
  if (n < 0) {
    throw std::invalid_argument("set_num_threads: expected a thread count >= 0 (0 = default), got " +
                                std::to_string(n));
  }
  g_threads.store(n, std::memory_order_relaxed);
}

namespace detail {
namespace {

// Thrown by Team::sync() in threads that did not fail themselves.
struct TeamCancelled {};

inline void cpu_relax() {
#if defined(__x86_64__)
  _mm_pause();
#endif
}

thread_local bool t_in_team = false;

// Workers wait for a job by spinning for a fraction of a millisecond, then sleep on a
// condition variable; the caller spins until they finish. Short jobs (a query's
// projection) then start in about a microsecond instead of a wake-up's tens.
class Pool {
 public:
  static Pool& instance() {
    static Pool* pool = new Pool;  // never destroyed: workers may outlive static destruction
    return *pool;
  }

  // Runs body on n threads (caller included). Returns false if the pool is busy.
  bool try_run(int n, const std::function<void(int)>& body) {
    std::unique_lock busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) return false;
    while (static_cast<int>(workers_.size()) < n - 1) {
      const int id = static_cast<int>(workers_.size()) + 1;
      workers_.emplace_back([this, id] { work(id); });
      workers_.back().detach();
    }
    body_ = &body;
    remaining_.store(n - 1, std::memory_order_relaxed);
    {
      // the job word carries its team size, so that a worker reads both at once
      std::lock_guard lock(mutex_);  // sleepers check job_ under this lock
      sequence_ += 1;
      job_.store((sequence_ << 8) | static_cast<uint64_t>(n), std::memory_order_release);
    }
    start_.notify_all();
    body(0);
    for (int spin = 0; remaining_.load(std::memory_order_acquire) != 0; ++spin) {
      if (spin < kSpins) {
        cpu_relax();
      } else {
        std::this_thread::yield();
      }
    }
    body_ = nullptr;
    return true;
  }

 private:
  static constexpr int kSpins = 1 << 12;

  void work(int id) {
    uint64_t seen = 0;
    for (;;) {
      uint64_t job = job_.load(std::memory_order_acquire);
      for (int spin = 0; job == seen && spin < kSpins; ++spin) {
        cpu_relax();
        job = job_.load(std::memory_order_acquire);
      }
      if (job == seen) {
        std::unique_lock lock(mutex_);
        start_.wait(lock, [&] { return job_.load(std::memory_order_acquire) != seen; });
        job = job_.load(std::memory_order_acquire);
      }
      seen = job;
      if (id < static_cast<int>(job & 0xFF)) {
        (*body_)(id);
        remaining_.fetch_sub(1, std::memory_order_release);
      }
    }
  }

  std::mutex busy_;
  std::mutex mutex_;
  std::condition_variable start_;
  std::vector<std::thread> workers_;
  const std::function<void(int)>* body_ = nullptr;
  uint64_t sequence_ = 0;
  std::atomic<int> remaining_{0};
  std::atomic<uint64_t> job_{0};
};

}  // namespace

void Team::sync() {
  if (size_ == 1) return;
  const uint32_t generation = generation_.load(std::memory_order_acquire);
  if (cancelled()) throw TeamCancelled{};
  if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == size_) {
    arrived_.store(0, std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
    generation_.notify_all();
    return;
  }
  for (int spin = 0; generation_.load(std::memory_order_acquire) == generation; ++spin) {
    if (spin < 1 << 14) {
      cpu_relax();
    } else {
      generation_.wait(generation, std::memory_order_acquire);
    }
  }
  if (cancelled()) throw TeamCancelled{};
}

void Team::cancel() noexcept {
  cancelled_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_release);
  generation_.notify_all();
}

int team_size(int n_threads) {
  if (t_in_team) return 1;
  return std::min(n_threads > 0 ? n_threads : num_threads(), 255);
}

void run_team(int n_threads, const std::function<void(Team&, int)>& body) {
  int n = team_size(n_threads);
  std::exception_ptr error;
  std::mutex error_mutex;
  auto run = [&](Team& team, int thread) {
    const bool outer = t_in_team;
    t_in_team = true;
    try {
      body(team, thread);
    } catch (const TeamCancelled&) {
    } catch (...) {
      std::lock_guard lock(error_mutex);
      if (!error) error = std::current_exception();
      team.cancel();
    }
    t_in_team = outer;
  };
  if (n > 1) {
    Team team(n);
    const std::function<void(int)> each = [&](int thread) { run(team, thread); };
    if (!Pool::instance().try_run(n, each)) n = 1;
  }
  if (n == 1) {
    Team team(1);
    run(team, 0);
  }
  if (error) std::rethrow_exception(error);
}

void parallel_for(int64_t n, int64_t grain,
                  const std::function<void(int64_t, int64_t, int)>& fn) {
  if (n <= 0) return;
  grain = std::max<int64_t>(1, grain);
  const int64_t chunks = (n + grain - 1) / grain;
  const int threads = static_cast<int>(std::min<int64_t>(team_size(), chunks));
  std::atomic<int64_t> next{0};
  run_team(threads, [&](Team& team, int thread) {
    for (;;) {
      if (team.cancelled()) return;
      const int64_t chunk = next.fetch_add(1, std::memory_order_relaxed);
      if (chunk >= chunks) return;
      const int64_t begin = chunk * grain;
      fn(begin, std::min(n, begin + grain), thread);
    }
  });
}

void parallel_rows(int64_t n, int64_t grain, const std::function<void(int64_t, int)>& row,
                   const std::function<void(double)>& progress) {
  std::mutex failure_mutex;
  int64_t first_bad = n;
  std::exception_ptr failure;
  std::atomic<int64_t> done{0};
  int last_percent = -1;
  parallel_for(n, grain, [&](int64_t begin, int64_t end, int thread) {
    for (int64_t i = begin; i < end; ++i) {
      {
        std::lock_guard lock(failure_mutex);
        if (i > first_bad) return;
      }
      try {
        row(i, thread);
      } catch (...) {
        std::lock_guard lock(failure_mutex);
        if (i < first_bad) {
          first_bad = i;
          failure = std::current_exception();
        }
        return;
      }
    }
    const int64_t finished = done.fetch_add(end - begin) + (end - begin);
    if (thread == 0 && progress) {
      const int percent = static_cast<int>(100 * finished / n);
      if (percent != last_percent) {
        last_percent = percent;
        progress(static_cast<double>(finished) / static_cast<double>(n));
      }
    }
  });
  if (failure) std::rethrow_exception(failure);
  if (progress) progress(1.0);
}

}  // namespace detail
}  // namespace mlr
