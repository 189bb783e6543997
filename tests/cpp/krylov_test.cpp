// Tests block Krylov learning (krylov.h) against the SVD in double: the certified
// bounds hold (the Ritz values are lower bounds and within their bounds of the true
// eigenvalues) on decaying, slowly decaying and clustered spectra, wide and tall,
// uint8 and float; blocks, budgets, widening and the whole space; and the same
// iteration over products computed elsewhere (GramProducts).
#include "krylov.h"

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>

#include "centred_data.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

Eigen::VectorXd true_eigenvalues(const Eigen::MatrixXd& x) {
  const testing::Centred c = testing::centre(x);
  return Eigen::BDCSVD<Eigen::MatrixXd>(c.phi).singularValues().array().square();
}

Eigen::VectorXd clustered() {  // pairs of equal singular values
  Eigen::VectorXd s(8);
  s << 900, 900, 600, 600, 400, 400, 250, 250;
  return s;
}

void expect_certified(const KrylovResult& r, const Eigen::VectorXd& lambda, int64_t n, double tolerance) {
  ASSERT_TRUE(r.certified) << "blocks " << r.blocks << ", bounds " << r.bounds.transpose() << ", values "
                           << r.values.transpose();
  ASSERT_EQ(r.values.size(), n);
  for (int64_t i = 0; i < n; ++i) {
    // the reference's own rounding: about 1e-13 of the largest
    const double slack = 1e-13 * lambda[0];
    EXPECT_LE(std::abs(lambda[i] - r.values[i]), r.bounds[i] + slack) << "the bound holds, " << i;
    EXPECT_LE(r.bounds[i], tolerance * r.values[i]) << "certified to the tolerance, " << i;
  }
  EXPECT_EQ(r.passes, 2 * r.blocks);
}

TEST(Krylov, CertifiedBoundsHoldOnEverySpectrum) {
  const std::pair<const char*, Eigen::VectorXd> spectra[] = {
      {"decaying", testing::decaying(12, 1500.0, 0.75)},
      {"slow", testing::decaying(40, 800.0, 0.95)},
      {"clustered", clustered()},
  };
  for (const auto& [name, sigma] : spectra) {
    for (auto [d, t] : {std::pair<int64_t, int64_t>{900, 120}, {60, 800}}) {
      const Eigen::MatrixXd raw = testing::spectrum_data(d, t, sigma, 128.0, 2.0, static_cast<uint64_t>(d + t));
      const MatrixU8 u8 = testing::quantise_u8(raw);
      const Eigen::MatrixXf f32 = ((raw * 256.0).array().round() / 256.0).cast<float>().matrix();
      for (bool bytes : {true, false}) {
        SCOPED_TRACE(std::string(name) + ", d " + std::to_string(d) + ", t " + std::to_string(t) +
                     (bytes ? ", uint8" : ", float"));
        const Eigen::VectorXd lambda = bytes ? true_eigenvalues(u8.cast<double>()) : true_eigenvalues(f32.cast<double>());
        const std::unique_ptr<CentredData> phi = bytes ? centred_data(SampleView<uint8_t>{u8.data(), t, d, d})
                                                       : centred_data(SampleView<float>{f32.data(), t, d, d});
        for (double tolerance : {1e-4, 1e-6}) {
          KrylovOptions o;
          o.n = 5;
          o.block = 8;
          o.tolerance = tolerance;
          expect_certified(block_krylov(*phi, o, {}), lambda, 5, tolerance);
        }
      }
    }
  }
}

TEST(Krylov, BlocksBudgetsAndTheWholeSpace) {
  const MatrixU8 x = testing::quantise_u8(testing::spectrum_data(700, 90, testing::decaying(30, 900.0, 0.9), 128.0,
                                                                2.0, 11));
  const std::unique_ptr<CentredData> phi = centred_data(SampleView<uint8_t>{x.data(), 90, 700, 700});
  KrylovOptions o;
  o.n = 4;
  o.block = 6;
  o.tolerance = 1e-10;
  o.blocks = 1;  // one block, certified or not
  KrylovResult r = block_krylov(*phi, o, {});
  EXPECT_EQ(r.blocks, 1);
  EXPECT_EQ(r.passes, 2);
  EXPECT_FALSE(r.certified);
  o.blocks = 0;
  o.work_limit = 2.5 * 2 * phi->work(6, 1);  // room for two blocks (of one digit)
  r = block_krylov(*phi, o, {});
  EXPECT_GE(r.blocks, 1);
  EXPECT_LE(r.blocks, 2);
  EXPECT_FALSE(r.certified);
  EXPECT_LE(r.work, o.work_limit);
  // a block as wide as the short side spans all of it: exact, in one block
  o.work_limit = 0;
  o.block = 90;
  r = block_krylov(*phi, o, {});
  EXPECT_EQ(r.blocks, 1);
  const Eigen::VectorXd lambda = true_eigenvalues(x.cast<double>());
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(r.values[i], lambda[i], 1e-9 * lambda[i]);
  // a tolerance the products' rounding cannot reach: it stops, uncertified, with
  // bounds that still hold
  o.block = 6;
  o.tolerance = 1e-15;
  r = block_krylov(*phi, o, {});
  EXPECT_FALSE(r.certified);
  EXPECT_LT(r.blocks, 100);
  for (int i = 0; i < 4; ++i) EXPECT_LE(std::abs(lambda[i] - r.values[i]), r.bounds[i] + 1e-13 * lambda[0]);
}

