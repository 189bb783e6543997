// Tests the thread teams (parallel_for.h, parallel.h): coverage of parallel_for,
// errors reaching the caller, a barrier that a failing thread cannot deadlock, nesting,
// and parallel_rows' first failing row.
#include "mlr/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <memory>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "parallel_for.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::throws_with;

// Runs f on another thread and waits for it. This guards the suite against a
// deadlock hanging it forever; it is not a timing check (a minute is far beyond any
// run), and after a deadlock the process cannot go on safely, so it ends here.
void expect_finishes(const std::function<void()>& f, const char* what) {
  auto done = std::make_shared<std::promise<void>>();
  std::future<void> finished = done->get_future();
  std::thread([f, done] {
    f();
    done->set_value();
  }).detach();
  if (finished.wait_for(std::chrono::seconds(60)) != std::future_status::ready) {
    std::fprintf(stderr, "DEADLOCK: %s did not finish within a minute\n", what);
    std::fflush(stderr);
    std::_Exit(1);
  }
}

using testing::DefaultThreads;

void expect_covered_once(int64_t n, int64_t grain) {
  std::vector<std::atomic<int>> count(static_cast<size_t>(n));
  std::atomic<bool> bad_range{false}, bad_thread{false};
  const int team = team_size();
  parallel_for(n, grain, [&](int64_t begin, int64_t end, int thread) {
    if (begin < 0 || begin >= end || end > n) bad_range = true;
    if (thread < 0 || thread >= team) bad_thread = true;
    for (int64_t i = begin; i < end && i < n && i >= 0; ++i) count[i].fetch_add(1);
  });
  EXPECT_FALSE(bad_range) << "a chunk outside [0, " << n << ")";
  EXPECT_FALSE(bad_thread) << "a thread index outside [0, " << team << ")";
  for (int64_t i = 0; i < n; ++i)
    ASSERT_EQ(count[i].load(), 1) << "index " << i << " of " << n << ", grain " << grain;
}

// every index is handed out exactly once, for any n and grain (0 counts as 1)
TEST(ParallelFor, CoversEveryIndexOnce) {
  for (int64_t n : {0, 1, 7, 64, 10007}) {
    for (int64_t grain : {0, 1, 13, 5000, 20000}) expect_covered_once(n, grain);
  }
  bool called = false;
  parallel_for(0, 1, [&](int64_t, int64_t, int) { called = true; });
  parallel_for(-5, 1, [&](int64_t, int64_t, int) { called = true; });
  EXPECT_FALSE(called) << "no work, no calls";
}

// an exception in one task reaches the caller, as itself, and the pool works afterwards
TEST(ParallelFor, ExceptionReachesTheCaller) {
  for (int round = 0; round < 20; ++round) {
    EXPECT_TRUE(throws_with<std::out_of_range>(
        [] {
          parallel_for(1000, 3, [](int64_t begin, int64_t end, int) {
            if (begin <= 577 && 577 < end) throw std::out_of_range("task 577 failed");
          });
        },
        "task 577 failed"));
  }
  // every task throwing: still one exception
  EXPECT_THROW(parallel_for(100, 1, [](int64_t, int64_t, int) { throw std::runtime_error("all"); }),
               std::runtime_error);
  expect_covered_once(10007, 7);
}

// run_team: each thread of the team runs the body once, the caller being thread 0
TEST(RunTeam, EachThreadRunsOnce) {
  for (int n : {1, 2, 3, 5}) {
    std::mutex mutex;
    std::multiset<int> ids;
    std::thread::id caller_as_zero;
    run_team(n, [&](Team& team, int thread) {
      std::lock_guard lock(mutex);
      ids.insert(thread);
      EXPECT_EQ(team.size(), n);
      if (thread == 0) caller_as_zero = std::this_thread::get_id();
    });
    std::multiset<int> expected;
    for (int i = 0; i < n; ++i) expected.insert(i);
    EXPECT_EQ(ids, expected);
    EXPECT_EQ(caller_as_zero, std::this_thread::get_id());
  }
}

