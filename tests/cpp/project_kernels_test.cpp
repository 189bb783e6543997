// Tests the projection kernels (kernels/project_kernels.h) and the chunk loops
// (kernels/chunk_kernels.h) on every level this machine runs, against double loops:
// every row count, centred or not, tails of every length, never a read beyond d.
#include "kernels/project_kernels.h"

#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "kernels/chunk_kernels.h"
#include "mlr/cpu.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::isa_label;
using testing::Rng;

// n values that end where an unreadable page begins: a kernel reading past the end
// crashes the test instead of passing by luck
template <typename T>
class GuardedArray {
 public:
  explicit GuardedArray(int64_t n) : n_(n) {
    const size_t page = static_cast<size_t>(sysconf(_SC_PAGESIZE));
    const size_t bytes = static_cast<size_t>(n) * sizeof(T);
    const size_t data_pages = (bytes + page - 1) / page;
    size_ = (data_pages + 1) * page;
    base_ = static_cast<char*>(
        mmap(nullptr, size_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0));
    if (base_ == MAP_FAILED) throw std::runtime_error("GuardedArray: mmap failed");
    mprotect(base_ + data_pages * page, page, PROT_NONE);
    data_ = reinterpret_cast<T*>(base_ + data_pages * page - bytes);
  }
  ~GuardedArray() { munmap(base_, size_); }
  GuardedArray(const GuardedArray&) = delete;
  GuardedArray& operator=(const GuardedArray&) = delete;
  T* data() { return data_; }
  T& operator[](int64_t i) { return data_[i]; }
  int64_t size() const { return n_; }

 private:
  int64_t n_;
  size_t size_;
  char* base_;
  T* data_;
};

template <typename T>
void fill_random(GuardedArray<T>& x, Rng& rng) {
  for (int64_t i = 0; i < x.size(); ++i) {
    if constexpr (std::is_same_v<T, uint8_t>) {
      x[i] = static_cast<uint8_t>(rng.integer(0, 255));
    } else {
      x[i] = static_cast<float>(rng.uniform(-200, 300));
    }
  }
}

// rows r < rows of a feature-blocked matrix (value of feature p at
// blocked[(b * rows + r) * 16 + p % 16], b = p / 16), zero beyond d
std::vector<float> blocked_rows(int64_t d, int rows, Rng& rng) {
  const int64_t blocks = (d + kProjectBlock - 1) / kProjectBlock;
  std::vector<float> blocked(static_cast<size_t>(blocks * rows * kProjectBlock), 0.0f);
  for (int64_t p = 0; p < d; ++p) {
    for (int r = 0; r < rows; ++r) {
      blocked[((p / kProjectBlock) * rows + r) * kProjectBlock + p % kProjectBlock] =
          static_cast<float>(rng.uniform(-1, 1) * (r == 0 ? 255 : 1));
    }
  }
  return blocked;
}

template <typename T>
void check_project(const ProjectKernels& kernels, int64_t d, int rows, bool centred, int64_t b0, int64_t b1,
                   uint64_t seed) {
  Rng rng(seed);
  GuardedArray<T> x(d);
  fill_random(x, rng);
  const std::vector<float> blocked = blocked_rows(d, rows, rng);
  std::vector<double> sums(rows);
  for (double& s : sums) s = rng.uniform(-5, 5);
  const std::vector<double> before = sums;
  if constexpr (std::is_same_v<T, uint8_t>) {
    kernels.u8(x.data(), d, blocked.data(), rows, centred, b0, b1, sums.data());
  } else {
    kernels.f32(x.data(), d, blocked.data(), rows, centred, b0, b1, sums.data());
  }
  for (int r = 0; r < rows; ++r) {
    double expected = before[r], scale = std::abs(before[r]);
    for (int64_t p = b0 * kProjectBlock; p < std::min(d, b1 * kProjectBlock); ++p) {
      const double v = x[p];
      const double w = blocked[((p / kProjectBlock) * rows + r) * kProjectBlock + p % kProjectBlock];
      const double term = (centred && r == 0) ? (v - w) * (v - w) : v * w;
      expected += term;
      scale += std::abs(term);
    }
    // float sums within chunks of 64 blocks: a few float roundings of the terms' size
    EXPECT_NEAR(sums[r], expected, 1e-5 * scale + 1e-12) << "row " << r;
  }
}

