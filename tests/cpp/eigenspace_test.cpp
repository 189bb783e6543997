// Tests Eigenspace (eigenspace.h): project, reconstruct and reconstruction_error
// against double loops, for uint8 and float, one sample and batches; validation.
#include "mlr/eigenspace.h"

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>

#include "mlr/learn.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::Rng;
using testing::throws_with;

// an eigenspace of d features and n components with random orthonormal components
Eigenspace random_eigenspace(int64_t d, int64_t n, uint64_t seed) {
  Rng rng(seed);
  Eigen::VectorXf mean(d);
  for (int64_t p = 0; p < d; ++p) mean[p] = static_cast<float>(rng.uniform(0, 255));
  const Eigen::MatrixXf components = testing::random_orthonormal(d, n, rng).cast<float>();
  Eigen::VectorXd sigma(n);
  for (int64_t k = 0; k < n; ++k) sigma[k] = 100.0 / static_cast<double>(k + 1);
  return Eigenspace(mean, components, sigma, 100, sigma.squaredNorm() * 2, Preprocess::vector(d));
}

// the oracle, in double from the model's own float values
struct Naive {
  Eigen::MatrixXd omega;     // n x m
  Eigen::VectorXd residual;  // m
  Eigen::VectorXd scale;     // |x - mu| per sample
};

Naive naive(const Eigenspace& e, const Eigen::MatrixXd& x) {
  const Eigen::MatrixXd c = e.components().cast<double>();
  const Eigen::MatrixXd centred = x.colwise() - e.mean().cast<double>();
  Naive out;
  out.omega = c.transpose() * centred;
  out.residual = (centred - c * out.omega).colwise().norm().transpose();
  out.scale = centred.colwise().norm().transpose();
  return out;
}

void expect_projection(const Eigen::MatrixXf& got, const Naive& expected) {
  ASSERT_EQ(got.rows(), expected.omega.rows());
  ASSERT_EQ(got.cols(), expected.omega.cols());
  for (int64_t j = 0; j < got.cols(); ++j) {
    for (int64_t k = 0; k < got.rows(); ++k) {
      EXPECT_NEAR(got(k, j), expected.omega(k, j), 1e-6 * expected.scale[j])
          << "omega(" << k << ", " << j << ")";
    }
  }
}

void expect_residuals(const float* got, const Naive& expected) {
  for (int64_t j = 0; j < expected.residual.size(); ++j) {
    EXPECT_NEAR(got[j], expected.residual[j], 1e-6 * expected.residual[j] + 1e-9 * expected.scale[j])
        << "sample " << j;
  }
}

// uint8 and float samples, one and several, small d and d above the 2048-value
// chunks of the projection loop, through both entry points
TEST(Eigenspace, ProjectAndResidualMatchDoubleLoops) {
  for (int64_t d : {37, 5000}) {
    const Eigenspace e = random_eigenspace(d, 4, static_cast<uint64_t>(d));
    for (int64_t m : {1, 9}) {
      SCOPED_TRACE("d " + std::to_string(d) + ", " + std::to_string(m) + " samples");
      const MatrixU8 u8 = testing::random_u8(d, m, static_cast<uint64_t>(d + m));
      const Eigen::MatrixXf f32 = testing::random_f32(d, m, static_cast<uint64_t>(d + m + 1), -50, 300);
      const Naive nu = naive(e, u8.cast<double>()), nf = naive(e, f32.cast<double>());
      expect_projection(e.project(u8), nu);
      expect_projection(e.project(f32), nf);
      expect_residuals(e.reconstruction_error(u8).data(), nu);
      expect_residuals(e.reconstruction_error(f32).data(), nf);
      // into caller-owned memory: sample j's coordinates at out + j * n; samples
      // further apart than d
      MatrixU8 wide_u8 = MatrixU8::Constant(d + 3, m, 7);
      wide_u8.topRows(d) = u8;
      Eigen::MatrixXf wide_f32 = Eigen::MatrixXf::Constant(d + 5, m, std::numeric_limits<float>::quiet_NaN());
      wide_f32.topRows(d) = f32;
      Eigen::MatrixXf out(4, m);
      e.project(SampleView<uint8_t>{wide_u8.data(), m, d, d + 3}, out.data());
      expect_projection(out, nu);
      e.project(SampleView<float>{wide_f32.data(), m, d, d + 5}, out.data());
      expect_projection(out, nf);
      std::vector<float> residual(m);
      e.reconstruction_error(SampleView<uint8_t>{wide_u8.data(), m, d, d + 3}, residual.data());
      expect_residuals(residual.data(), nu);
      e.reconstruction_error(SampleView<float>{wide_f32.data(), m, d, d + 5}, residual.data());
      expect_residuals(residual.data(), nf);
    }
  }
}

