// Tests the exactly centred Gram matrix (gram.h) on every kernel level: uint8 against
// an exact integer oracle, float against double loops; and feature_moments().
#include "gram.h"

#include <gtest/gtest.h>

#include <vector>

#include "mlr/cpu.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::isa_label;
using testing::ScopedIsa;

// uint8 samples stored with `extra` unused values after each sample
struct U8Samples {
  MatrixU8 storage;
  int64_t t, d;
  SampleView<uint8_t> view() const { return {storage.data(), t, d, storage.rows()}; }
  int64_t at(int64_t p, int64_t j) const { return storage(p, j); }
};

U8Samples u8_samples(int64_t d, int64_t t, int64_t extra, uint64_t seed) {
  return {testing::random_u8(d + extra, t, seed), t, d};
}

// The exact centred Gram of the smaller side: t * phi = t X - S 1^T is an integer
// matrix, so t^2 * (phi^T phi) or t^2 * (phi phi^T) is a sum of integer products,
// computed here in 128 bits and divided once at the end.
Eigen::MatrixXd exact_centred_gram(const U8Samples& x) {
  const int64_t t = x.t, d = x.d;
  std::vector<int64_t> s(d, 0);
  for (int64_t p = 0; p < d; ++p) {
    for (int64_t j = 0; j < t; ++j) s[p] += x.at(p, j);
  }
  auto scaled = [&](int64_t p, int64_t j) { return t * x.at(p, j) - s[p]; };  // t * phi(p, j)
  const bool samples_side = t <= d;
  const int64_t m = samples_side ? t : d;
  Eigen::MatrixXd g(m, m);
  const double tt = static_cast<double>(t) * static_cast<double>(t);
  for (int64_t i = 0; i < m; ++i) {
    for (int64_t j = i; j < m; ++j) {
      __int128 sum = 0;
      if (samples_side) {
        for (int64_t p = 0; p < d; ++p) sum += static_cast<__int128>(scaled(p, i)) * scaled(p, j);
      } else {
        for (int64_t k = 0; k < t; ++k) sum += static_cast<__int128>(scaled(i, k)) * scaled(j, k);
      }
      g(i, j) = g(j, i) = static_cast<double>(sum) / tt;
    }
  }
  return g;
}

// both the library and the oracle are within an ulp or so of the exact value
void expect_exactly_rounded(const Eigen::Ref<const Eigen::MatrixXd>& got, const Eigen::MatrixXd& exact) {
  ASSERT_EQ(got.rows(), exact.rows());
  ASSERT_EQ(got.cols(), exact.cols());
  int mismatches = 0;
  for (int64_t i = 0; i < exact.rows(); ++i) {
    for (int64_t j = 0; j < exact.cols(); ++j) {
      if (std::abs(got(i, j) - exact(i, j)) > 4e-16 * std::abs(exact(i, j)) && mismatches++ < 3) {
        ADD_FAILURE() << "gram(" << i << ", " << j << ") = " << got(i, j) << ", exact " << exact(i, j);
      }
    }
  }
  EXPECT_EQ(mismatches, 0);
}

void check_u8(const U8Samples& x) {
  const Eigen::MatrixXd exact = exact_centred_gram(x);
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(isa_label(isa) + ", t " + std::to_string(x.t) + ", d " + std::to_string(x.d));
    ScopedIsa cap(isa);
    const CentredGram g = centred_gram(x.view(), Progress{});
    EXPECT_EQ(g.samples_side, x.t <= x.d);
    EXPECT_EQ(g.m, std::min(x.t, x.d));
    expect_exactly_rounded(g.matrix(), exact);
    EXPECT_NEAR(g.trace, exact.trace(), 1e-14 * exact.trace());
    if (g.samples_side) {
      // the samples side leaves the mean to the second pass
      EXPECT_EQ(g.mean.size(), 0);
    } else {
      ASSERT_EQ(g.mean.size(), x.d);
      for (int64_t p = 0; p < x.d; ++p) {
        int64_t s = 0;
        for (int64_t j = 0; j < x.t; ++j) s += x.at(p, j);
        ASSERT_EQ(g.mean[p], static_cast<double>(s) / static_cast<double>(x.t)) << "mean[" << p << "]";
      }
    }
  }
}