// every row count 1..kProjectRows, centred or not, uint8 and float, on every level;
// d around the block (16) and chunk (64 blocks) sizes, and block ranges inside d
TEST(ProjectKernels, MatchDoubleLoops) {
  const int64_t dims[] = {1, 15, 16, 17, 100, 1024, 1100, 2049};
  uint64_t seed = 1;
  for (Isa isa : supported_isas()) {
    const ProjectKernels& kernels = select_kernels<ProjectKernels>(isa);
    for (int64_t d : dims) {
      const int64_t blocks = (d + kProjectBlock - 1) / kProjectBlock;
      for (int rows = 1; rows <= kProjectRows; ++rows) {
        for (bool centred : {false, true}) {
          const std::pair<int64_t, int64_t> ranges[] = {{0, blocks}, {blocks / 2, blocks}, {0, blocks / 2}};
          for (const auto& [b0, b1] : ranges) {
            SCOPED_TRACE(isa_label(isa) + ", d " + std::to_string(d) + ", rows " + std::to_string(rows) +
                         (centred ? ", centred" : "") + ", blocks [" + std::to_string(b0) + ", " +
                         std::to_string(b1) + ")");
            check_project<uint8_t>(kernels, d, rows, centred, b0, b1, seed++);
            check_project<float>(kernels, d, rows, centred, b0, b1, seed++);
          }
        }
      }
    }
  }
}

// centring is exact; dot products and axpy equal double loops to a few roundings
TEST(ChunkKernels, MatchDoubleLoops) {
  uint64_t seed = 500;
  for (Isa isa : supported_isas()) {
    const ChunkKernels& kernels = select_kernels<ChunkKernels>(isa);
    for (int64_t n : {1, 3, 8, 17, 100, 2048}) {
      SCOPED_TRACE(isa_label(isa) + ", n " + std::to_string(n));
      Rng rng(seed++);
      GuardedArray<uint8_t> u8(n);
      GuardedArray<float> f32(n), mean(n), b(n);
      GuardedArray<double> a(n), y(n);
      fill_random(u8, rng);
      fill_random(f32, rng);
      for (int64_t i = 0; i < n; ++i) {
        mean[i] = static_cast<float>(rng.uniform(0, 255));
        b[i] = static_cast<float>(rng.uniform(-1, 1));
        a[i] = rng.uniform(-100, 100);
        y[i] = rng.uniform(-100, 100);
      }
      std::vector<double> out(n);
      kernels.centre_u8(u8.data(), mean.data(), n, out.data());
      for (int64_t i = 0; i < n; ++i) {
        ASSERT_EQ(out[i], static_cast<double>(u8[i]) - mean[i]) << "u8, i " << i;
      }
      kernels.centre_f32(f32.data(), mean.data(), n, out.data());
      for (int64_t i = 0; i < n; ++i) {
        ASSERT_EQ(out[i], static_cast<double>(f32[i]) - mean[i]) << "f32, i " << i;
      }

      double mixed = 0, same = 0, scale_mixed = 0, scale_same = 0;
      for (int64_t i = 0; i < n; ++i) {
        mixed += a[i] * b[i];
        scale_mixed += std::abs(a[i] * b[i]);
        same += a[i] * y[i];
        scale_same += std::abs(a[i] * y[i]);
      }
      EXPECT_NEAR(kernels.dot_mixed(a.data(), b.data(), n), mixed, 1e-14 * n * scale_mixed);
      EXPECT_NEAR(kernels.dot(a.data(), y.data(), n), same, 1e-14 * n * scale_same);

      std::vector<double> expected(n);
      for (int64_t i = 0; i < n; ++i) expected[i] = y[i] + 0.75 * b[i];
      kernels.axpy_mixed(0.75, b.data(), y.data(), n);
      for (int64_t i = 0; i < n; ++i) EXPECT_NEAR(y[i], expected[i], 1e-15 * std::abs(expected[i]) + 1e-300);
    }
  }
}

}  // namespace
}  // namespace mlr::detail