// reconstruct: mu + nu w, against double
TEST(Eigenspace, ReconstructMatchesDouble) {
  const Eigenspace e = random_eigenspace(60, 3, 1);
  Rng rng(2);
  const Eigen::MatrixXf w = (testing::gaussian(3, 5, rng) * 40.0).cast<float>();
  const Eigen::MatrixXf got = e.reconstruct(w);
  const Eigen::MatrixXd expected =
      (e.components().cast<double>() * w.cast<double>()).colwise() + e.mean().cast<double>();
  ASSERT_EQ(got.rows(), 60);
  ASSERT_EQ(got.cols(), 5);
  EXPECT_LE((got.cast<double>() - expected).cwiseAbs().maxCoeff(), 1e-4);
}

// a point of the eigenspace projects to its coordinates and lies at distance ~0
TEST(Eigenspace, PointsOfTheSpaceRoundTrip) {
  const Eigenspace e = random_eigenspace(200, 5, 3);
  Rng rng(4);
  const Eigen::MatrixXf w = (testing::gaussian(5, 6, rng) * 30.0).cast<float>();
  const Eigen::MatrixXf x = e.reconstruct(w);
  const Eigen::MatrixXf back = e.project(x);
  EXPECT_LE((back - w).cwiseAbs().maxCoeff(), 1e-3);
  const Eigen::VectorXf residual = e.reconstruction_error(x);
  EXPECT_LE(residual.maxCoeff(), 1e-3);
}

// the training samples of a learned model project to coordinates whose scatter
// is diag(Lambda^2): the components are the principal axes
TEST(Eigenspace, TrainingCoordinatesAreDecorrelated) {
  const MatrixU8 x =
      testing::quantise_u8(testing::spectrum_data(300, 80, testing::decaying(6, 1500.0, 0.6), 128.0, 1.0, 5));
  LearnOptions o;
  o.n_components = 4;
  const Eigenspace e = learn(x, o);
  const Eigen::MatrixXd omega = e.project(x).cast<double>();
  const Eigen::MatrixXd scatter = omega * omega.transpose();
  const double top = e.eigenvalues()[0];
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      EXPECT_NEAR(scatter(i, j), i == j ? e.eigenvalues()[i] : 0.0, 1e-5 * top)
          << "(" << i << ", " << j << ")";
    }
  }
  EXPECT_LE(omega.rowwise().mean().cwiseAbs().maxCoeff(), 1e-3 * std::sqrt(top));
}

// an empty batch is fine; a batch of the wrong length is not
TEST(Eigenspace, ChecksSampleLengths) {
  const Eigenspace e = random_eigenspace(37, 4, 6);
  EXPECT_EQ(e.project(MatrixU8(37, 0)).cols(), 0);
  const MatrixU8 short_u8 = testing::random_u8(36, 2, 7);
  const Eigen::MatrixXf long_f32 = testing::random_f32(38, 2, 8);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { e.project(short_u8); },
                                                 "project: expected samples of 37 features, got 36"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { e.project(long_f32); },
                                                 "expected samples of 37 features, got 38"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { e.reconstruction_error(short_u8); },
                                         "reconstruction_error: expected samples of 37 features, got 36"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { e.reconstruction_error(long_f32); }, "got 38"));
  float out[8];
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { e.project(SampleView<uint8_t>{short_u8.data(), 2, 36, 36}, out); }, "got 36"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { e.reconstruct(Eigen::MatrixXf::Zero(5, 1)); },
                                                 "reconstruct: expected coordinates of 4 components, got 5"));
}