// Team::sync is a barrier: nobody passes it before everybody reached it
TEST(Team, SyncIsABarrier) {
  expect_finishes(
      [] {
        const int n = 4, phases = 300;
        std::vector<std::atomic<int>> phase_of(n);
        std::atomic<int> violations{0};
        run_team(n, [&](Team& team, int thread) {
          for (int p = 1; p <= phases; ++p) {
            phase_of[thread].store(p);
            team.sync();
            for (int other = 0; other < n; ++other) {
              if (phase_of[other].load() != p) violations.fetch_add(1);
            }
            team.sync();
          }
        });
        EXPECT_EQ(violations.load(), 0);
      },
      "a 4-thread barrier");
}

// a thread that throws breaks the barrier: the others stop waiting, the team winds
// down, and the thrower's exception reaches the caller; whichever thread throws
TEST(Team, SyncWithAThrowingThreadDoesNotDeadlock) {
  for (int thrower : {0, 1, 2}) {
    for (int after : {0, 1, 5}) {
      expect_finishes(
          [&] {
            std::atomic<int> passed{0};
            EXPECT_TRUE(throws_with<std::runtime_error>(
                [&] {
                  run_team(3, [&](Team& team, int thread) {
                    for (int s = 0; s < 1000; ++s) {
                      if (thread == thrower && s == after)
                        throw std::runtime_error("thread failed at sync " + std::to_string(s));
                      team.sync();
                      passed.fetch_add(1);
                    }
                  });
                },
                "thread failed at sync " + std::to_string(after)));
            // nobody got far past the failure
            EXPECT_LE(passed.load(), 3 * (after + 1));
          },
          "a team with a failing thread");
    }
  }
  // and teams run normally afterwards
  std::atomic<int> ran{0};
  run_team(3, [&](Team& team, int) {
    team.sync();
    ran.fetch_add(1);
  });
  EXPECT_EQ(ran.load(), 3);
}

// after a failure the team is marked cancelled for the threads still running
TEST(Team, CancelledAfterAFailure) {
  std::atomic<bool> saw_cancel{false};
  EXPECT_THROW(run_team(2,
                        [&](Team& team, int thread) {
                          if (thread == 1) throw std::logic_error("stop");
                          try {
                            for (int s = 0; s < 1'000'000; ++s) team.sync();
                          } catch (...) {
                            saw_cancel = team.cancelled();
                            throw;
                          }
                        }),
               std::logic_error);
  EXPECT_TRUE(saw_cancel.load());
}

// nested parallel_for and run_team run (on the calling thread of the outer task)
TEST(ParallelFor, NestedLoopsRun) {
  expect_finishes(
      [] {
        const int64_t outer = 16, inner = 100;
        std::vector<std::atomic<int>> count(outer * inner);
        std::atomic<bool> nested_team_of_one{true};
        parallel_for(outer, 1, [&](int64_t begin, int64_t end, int) {
          if (team_size() != 1) nested_team_of_one = false;
          for (int64_t o = begin; o < end; ++o) {
            parallel_for(inner, 7, [&](int64_t b, int64_t e, int) {
              for (int64_t i = b; i < e; ++i) count[o * inner + i].fetch_add(1);
            });
            run_team(4, [&](Team& team, int) { team.sync(); });
          }
        });
        for (int64_t i = 0; i < outer * inner; ++i) ASSERT_EQ(count[i].load(), 1) << "index " << i;
        EXPECT_TRUE(nested_team_of_one.load());
      },
      "nested parallel_for");
}

// two unrelated threads starting teams at once both finish correctly (one of them
// runs on its own thread while the pool is busy)
TEST(ParallelFor, ConcurrentCallersBothFinish) {
  expect_finishes(
      [] {
        constexpr int64_t n = 200000;
        std::vector<std::atomic<int>> a(n), b(n);
        auto fill = [](std::vector<std::atomic<int>>& v) {
          for (int rep = 0; rep < 5; ++rep) {
            parallel_for(n, 100, [&](int64_t begin, int64_t end, int) {
              for (int64_t i = begin; i < end; ++i) v[i].fetch_add(1);
            });
          }
        };
        std::thread first([&] { fill(a); }), second([&] { fill(b); });
        first.join();
        second.join();
        for (int64_t i = 0; i < n; ++i) {
          ASSERT_EQ(a[i].load(), 5) << i;
          ASSERT_EQ(b[i].load(), 5) << i;
        }
      },
      "two concurrent callers");
}

