// Internal: teams of threads for mlr's heavy loops. A persistent pool, a barrier
// that a failing thread breaks (so nobody waits forever), and errors from worker
// threads rethrown on the caller (for rows, the first failing row's).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>

namespace mlr::detail {

/// The threads running one run_team() call.
class Team {
 public:
  explicit Team(int size) : size_(size) {}
  int size() const noexcept { return size_; }
  /// Waits until every thread of the team has called sync() as often. If another
  /// thread failed, throws instead, so that the team winds down.
  void sync();
  /// True once a thread has failed.
  bool cancelled() const noexcept { return cancelled_.load(std::memory_order_acquire); }
  void cancel() noexcept;

 private:
  const int size_;
  std::atomic<int> arrived_{0};
  std::atomic<uint32_t> generation_{0};
  std::atomic<bool> cancelled_{false};
};

/// Runs body(team, thread) on up to n_threads threads at once (0: num_threads()),
/// the caller being thread 0, and returns when all are done. The first exception a
/// thread throws is rethrown here after the others have stopped. Runs on the caller
/// alone when nested inside another team or while another team is running.
void run_team(int n_threads, const std::function<void(Team& team, int thread)>& body);

/// Calls fn(begin, end, thread) over [0, n) in chunks of about `grain`, on up to
/// num_threads() threads, chunks handed out dynamically.
void parallel_for(int64_t n, int64_t grain,
                  const std::function<void(int64_t begin, int64_t end, int thread)>& fn);

/// Calls row(i, thread) for every i in [0, n), `grain` rows a chunk, as parallel_for
/// does, and, if progress is set, reports the fraction of rows done (on thread 0, at
/// most once a percent, then 1.0 at the end). Once a row has thrown, no row after it
/// starts, and the exception of the lowest failing row is rethrown: the error a loop
/// in order would have met first, whichever thread met its own first.
void parallel_rows(int64_t n, int64_t grain, const std::function<void(int64_t row, int thread)>& row,
                   const std::function<void(double fraction)>& progress = {});

/// How many threads run_team(0, ...) would use now.
int team_size(int n_threads = 0);

}  // namespace mlr::detail