// uint8, small: wide (t < d, the t x t side), tall (t > d, the d x d side), square,
// samples further apart than their length
TEST(CentredGramU8, SmallShapesAreExact) {
  check_u8(u8_samples(50, 10, 3, 1));
  check_u8(u8_samples(10, 50, 0, 2));
  check_u8(u8_samples(33, 33, 5, 3));
  check_u8(u8_samples(1, 2, 0, 4));
  check_u8(u8_samples(200, 77, 1, 5));
}

// uint8 with more than 64 blocks of 1024 values per entry, so every level flushes its
// int32 accumulators into the double Gram at least once, plus a ragged last block
TEST(CentredGramU8, ManyBlocksAreExact) {
  check_u8(u8_samples(66'000, 37, 0, 6));
  check_u8(u8_samples(45, 66'000, 2, 7));
}

// uint8 values at the extremes (only 0 and 255), where raw products are largest
TEST(CentredGramU8, ExtremeValuesAreExact) {
  U8Samples x = u8_samples(3000, 40, 0, 8);
  for (int64_t i = 0; i < x.storage.size(); ++i) x.storage.data()[i] = x.storage.data()[i] < 128 ? 0 : 255;
  check_u8(x);
}

// float samples: the naive double computation of phi^T phi or phi phi^T
Eigen::MatrixXd naive_centred_gram(const Eigen::MatrixXd& x) {
  const testing::Centred c = testing::centre(x);
  return x.cols() <= x.rows() ? Eigen::MatrixXd(c.phi.transpose() * c.phi)
                              : Eigen::MatrixXd(c.phi * c.phi.transpose());
}

void check_f32(const Eigen::MatrixXf& storage, int64_t d, double tolerance) {
  const int64_t t = storage.cols();
  const SampleView<float> view{storage.data(), t, d, storage.rows()};
  const Eigen::MatrixXd x = storage.topRows(d).cast<double>();
  const Eigen::MatrixXd naive = naive_centred_gram(x);
  const Eigen::VectorXd mean = x.rowwise().mean();
  const Eigen::VectorXd diag = naive.diagonal();
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(isa_label(isa) + ", t " + std::to_string(t) + ", d " + std::to_string(d));
    ScopedIsa cap(isa);
    const CentredGram g = centred_gram(view, Progress{});
    EXPECT_EQ(g.samples_side, t <= d);
    ASSERT_EQ(g.m, naive.rows());
    double worst = 0;
    for (int64_t i = 0; i < g.m; ++i) {
      for (int64_t j = 0; j < g.m; ++j) {
        worst = std::max(worst, std::abs(g.matrix()(i, j) - naive(i, j)) / std::sqrt(diag[i] * diag[j]));
      }
    }
    EXPECT_LE(worst, tolerance) << "largest error relative to sqrt(G_ii G_jj)";
    EXPECT_EQ(g.matrix(), g.matrix().transpose()) << "both triangles hold the same values";
    EXPECT_NEAR(g.trace, naive.trace(), tolerance * naive.trace());
    // float input always comes back with its mean, exact here (the data's sums are exact)
    ASSERT_EQ(g.mean.size(), d);
    for (int64_t p = 0; p < d; ++p) ASSERT_EQ(g.mean[p], mean[p]) << "mean[" << p << "]";
  }
}

// float: each block is centred by its exact mean, products in float, sums in double
TEST(CentredGramF32, MatchesDoubleComputation) {
  check_f32(testing::random_f32(300, 20, 11), 300, 1e-6);
  check_f32(testing::random_f32(20, 300, 12), 20, 1e-6);
  check_f32(testing::random_f32(1030, 45, 13), 1027, 1e-6);  // stride 1030 > d, ragged last block
  check_f32(testing::random_f32(45, 1030, 14), 45, 1e-6);
}

// float data far from zero: centring before the float products keeps the precision
// that an uncentred Gram (corrected afterwards) would lose
TEST(CentredGramF32, LargeOffsetKeepsPrecision) {
  check_f32(testing::random_f32(400, 30, 15, 999.0, 1001.0), 400, 1e-6);
  check_f32(testing::random_f32(30, 400, 16, 999.0, 1001.0), 30, 1e-6);
}

// progress is reported in [0, 1], never backwards, and ends at 1
TEST(CentredGram, ReportsProgress) {
  const U8Samples x = u8_samples(5000, 20, 0, 17);
  const Eigen::MatrixXf y = testing::random_f32(2000, 20, 18);
  std::vector<double> seen;
  const std::function<void(double)> callback = [&](double f) { seen.push_back(f); };
  const Progress progress{&callback, 0.0, 1.0};
  for (int kind = 0; kind < 2; ++kind) {
    seen.clear();
    if (kind == 0) {
      centred_gram(x.view(), progress);
    } else {
      centred_gram(SampleView<float>{y.data(), y.cols(), y.rows(), y.rows()}, progress);
    }
    ASSERT_FALSE(seen.empty());
    for (size_t i = 0; i < seen.size(); ++i) {
      EXPECT_GE(seen[i], 0.0);
      EXPECT_LE(seen[i], 1.0);
      if (i > 0) {
        EXPECT_GE(seen[i], seen[i - 1]);
      }
    }
    EXPECT_EQ(seen.back(), 1.0);
  }
}

// feature_moments: exact mean and centred sum of squares for uint8 (an integer
// oracle), double precision for float
TEST(FeatureMoments, Uint8IsExact) {
  for (const auto& x : {u8_samples(5000, 13, 3, 21), u8_samples(7, 300, 0, 22), u8_samples(1, 2, 0, 23)}) {
    Eigen::VectorXd mean;
    double total = -1;
    feature_moments(x.view(), mean, total);
    ASSERT_EQ(mean.size(), x.d);
    __int128 scaled = 0;  // t^2 * total
    for (int64_t p = 0; p < x.d; ++p) {
      int64_t s = 0;
      for (int64_t j = 0; j < x.t; ++j) s += x.at(p, j);
      ASSERT_EQ(mean[p], static_cast<double>(s) / static_cast<double>(x.t)) << "mean[" << p << "]";
      for (int64_t j = 0; j < x.t; ++j) {
        const int64_t v = x.t * x.at(p, j) - s;
        scaled += static_cast<__int128>(v) * v;
      }
    }
    const double exact = static_cast<double>(scaled) / (static_cast<double>(x.t) * static_cast<double>(x.t));
    EXPECT_NEAR(total, exact, 1e-15 * exact);
  }
}

TEST(FeatureMoments, FloatMatchesDouble) {
  const Eigen::MatrixXf storage = testing::random_f32(5003, 17, 24, 99.0, 101.0);
  const int64_t d = 5000;
  Eigen::VectorXd mean;
  double total = -1;
  feature_moments(SampleView<float>{storage.data(), storage.cols(), d, storage.rows()}, mean, total);
  const testing::Centred c = testing::centre(storage.topRows(d).cast<double>());
  ASSERT_EQ(mean.size(), d);
  for (int64_t p = 0; p < d; ++p) ASSERT_EQ(mean[p], c.mean[p]) << "mean[" << p << "]";
  EXPECT_NEAR(total, c.phi.squaredNorm(), 1e-12 * c.phi.squaredNorm());
}

// constant samples have zero variance, exactly
TEST(FeatureMoments, ConstantSamplesGiveZero) {
  MatrixU8 u(30, 4);
  u.setConstant(77);
  Eigen::MatrixXf f = Eigen::MatrixXf::Constant(30, 4, 0.1f);
  Eigen::VectorXd mean;
  double total = -1;
  feature_moments(SampleView<uint8_t>::from(u), mean, total);
  EXPECT_EQ(total, 0.0);
  EXPECT_EQ(mean, Eigen::VectorXd::Constant(30, 77.0));
  feature_moments(SampleView<float>::from(f), mean, total);
  EXPECT_EQ(total, 0.0);
  EXPECT_EQ(mean, Eigen::VectorXd::Constant(30, double{0.1f}));
}

}  // namespace
}  // namespace mlr::detail
