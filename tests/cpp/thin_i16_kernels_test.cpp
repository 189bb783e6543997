// Tests the exact int16 thin-product kernels (kernels/thin_i16_kernels.h) on every
// level against naive int64 loops: the packed pairs and the integers must be equal, at
// the extremes of the weights and the data and at every group width and odd sample count.
#include "kernels/thin_i16_kernels.h"

#include <gtest/gtest.h>

#include <vector>

#include "mlr/cpu.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::isa_label;

struct ThinCase {
  int64_t t, n;
  int g;
};

std::vector<uint8_t> bytes(int64_t t, int64_t stride, uint64_t seed, bool extreme) {
  testing::Rng rng(seed);
  std::vector<uint8_t> x(static_cast<size_t>(t * stride));
  for (auto& v : x) v = extreme ? 255 : static_cast<uint8_t>(rng.integer(0, 255));
  return x;
}

// mode 0: random; 1: all -32768; 2: all 32767 (with bytes of 255, the largest sums
// the 32-bit lanes must hold)
std::vector<int16_t> weights(int64_t count, uint64_t seed, int mode) {
  testing::Rng rng(seed);
  std::vector<int16_t> w(static_cast<size_t>(count));
  for (auto& v : w) v = mode == 1 ? int16_t{-32768} : mode == 2 ? int16_t{32767} : static_cast<int16_t>(rng.integer(-32768, 32767));
  return w;
}

TEST(ThinI16Kernels, EveryLevelIsExact) {
  const ThinCase cases[] = {{1, 16, 1},   {2, 16, 4},    {7, 32, 3},   {255, 48, 3},
                            {256, 64, 4}, {37, 2048, 4}, {256, 2048, 2}};
  for (int mode : {0, 1, 2}) {
    const bool extreme = mode > 0;
    for (const ThinCase& c : cases) {
      const int64_t stride = c.n + 5;  // rows further apart than their length
      const std::vector<uint8_t> x = bytes(c.t, stride, static_cast<uint64_t>(c.t * 31 + c.n), extreme);
      // times: weights in pairs of samples (an odd t's last pair with a zero second)
      const int64_t half = (c.t + 1) / 2;
      std::vector<int16_t> w = weights(half * c.g * 2, static_cast<uint64_t>(c.g + c.t), mode);
      if (c.t % 2) {
        for (int k = 0; k < c.g; ++k) w[((half - 1) * c.g + k) * 2 + 1] = 0;
      }
      std::vector<int64_t> times_expected(c.g * c.n, 0);
      for (int64_t j = 0; j < c.t; ++j) {
        for (int k = 0; k < c.g; ++k) {
          const int64_t weight = w[((j / 2) * c.g + k) * 2 + j % 2];
          for (int64_t p = 0; p < c.n; ++p) times_expected[k * c.n + p] += weight * x[j * stride + p];
        }
      }
      const std::vector<int16_t> q = weights(c.g * c.n, static_cast<uint64_t>(c.n + 3), mode);
      std::vector<int64_t> transpose_expected(c.t * c.g, 0);
      for (int64_t j = 0; j < c.t; ++j) {
        for (int k = 0; k < c.g; ++k) {
          for (int64_t p = 0; p < c.n; ++p) transpose_expected[j * c.g + k] += int64_t{x[j * stride + p]} * q[k * c.n + p];
        }
      }
      for (Isa isa : supported_isas()) {
        SCOPED_TRACE(isa_label(isa) + ", t " + std::to_string(c.t) + ", n " + std::to_string(c.n) + ", g " +
                     std::to_string(c.g) + ", weights " + std::to_string(mode));
        const ThinI16Kernels& kernel = select_kernels<ThinI16Kernels>(isa);
        // the outputs accumulate: start from a known non-zero value
        std::vector<int64_t> acc(c.g * c.n, 7), z(c.t * c.g, -3);
        std::vector<int16_t> pairs(static_cast<size_t>(half * c.n * 2), -1);
        kernel.pack_pairs(x.data(), stride, c.t, c.n, pairs.data());
        for (int64_t i = 0; i < half; ++i) {
          for (int64_t p = 0; p < c.n; ++p) {
            for (int h = 0; h < 2; ++h) {
              const int64_t j = 2 * i + h;
              ASSERT_EQ(pairs[(i * c.n + p) * 2 + h], j < c.t ? x[j * stride + p] : 0) << "pair " << i << " at " << p;
            }
          }
        }
        kernel.times(pairs.data(), c.t, c.n, c.g, w.data(), acc.data());
        kernel.transpose_times(x.data(), stride, c.t, c.n, c.g, q.data(), z.data());
        for (size_t i = 0; i < acc.size(); ++i) ASSERT_EQ(acc[i], times_expected[i] + 7) << "times at " << i;
        for (size_t i = 0; i < z.size(); ++i) ASSERT_EQ(z[i], transpose_expected[i] - 3) << "transpose_times at " << i;
      }
    }
  }
}

}  // namespace
}  // namespace mlr::detail