// a fraction of the variance: the count the true eigenvalues give, each certified
TEST(Krylov, FractionOfTheVariance) {
  const MatrixU8 x = testing::quantise_u8(testing::spectrum_data(500, 200, testing::decaying(40, 900.0, 0.85), 128.0,
                                                                1.0, 12));
  const std::unique_ptr<CentredData> phi = centred_data(SampleView<uint8_t>{x.data(), 200, 500, 500});
  const Eigen::VectorXd lambda = true_eigenvalues(x.cast<double>());
  for (double fraction : {0.5, 0.9, 0.99}) {
    SCOPED_TRACE("fraction " + std::to_string(fraction));
    int64_t expected = 0;
    double sum = 0;
    while (sum < fraction * lambda.sum()) sum += lambda[expected++];
    KrylovOptions o;
    o.n = 0;
    o.fraction = fraction;
    o.block = 8;  // the count outgrows the first space at 0.99: the block widens
    const KrylovResult r = block_krylov(*phi, o, {});
    EXPECT_EQ(r.values.size(), expected);
    expect_certified(r, lambda, expected, o.tolerance);
  }
}

// the short side's Gram seen only through its products (mlr.distributed): the same
// certified values on both sides, one pass a block, vectors that are eigenvectors to
// within their residuals, and a fraction's count
TEST(Krylov, GramProductsAloneCertifyTheSameValues) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{900, 120}, {60, 800}}) {
    SCOPED_TRACE("d " + std::to_string(d) + ", t " + std::to_string(t));
    const Eigen::MatrixXd x = testing::spectrum_data(d, t, testing::decaying(12, 1500.0, 0.75), 128.0, 2.0, 21);
    const testing::Centred c = testing::centre(x);
    const Eigen::MatrixXd a = t <= d ? Eigen::MatrixXd(c.phi.transpose() * c.phi) : Eigen::MatrixXd(c.phi * c.phi.transpose());
    const Eigen::VectorXd lambda = true_eigenvalues(x);
    int calls = 0;
    GramProducts g;
    g.side = a.rows();
    g.long_side = std::max(t, d);
    g.max_n = std::min(t - 1, d);
    g.samples_side = t <= d;
    g.total = a.trace();
    g.work_per_column = static_cast<double>(t * d);
    g.apply = [&](const Eigen::MatrixXd& u) {
      ++calls;
      return Eigen::MatrixXd(a * u);
    };
    KrylovOptions o;
    o.n = 5;
    o.block = 8;
    o.tolerance = 1e-8;
    const KrylovResult r = block_krylov(g, o, {});
    ASSERT_TRUE(r.certified) << r.bounds.transpose();
    EXPECT_EQ(r.samples_side, t <= d);
    EXPECT_EQ(r.passes, r.blocks);
    EXPECT_EQ(calls, r.blocks);
    EXPECT_EQ(r.images.size(), 0);
    ASSERT_EQ(r.values.size(), 5);
    ASSERT_EQ(r.vectors.rows(), a.rows());
    for (int64_t i = 0; i < 5; ++i) {
      EXPECT_LE(std::abs(lambda[i] - r.values[i]), r.bounds[i] + 1e-13 * lambda[0]) << i;
      EXPECT_LE(r.bounds[i], o.tolerance * r.values[i]) << i;
      const double residual = (a * r.vectors.col(i) - r.values[i] * r.vectors.col(i)).norm();
      EXPECT_LE(residual, r.residuals[i] + 1e-12 * lambda[0]) << i;
    }
    EXPECT_LT((r.vectors.transpose() * r.vectors - Eigen::MatrixXd::Identity(5, 5)).norm(), 1e-10);

    o.n = 0;
    o.fraction = 0.9;
    int64_t expected = 0;
    for (double sum = 0; sum < 0.9 * lambda.sum();) sum += lambda[expected++];
    const KrylovResult f = block_krylov(g, o, {});
    EXPECT_TRUE(f.certified);
    EXPECT_EQ(f.values.size(), expected);
  }
}

TEST(Krylov, GramProductsThatComeBackWrongAreRefused) {
  const Eigen::MatrixXd a = Eigen::MatrixXd::Identity(20, 20);
  GramProducts g;
  g.side = 20;
  g.long_side = 100;
  g.total = 20;
  g.work_per_column = 2000;
  g.apply = [](const Eigen::MatrixXd& u) { return Eigen::MatrixXd(u.topRows(10)); };
  KrylovOptions o;
  o.n = 3;
  o.block = 4;
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([&] { block_krylov(g, o, {}); },
                                                          "the product of a 20 x 4 block came back 10 x 4"));
  g.apply = [](const Eigen::MatrixXd& u) {
    Eigen::MatrixXd y = u;
    y(0, 0) = std::nan("");
    return y;
  };
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([&] { block_krylov(g, o, {}); },
                                                          "came back 20 x 4, not finite"));
  g.apply = [&](const Eigen::MatrixXd& u) { return Eigen::MatrixXd(a * u); };
  g.total = 0;
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([&] { block_krylov(g, o, {}); }, "total 0"));
  g.total = 20;
  g.perturbation = -1;
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([&] { block_krylov(g, o, {}); }, "perturbation -1"));
  // a perturbation is added to every bound
  g.perturbation = 0.5;
  const KrylovResult r = block_krylov(g, o, {});
  for (int64_t i = 0; i < r.bounds.size(); ++i) EXPECT_GE(r.bounds[i], 0.5);
}

}  // namespace
}  // namespace mlr::detail