// parallel_rows rethrows the error of the lowest failing row, though a later row
// failed first on another thread; every row before it ran, none twice
TEST(ParallelRows, RethrowsTheLowestFailingRow) {
  DefaultThreads restore;
  set_num_threads(4);
  for (int round = 0; round < 5; ++round) {
    const int64_t n = 400;
    std::vector<std::atomic<int>> ran(n);
    std::vector<double> reports;
    EXPECT_TRUE(throws_with<std::out_of_range>(
        [&] {
          parallel_rows(
              n, 4,
              [&](int64_t row, int) {
                ran[row].fetch_add(1);
                if (row == 100) {
                  // fail late: by now rows >= 200 have failed on the other threads
                  std::this_thread::sleep_for(std::chrono::milliseconds(30));
                  throw std::out_of_range("row 100 failed");
                }
                if (row >= 200) throw std::out_of_range("row " + std::to_string(row) + " failed");
              },
              [&](double f) { reports.push_back(f); });
        },
        "row 100 failed"));
    for (int64_t row = 0; row < n; ++row) {
      if (row <= 100) {
        ASSERT_EQ(ran[row].load(), 1) << "row " << row;
      } else {
        ASSERT_LE(ran[row].load(), 1) << "row " << row;
      }
    }
    EXPECT_TRUE(reports.empty() || reports.back() < 1.0) << "a failed run reported completion";
  }
  // the pool works afterwards
  expect_covered_once(10007, 7);
}

// progress: fractions that only grow, on the caller's thread, ending at 1.0; no rows, one report
TEST(ParallelRows, ReportsProgressUpToOne) {
  for (int64_t n : {0, 1, 7, 1000}) {
    std::vector<std::atomic<int>> ran(n);
    std::vector<double> reports;
    const auto caller = std::this_thread::get_id();
    bool elsewhere = false;
    parallel_rows(
        n, 4, [&](int64_t row, int) { ran[row].fetch_add(1); },
        [&](double f) {
          if (std::this_thread::get_id() != caller) elsewhere = true;
          reports.push_back(f);
        });
    for (int64_t row = 0; row < n; ++row) ASSERT_EQ(ran[row].load(), 1) << "row " << row << " of " << n;
    ASSERT_FALSE(reports.empty()) << n << " rows";
    EXPECT_EQ(reports.back(), 1.0) << n << " rows";
    EXPECT_FALSE(elsewhere) << "progress reported off the caller's thread";
    for (size_t i = 1; i < reports.size(); ++i) EXPECT_LE(reports[i - 1], reports[i]) << n << " rows";
    EXPECT_LE(reports.size(), 102u) << "more than one report a percent";
  }
}

// the thread count: set, used, restored; negative counts are refused
TEST(NumThreads, SetAndRestore) {
  DefaultThreads restore;
  const int standard = num_threads();
  EXPECT_GE(standard, 1);
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { set_num_threads(-1); }, "got -1"));
  EXPECT_EQ(num_threads(), standard);
  set_num_threads(3);
  EXPECT_EQ(num_threads(), 3);
  EXPECT_EQ(team_size(), 3);
  EXPECT_EQ(team_size(5), 5);
  std::mutex mutex;
  std::set<int> ids;
  parallel_for(300, 1, [&](int64_t, int64_t, int thread) {
    std::lock_guard lock(mutex);
    ids.insert(thread);
  });
  EXPECT_LE(ids.size(), 3u);
  EXPECT_LE(*ids.rbegin(), 2);
  // one thread: everything on the caller
  set_num_threads(1);
  std::atomic<bool> elsewhere{false};
  const auto caller = std::this_thread::get_id();
  parallel_for(1000, 1, [&](int64_t, int64_t, int thread) {
    if (thread != 0 || std::this_thread::get_id() != caller) elsewhere = true;
  });
  EXPECT_FALSE(elsewhere.load());
  set_num_threads(0);
  EXPECT_EQ(num_threads(), standard);
}

}  // namespace
}  // namespace mlr::detail
