// Tests the exact products of centred uint8 data with int16-rounded thin matrices
// (quantized_products.h): the rounding's bounds, and the products against the
// centred matrix in double, equal on every kernel level and thread count.
#include "quantized_products.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "mlr/cpu.h"
#include "mlr/error.h"
#include "mlr/parallel.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::isa_label;

// columns of very different scales, one of them zero
Eigen::MatrixXd thin(int64_t rows, int64_t cols, uint64_t seed) {
  testing::Rng rng(seed);
  Eigen::MatrixXd w = testing::gaussian(rows, cols, rng);
  for (int64_t c = 0; c < cols; ++c) w.col(c) *= std::ldexp(1.0, static_cast<int>(c * 37 % 90) - 45);
  if (cols > 2) w.col(2).setZero();
  return w;
}

TEST(QuantizedProducts, RoundingIsWithinItsDigits) {
  const Eigen::MatrixXd w = thin(300, 5, 1);
  for (int digits : {1, 2}) {
    SCOPED_TRACE("digits " + std::to_string(digits));
    const RoundedColumns r = round_columns(w, digits);
    const Eigen::MatrixXd m = r.matrix();
    for (int64_t c = 0; c < w.cols(); ++c) {
      const double top = w.col(c).cwiseAbs().maxCoeff();
      // half a unit of the last digit, a unit being 2^-15 (2^-30) of about the largest
      const double unit = std::ldexp(top, digits == 1 ? -14 : -29);
      EXPECT_LE((m.col(c) - w.col(c)).cwiseAbs().maxCoeff(), 0.5 * unit) << "column " << c;
      EXPECT_NEAR(r.error[c], (m.col(c) - w.col(c)).norm(), 1e-12 * (r.error[c] + unit)) << "column " << c;
      // the rounded values are those the digits say, exactly
      for (int64_t i = 0; i < w.rows(); ++i) {
        int64_t v = 0;
        for (int k = 0; k < digits; ++k) v = v * 32768 + r.values[(c * digits + k) * w.rows() + i];
        ASSERT_EQ(m(i, c), std::ldexp(static_cast<double>(v), r.unit[c]));
      }
    }
    EXPECT_EQ(r.error[2], 0.0);
    EXPECT_TRUE((m.col(2).array() == 0).all());
  }
  Eigen::MatrixXd bad = w;
  bad(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(round_columns(bad, 1), std::logic_error);
}

// ragged shapes: d and t not multiples of the kernels' blocks, chunks or lanes
TEST(QuantizedProducts, ProductsAreTheCentredProductsOnEveryLevel) {
  const testing::DefaultThreads restore;
  for (auto [d, t] : {std::pair<int64_t, int64_t>{517, 259}, {2100, 70}, {15, 3}, {33, 600}}) {
    const MatrixU8 x = testing::random_u8(d, t, static_cast<uint64_t>(d + t));
    const SampleView<uint8_t> view{x.data(), t, d, d};
    const IntegerMoments moments = integer_moments(view);
    const testing::Centred c = testing::centre(x.cast<double>());
    EXPECT_NEAR(moments.total, c.phi.squaredNorm(), 1e-12 * moments.total);
    for (int digits : {1, 2}) {
      const RoundedColumns w = round_columns(thin(t, 8, 2), digits), q = round_columns(thin(d, 7, 3), digits);
      const Eigen::MatrixXd y_ref = c.phi * w.matrix(), z_ref = c.phi.transpose() * q.matrix();
      Eigen::MatrixXd y_first, z_first;
      for (Isa isa : supported_isas()) {
        for (int threads : {1, 2, 3}) {
          SCOPED_TRACE(isa_label(isa) + ", d " + std::to_string(d) + ", t " + std::to_string(t) + ", digits " +
                       std::to_string(digits) + ", " + std::to_string(threads) + " threads");
          testing::ScopedIsa cap(isa);
          set_num_threads(threads);
          const Eigen::MatrixXd y = quantized_times(view, moments, w, {});
          const Eigen::MatrixXd z = quantized_transpose_times(view, moments, q, {});
          for (int64_t k = 0; k < y.cols(); ++k) {
            const double scale = c.phi.norm() * w.matrix().col(k).norm() + std::numeric_limits<double>::min();
            EXPECT_LE((y.col(k) - y_ref.col(k)).cwiseAbs().maxCoeff(), 1e-13 * scale) << "phi w column " << k;
          }
          for (int64_t k = 0; k < z.cols(); ++k) {
            const double scale = c.phi.norm() * q.matrix().col(k).norm() + std::numeric_limits<double>::min();
            EXPECT_LE((z.col(k) - z_ref.col(k)).cwiseAbs().maxCoeff(), 1e-13 * scale) << "phi^T q column " << k;
          }
          // integers: the same bits on every level and thread count
          if (y_first.size() == 0) {
            y_first = y;
            z_first = z;
          }
          EXPECT_EQ(y, y_first);
          EXPECT_EQ(z, z_first);
        }
      }
    }
  }
}

// the samples in a file, read in chunks of 256 rows: the same bits as in memory (the
// sums are integers), for the moments and both products, with a ragged last chunk
TEST(QuantizedProducts, ChunksOfAFileGiveTheSameBits) {
  testing::TempDir dir;
  for (auto [d, t] : {std::pair<int64_t, int64_t>{517, 700}, {40, 1031}}) {
    SCOPED_TRACE("d " + std::to_string(d) + ", t " + std::to_string(t));
    const MatrixU8 x = testing::random_u8(d, t, static_cast<uint64_t>(3 * d + t));
    const std::string path = dir.file("samples.bin");
    const std::string header = "header!";  // the samples start at an offset, as in a .npy file
    testing::write_bytes(path, header + std::string(reinterpret_cast<const char*>(x.data()), x.size()));
    const SampleView<uint8_t> view{x.data(), t, d, d};
    const std::unique_ptr<SampleSource> file = samples_in_file(path, header.size(), t, d, 300);
    EXPECT_EQ(file->chunk_rows(), kChunkAlign);
    EXPECT_EQ(file->chunks(), (t + kChunkAlign - 1) / kChunkAlign);
    const IntegerMoments in_memory = integer_moments(view), chunked = integer_moments(*file);
    EXPECT_EQ(chunked.sums, in_memory.sums);
    EXPECT_EQ(chunked.total, in_memory.total);
    for (int digits : {1, 2}) {
      const RoundedColumns w = round_columns(thin(t, 9, 4), digits), q = round_columns(thin(d, 6, 5), digits);
      EXPECT_EQ(quantized_times(*file, chunked, w, {}), quantized_times(view, in_memory, w, {}));
      EXPECT_EQ(quantized_transpose_times(*file, chunked, q, {}), quantized_transpose_times(view, in_memory, q, {}));
    }
  }
  // a file shorter than its samples is refused, naming what was expected
  testing::write_bytes(dir.file("short.bin"), std::string(99, 'x'));
  EXPECT_TRUE(testing::throws_with<FormatError>([&] { samples_in_file(dir.file("short.bin"), 0, 10, 10, 256); },
                                                "99 bytes, expected at least 100 (10 samples of 10 bytes from byte 0)"));
  EXPECT_THROW(samples_in_file(dir.file("missing.bin"), 0, 10, 10, 256), IoError);
}

}  // namespace
}  // namespace mlr::detail
