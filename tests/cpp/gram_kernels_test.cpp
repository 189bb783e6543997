// Tests the per-level CPU kernels (kernels/gram_kernels.h, kernels/thin_kernels.h)
// on every level this machine runs, against brute-force loops in int64 and double.
#include "kernels/gram_kernels.h"

#include <gtest/gtest.h>

#include <cstring>
#include <sstream>
#include <vector>

#include "aligned_buffer.h"
#include "kernels/thin_kernels.h"
#include "mlr/cpu.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::isa_label;
using testing::Rng;

int round_up(int v, int a) { return (v + a - 1) / a * a; }

// m vectors of k_total uint8 values, stored as the samples side (vectors are
// columns, elem_stride 1) or the features side (vectors are rows, vec_stride 1) of a
// sample matrix whose columns are `stride` bytes apart
struct U8Vectors {
  MatrixU8 storage;
  GramSource src;
  int m;
  int64_t k_total;

  uint8_t at(int i, int64_t k) const {
    return static_cast<const uint8_t*>(src.data)[i * src.vec_stride + k * src.elem_stride];
  }
};

U8Vectors make_vectors(int m, int64_t k_total, bool samples_side, int64_t extra, uint64_t seed) {
  U8Vectors v;
  v.m = m;
  v.k_total = k_total;
  const int64_t features = samples_side ? k_total : m, samples = samples_side ? m : k_total;
  const int64_t stride = features + extra;
  v.storage = testing::random_u8(stride, samples, seed);
  v.src = samples_side ? GramSource{v.storage.data(), stride, 1} : GramSource{v.storage.data(), 1, stride};
  return v;
}

// dot products of values [k0, k0 + len) of vectors i and j, in int64; vectors >= m are zero
int64_t naive_dot(const U8Vectors& v, int i, int j, int64_t k0, int64_t len) {
  if (i >= v.m || j >= v.m) return 0;
  int64_t sum = 0;
  for (int64_t k = k0; k < k0 + len; ++k) sum += int64_t{v.at(i, k)} * v.at(j, k);
  return sum;
}

int64_t naive_sum(const U8Vectors& v, int i, int64_t k0, int64_t len) {
  if (i >= v.m) return 0;
  int64_t sum = 0;
  for (int64_t k = k0; k < k0 + len; ++k) sum += v.at(i, k);
  return sum;
}

// Packs every block of v (the vectors split at a multiple of 16, as two threads
// would), accumulates the super-rows in `rows`, and checks the int32 tiles against
// the brute-force dot products: acc_ij + offset * sum_i == dot(v_i, v_j) for tiles
// (I, J >= I) of the listed rows, and untouched zeros everywhere else.
void check_u8_kernel(const GramU8Kernel& kernel, const U8Vectors& v, const std::vector<int>& rows,
                     const std::vector<int64_t>& exact_dots) {
  const int m_pad = round_up(v.m, kGramTile), block_k = kernel.block_k;
  AlignedBuffer<uint8_t> packed(kernel.packed_bytes(m_pad, block_k));
  std::vector<int32_t> acc(static_cast<size_t>(m_pad) * m_pad, 0);
  std::vector<int64_t> sums(m_pad, 0);
  const int split = m_pad / 32 * 16;  // a multiple of 16 inside [0, m_pad]
  for (int64_t k0 = 0; k0 < v.k_total; k0 += block_k) {
    const int k_len = static_cast<int>(std::min<int64_t>(block_k, v.k_total - k0));
    // the driver's buffers are uninitialised: poison ours so that nothing relies on zeros
    std::memset(packed.data(), 0xA5, kernel.packed_bytes(m_pad, block_k));
    if (split > 0) kernel.pack(v.src, k0, k_len, v.m, m_pad, block_k, 0, split, packed.data(), sums.data());
    kernel.pack(v.src, k0, k_len, v.m, m_pad, block_k, split, m_pad, packed.data(), sums.data());
    kernel.accumulate(packed.data(), m_pad, block_k, rows.data(), static_cast<int>(rows.size()), acc.data());
  }
  for (int i = 0; i < v.m; ++i) {
    ASSERT_EQ(sums[i], naive_sum(v, i, 0, v.k_total)) << "sum of vector " << i;
  }
  std::vector<bool> listed(m_pad / kGramTile, false);
  for (int r : rows) listed[r] = true;
  int mismatches = 0;
  std::ostringstream first;
  for (int i = 0; i < m_pad; ++i) {
    for (int j = 0; j < m_pad; ++j) {
      const bool written = listed[i / kGramTile] && j / kGramTile >= i / kGramTile;
      const int64_t got = acc[static_cast<size_t>(i) * m_pad + j];
      const int64_t expected =
          written ? exact_dots[static_cast<size_t>(i) * m_pad + j] - int64_t{kernel.offset} * sums[i] : 0;
      if (got != expected && mismatches++ == 0) {
        first << "acc(" << i << ", " << j << ") = " << got << ", expected " << expected
              << (written ? "" : " (a tile outside the listed rows)");
      }
    }
  }
  EXPECT_EQ(mismatches, 0) << "first: " << first.str();
}