// accessors: eigenvalues are Lambda^2, the ratio divides by the total variance
TEST(Eigenspace, EigenvaluesAndExplainedVariance) {
  const Eigen::VectorXd sigma = (Eigen::VectorXd(3) << 4, 2, 1).finished();
  const Eigenspace e(Eigen::VectorXf::Zero(5), Eigen::MatrixXf::Identity(5, 3), sigma, 10, 42.0,
                     Preprocess::vector(5));
  EXPECT_EQ(e.eigenvalues(), (Eigen::VectorXd(3) << 16, 4, 1).finished());
  EXPECT_EQ(e.explained_variance_ratio(), (Eigen::VectorXd(3) << 16 / 42.0, 4 / 42.0, 1 / 42.0).finished());
  EXPECT_EQ(e.n_features(), 5);
  EXPECT_EQ(e.n_components(), 3);
  EXPECT_EQ(e.n_samples(), 10);
  EXPECT_EQ(e.total_variance(), 42.0);
}

// the constructor checks every part and names what is wrong
TEST(Eigenspace, ConstructorValidates) {
  const Eigen::VectorXf mean = Eigen::VectorXf::Zero(10);
  const Eigen::MatrixXf comps = Eigen::MatrixXf::Identity(10, 3);
  const Eigen::VectorXd sigma = (Eigen::VectorXd(3) << 3, 2, 1).finished();
  const Preprocess pre = Preprocess::vector(10);
  auto make = [&](Eigen::VectorXf m, Eigen::MatrixXf c, Eigen::VectorXd s, int64_t t, double total,
                  Preprocess p) { return [=] { (void)Eigenspace(m, c, s, t, total, p); }; };
  EXPECT_NO_THROW((void)Eigenspace(mean, comps, sigma, 5, 14.0, pre));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      make(Eigen::VectorXf(), Eigen::MatrixXf(0, 3), sigma, 5, 14, Preprocess::vector(1)),
      "expected a mean of at least 1 feature, got 0"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>(make(mean, Eigen::MatrixXf::Identity(9, 3), sigma, 5, 14, pre),
                                         "expected components of 10 features, got 9"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>(make(mean, Eigen::MatrixXf(10, 0), Eigen::VectorXd(), 5, 14, pre),
                                         "expected at least 1 component, got 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(mean, comps, sigma.head(2), 5, 14, pre),
                                                 "expected 3 singular values, got 2"));
  Eigen::VectorXf nan_mean = mean;
  nan_mean[4] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(nan_mean, comps, sigma, 5, 14, pre), "must be finite"));
  Eigen::MatrixXf inf_comps = comps;
  inf_comps(2, 1) = std::numeric_limits<float>::infinity();
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(mean, inf_comps, sigma, 5, 14, pre), "must be finite"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      make(mean, comps, (Eigen::VectorXd(3) << 3, 2, -1).finished(), 5, 14, pre), "finite and >= 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      make(mean, comps, (Eigen::VectorXd(3) << 3, std::nan(""), 1).finished(), 5, 14, pre),
      "finite and >= 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      make(mean, comps, (Eigen::VectorXd(3) << 2, 3, 1).finished(), 5, 14, pre), "must decrease"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(mean, comps, sigma, 0, 14, pre),
                                                 "expected n_samples >= 1, got 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(mean, comps, sigma, 5, 13.9, pre), "total_variance"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>(make(mean, comps, sigma, 5, std::nan(""), pre), "total_variance"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(mean, comps, sigma, 5, 14, Preprocess::vector(12)),
                                                 "the preprocessing produces 12 features, expected 10"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(make(mean, comps, sigma, 5, 14, Preprocess()),
                                                 "the preprocessing produces 0 features, expected 10"));
  // an image transform of the right size is as good as a vector one
  EXPECT_NO_THROW((void)Eigenspace(mean, comps, sigma, 5, 14.0, Preprocess::image(2, 5, 1, false)));
}

}  // namespace
}  // namespace mlr