std::vector<int64_t> exact_dots(const U8Vectors& v) {
  const int m_pad = round_up(v.m, kGramTile);
  std::vector<int64_t> dots(static_cast<size_t>(m_pad) * m_pad, 0);
  for (int i = 0; i < v.m; ++i) {
    for (int j = i; j < v.m; ++j) {
      dots[static_cast<size_t>(i) * m_pad + j] = dots[static_cast<size_t>(j) * m_pad + i] =
          naive_dot(v, i, j, 0, v.k_total);
    }
  }
  return dots;
}

std::vector<int> all_rows(int m) {
  std::vector<int> rows(round_up(m, kGramTile) / kGramTile);
  for (size_t r = 0; r < rows.size(); ++r) rows[r] = static_cast<int>(r);
  return rows;
}

// select_kernels hands out the kernels of each level
TEST(GramKernels, SelectGivesTheKernelOfEachLevel) {
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(isa_label(isa));
    const GramU8Kernel& u8 = select_kernels<GramU8Kernel>(isa);
    EXPECT_EQ(u8.isa, isa);
    EXPECT_EQ(u8.block_k % 64, 0);
    EXPECT_GT(u8.flush_blocks, 0);
    // AMX has no float kernel of its own: it uses AVX-512's
    EXPECT_EQ(select_kernels<GramF32Kernel>(isa).isa, isa == Isa::kAmx ? Isa::kAvx512 : isa);
  }
}

// uint8 pack + accumulate equal brute-force int64 dot products, for tails of every
// kind (m not a multiple of 32, k_len < block_k, several blocks) and both layouts
TEST(GramU8Kernel, MatchesIntegerDotProducts) {
  struct Case {
    int m;
    int64_t k_total;
  };
  // block_k is 1024 on every level: 3 and 63 are short tails, 2148 is two blocks and a tail
  const Case cases[] = {{1, 3}, {5, 63}, {32, 1024}, {45, 100}, {64, 1024}, {77, 2148}, {19, 1025}};
  uint64_t seed = 1;
  for (bool samples_side : {true, false}) {
    for (const Case& c : cases) {
      // vec_stride d (samples side) or elem_stride d (features side), or further apart
      const U8Vectors v = make_vectors(c.m, c.k_total, samples_side, c.m % 2 == 0 ? 0 : 7, seed++);
      const std::vector<int64_t> dots = exact_dots(v);
      for (Isa isa : supported_isas()) {
        SCOPED_TRACE(isa_label(isa) + (samples_side ? ", samples side" : ", features side") + ", m " +
                     std::to_string(c.m) + ", k " + std::to_string(c.k_total));
        check_u8_kernel(select_kernels<GramU8Kernel>(isa), v, all_rows(c.m), dots);
      }
    }
  }
}

// super-rows not listed stay untouched, so that threads can own disjoint rows
TEST(GramU8Kernel, WritesOnlyTheListedSuperRows) {
  for (bool samples_side : {true, false}) {
    const U8Vectors v = make_vectors(77, 300, samples_side, 3, 42);
    const std::vector<int64_t> dots = exact_dots(v);
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(isa_label(isa) + (samples_side ? ", samples side" : ", features side"));
      check_u8_kernel(select_kernels<GramU8Kernel>(isa), v, {1}, dots);
      check_u8_kernel(select_kernels<GramU8Kernel>(isa), v, {2, 0}, dots);
    }
  }
}

// flush_blocks full blocks of the extreme values 0 and 255 fit the int32 accumulator
TEST(GramU8Kernel, FlushBlocksOfExtremeValuesDoNotOverflow) {
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(isa_label(isa));
    const GramU8Kernel& kernel = select_kernels<GramU8Kernel>(isa);
    const int m = kGramTile, m_pad = kGramTile, block_k = kernel.block_k;
    // vectors alternate all-255 and all-0, so both signs of the offset products peak
    MatrixU8 x(block_k, m);
    for (int j = 0; j < m; ++j) x.col(j).setConstant(j % 2 == 0 ? 255 : 0);
    const GramSource src{x.data(), block_k, 1};
    AlignedBuffer<uint8_t> packed(kernel.packed_bytes(m_pad, block_k));
    std::vector<int64_t> sums(m_pad, 0);
    kernel.pack(src, 0, block_k, m, m_pad, block_k, 0, m_pad, packed.data(), sums.data());
    std::vector<int32_t> acc(static_cast<size_t>(m_pad) * m_pad, 0);
    const int row = 0;
    for (int b = 0; b < kernel.flush_blocks; ++b)
      kernel.accumulate(packed.data(), m_pad, block_k, &row, 1, acc.data());
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < m; ++j) {
        const int64_t dot = (i % 2 == 0 && j % 2 == 0) ? int64_t{255} * 255 * block_k : 0;
        const int64_t expected = int64_t{kernel.flush_blocks} * (dot - int64_t{kernel.offset} * sums[i]);
        ASSERT_EQ(acc[static_cast<size_t>(i) * m_pad + j], expected) << "acc(" << i << ", " << j << ")";
      }
    }
  }
}

// float accumulate equals a double loop over the packed (centred) block, to 1e-5 of
// |a_i| |a_j|, adds to what the Gram already holds, and leaves other tiles alone
TEST(GramF32Kernel, MatchesDoubleProducts) {
  struct Case {
    int m;
    int k_len;
    std::vector<int> rows;
  };
  const Case cases[] = {{1, 1, {0}},       {30, 256, {0}},    {32, 100, {0}},
                        {45, 256, {0, 1}}, {77, 201, {2, 0}}, {77, 256, {1}}};
  uint64_t seed = 100;
  for (const Case& c : cases) {
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(isa_label(isa) + ", m " + std::to_string(c.m) + ", k_len " + std::to_string(c.k_len));
      const GramF32Kernel& kernel = select_kernels<GramF32Kernel>(isa);
      const int m_pad = round_up(c.m, kGramTile), block_k = kernel.block_k;
      ASSERT_LE(c.k_len, block_k);
      Rng rng(seed++);
      // value k of vector i at packed[k * m_pad + i]; padding (vectors >= m, values >= k_len) is zero
      AlignedBuffer<float> packed(static_cast<size_t>(block_k) * m_pad);
      for (int k = 0; k < block_k; ++k) {
        for (int i = 0; i < m_pad; ++i) {
          packed[static_cast<size_t>(k) * m_pad + i] =
              (k < c.k_len && i < c.m) ? static_cast<float>(rng.uniform(-1, 1)) : 0.0f;
        }
      }
      std::vector<double> gram(static_cast<size_t>(m_pad) * m_pad);
      for (double& g : gram) g = rng.uniform(-10, 10);
      const std::vector<double> before = gram;
      kernel.accumulate(packed.data(), m_pad, block_k, c.rows.data(), static_cast<int>(c.rows.size()),
                        gram.data());
      std::vector<bool> listed(m_pad / kGramTile, false);
      for (int r : c.rows) listed[r] = true;
      std::vector<double> norm2(m_pad, 0.0);
      for (int i = 0; i < m_pad; ++i) {
        for (int k = 0; k < block_k; ++k)
          norm2[i] +=
              double{packed[static_cast<size_t>(k) * m_pad + i]} * packed[static_cast<size_t>(k) * m_pad + i];
      }
      int mismatches = 0;
      for (int i = 0; i < m_pad; ++i) {
        for (int j = 0; j < m_pad; ++j) {
          const size_t at = static_cast<size_t>(i) * m_pad + j;
          const bool written = listed[i / kGramTile] && j / kGramTile >= i / kGramTile;
          double dot = 0;
          if (written) {
            for (int k = 0; k < block_k; ++k) {
              dot += double{packed[static_cast<size_t>(k) * m_pad + i]} *
                     packed[static_cast<size_t>(k) * m_pad + j];
            }
          }
          const double tolerance = written ? 1e-5 * std::sqrt(norm2[i] * norm2[j]) + 1e-12 : 0.0;
          if (std::abs(gram[at] - (before[at] + dot)) > tolerance && mismatches++ < 3) {
            ADD_FAILURE() << "gram(" << i << ", " << j << ") = " << gram[at] << ", expected "
                          << before[at] + dot << (written ? "" : " (a tile outside the listed rows)");
          }
        }
      }
      EXPECT_EQ(mismatches, 0);
    }
  }
}

// thin kernels: inputs with a distance between samples larger than the block
template <typename T>
struct ThinBlock {
  std::vector<T> x;
  int64_t stride, t, n;
  std::vector<double> offset;
  T at(int64_t j, int64_t p) const { return x[j * stride + p]; }
};

template <typename T>
ThinBlock<T> make_block(int64_t t, int64_t n, uint64_t seed) {
  Rng rng(seed);
  ThinBlock<T> b{{}, n + 11, t, n, std::vector<double>(n)};
  b.x.resize(static_cast<size_t>(t * b.stride));
  for (auto& v : b.x) {
    if constexpr (std::is_same_v<T, uint8_t>) {
      v = static_cast<uint8_t>(rng.integer(0, 255));
    } else {
      v = static_cast<float>(rng.uniform(-3, 5));
    }
  }
  for (auto& o : b.offset) o = std::is_same_v<T, uint8_t> ? rng.uniform(0, 255) : rng.uniform(-1, 1);
  return b;
}

template <typename T, typename Times>
void check_times(Times times, const ThinBlock<T>& b, bool with_sums, uint64_t seed) {
  Rng rng(seed);
  std::vector<double> w(static_cast<size_t>(b.t * kThinGroup)), acc(static_cast<size_t>(kThinGroup * b.n));
  for (double& v : w) v = rng.uniform(-1, 1);
  for (double& v : acc) v = rng.uniform(-1, 1);
  const std::vector<double> before = acc;
  std::vector<double> sums(b.n, -12345.0);  // the kernel sets sums, it does not add to them
  times(b.x.data(), b.stride, b.t, b.n, b.offset.data(), w.data(), acc.data(),
        with_sums ? sums.data() : nullptr);
  for (int64_t p = 0; p < b.n; ++p) {
    double sum = 0;
    for (int64_t j = 0; j < b.t; ++j) sum += b.at(j, p);
    if (with_sums) {
      EXPECT_NEAR(sums[p], sum, 1e-12 * std::abs(sum)) << "sums[" << p << "]";
    } else {
      EXPECT_EQ(sums[p], -12345.0);
    }
    for (int c = 0; c < kThinGroup; ++c) {
      double expected = before[c * b.n + p], scale = std::abs(expected);
      for (int64_t j = 0; j < b.t; ++j) {
        const double term = (b.at(j, p) - b.offset[p]) * w[j * kThinGroup + c];
        expected += term;
        scale += std::abs(term);
      }
      EXPECT_NEAR(acc[c * b.n + p], expected, 1e-12 * scale) << "acc[" << c << " * n + " << p << "]";
    }
  }
}

template <typename T, typename TransposeTimes>
void check_transpose_times(TransposeTimes transpose_times, const ThinBlock<T>& b, uint64_t seed) {
  Rng rng(seed);
  std::vector<double> q(static_cast<size_t>(kThinGroup * b.n)), z(static_cast<size_t>(b.t * kThinGroup));
  for (double& v : q) v = rng.uniform(-1, 1);
  for (double& v : z) v = rng.uniform(-1, 1);
  const std::vector<double> before = z;
  transpose_times(b.x.data(), b.stride, b.t, b.n, b.offset.data(), q.data(), z.data());
  for (int64_t j = 0; j < b.t; ++j) {
    for (int c = 0; c < kThinGroup; ++c) {
      double expected = before[j * kThinGroup + c], scale = std::abs(expected);
      for (int64_t p = 0; p < b.n; ++p) {
        const double term = (b.at(j, p) - b.offset[p]) * q[c * b.n + p];
        expected += term;
        scale += std::abs(term);
      }
      EXPECT_NEAR(z[j * kThinGroup + c], expected, 1e-12 * scale) << "z[" << j << " * 6 + " << c << "]";
    }
  }
}

// times_* and transpose_times_* equal double loops, for uint8 and float, with and
// without the sums, on every level
TEST(ThinKernels, MatchNaiveLoops) {
  struct Case {
    int64_t t, n;
  };
  const Case cases[] = {{1, 8}, {5, 24}, {37, 64}, {12, 136}};
  uint64_t seed = 7;
  for (const Case& c : cases) {
    const auto u8 = make_block<uint8_t>(c.t, c.n, seed++);
    const auto f32 = make_block<float>(c.t, c.n, seed++);
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(isa_label(isa) + ", t " + std::to_string(c.t) + ", n " + std::to_string(c.n));
      const ThinKernels& k = select_kernels<ThinKernels>(isa);
      for (bool with_sums : {true, false}) {
        check_times(k.times_u8, u8, with_sums, seed);
        check_times(k.times_f32, f32, with_sums, seed + 1);
      }
      check_transpose_times(k.transpose_times_u8, u8, seed + 2);
      check_transpose_times(k.transpose_times_f32, f32, seed + 3);
    }
  }
}

}  // namespace
}  // namespace mlr::detail
