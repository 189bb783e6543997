// Tests learn() (learn.h): exact and randomized, uint8 and float, wide and tall, against
// Eigen's BDCSVD of the centred double matrix; argument checking; retained variance.
#include "mlr/learn.h"

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include "mlr/cpu.h"
#include "mlr/error.h"
#include "mlr/parallel.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::throws_with;

// the ground truth: the SVD of phi = X - mu 1^T in double
struct Truth {
  Eigen::VectorXd mean;
  Eigen::VectorXd sigma;  // decreasing
  Eigen::MatrixXd u;      // d x min(t, d)
  double total = 0;
};

Truth truth_of(const Eigen::MatrixXd& x) {
  const testing::Centred c = testing::centre(x);
  Eigen::BDCSVD<Eigen::MatrixXd> svd(c.phi, Eigen::ComputeThinU);
  return {c.mean, svd.singularValues(), svd.matrixU(), c.phi.squaredNorm()};
}

// data with a decaying spectrum (sigma_i = 1500 * 0.75^i over a noise floor)
// around 128, as uint8 and as float in multiples of 1/256 (so that the mean is
// exactly representable by sums in double)
Eigen::MatrixXd decaying_data(int64_t d, int64_t t, uint64_t seed) {
  return testing::spectrum_data(d, t, testing::decaying(10, 1500.0, 0.75), 128.0, 2.0, seed);
}

MatrixU8 as_u8(const Eigen::MatrixXd& x) { return testing::quantise_u8(x); }

Eigen::MatrixXf as_f32(const Eigen::MatrixXd& x) {
  return ((x * 256.0).array().round() / 256.0).cast<float>().matrix();
}

LearnOptions options(int64_t n, LearnMethod method) {
  LearnOptions o;
  o.n_components = n;
  o.method = method;
  return o;
}

struct Tolerance {
  double eigenvalue;  // relative, per eigenvalue
  double angle;       // radians, largest principal angle between the subspaces
  double total;       // relative, the total variance
};

// uint8 Grams are exact; float Grams take float products (so their trace is good to
// about 1e-7); randomized learning sums the variance in double in its own pass
constexpr Tolerance kExact{1e-6, 1e-4, 1e-12};
constexpr Tolerance kExactFloat{1e-6, 1e-4, 1e-6};
// randomized: eigenvalues certified to 1e-6 put the components within about the
// square root of that (the residual over the gap)
constexpr Tolerance kRandomized{1e-4, 1e-3, 1e-12};

// everything learn() promises about a model of the samples whose truth is `truth`
void expect_model(const Eigenspace& e, const Truth& truth, int64_t t, int64_t n, Tolerance tol,
                  bool exact_mean) {
  const int64_t d = truth.mean.size();
  ASSERT_EQ(e.n_features(), d);
  ASSERT_EQ(e.n_components(), n);
  EXPECT_EQ(e.n_samples(), t);
  // eigenvalues lambda = Lambda^2
  for (int64_t i = 0; i < n; ++i) {
    const double expected = truth.sigma[i] * truth.sigma[i];
    EXPECT_LE(std::abs(e.eigenvalues()[i] - expected), tol.eigenvalue * expected) << "eigenvalue " << i;
  }
  EXPECT_NEAR(e.total_variance(), truth.total, tol.total * truth.total);
  // the mean: the exact mean rounded to float (the data's sums are exact in double)
  for (int64_t p = 0; p < d; ++p) {
    if (exact_mean) {
      ASSERT_EQ(e.mean()[p], static_cast<float>(truth.mean[p])) << "mean[" << p << "]";
    } else {
      ASSERT_NEAR(e.mean()[p], truth.mean[p], 1e-6 * std::abs(truth.mean[p])) << "mean[" << p << "]";
    }
  }
  const Eigen::MatrixXd c = e.components().cast<double>();
  EXPECT_LE(testing::orthonormality_error(c), 1e-5) << "components are orthonormal";
  EXPECT_LE(testing::largest_principal_angle(c, truth.u.leftCols(n)), tol.angle);
  // the sign rule: each component's largest-magnitude entry is positive
  for (int64_t k = 0; k < n; ++k) {
    Eigen::Index at;
    c.col(k).cwiseAbs().maxCoeff(&at);
    EXPECT_GT(c(at, k), 0.0) << "component " << k << " at feature " << at;
  }
  EXPECT_EQ(e.preprocess(), Preprocess::vector(d));
}

// exact learning, uint8, the t x t side (t < d) and the d x d side (t > d), on
// every kernel level
TEST(Learn, ExactUint8WideAndTallOnEveryLevel) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{400, 60}, {50, 700}}) {
    const MatrixU8 x = as_u8(decaying_data(d, t, static_cast<uint64_t>(d)));
    const Truth truth = truth_of(x.cast<double>());
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", d " + std::to_string(d) + ", t " + std::to_string(t));
      testing::ScopedIsa cap(isa);
      expect_model(learn(x, options(5, LearnMethod::kExact)), truth, t, 5, kExact, true);
    }
  }
}

TEST(Learn, ExactFloatWideAndTallOnEveryLevel) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{400, 60}, {50, 700}}) {
    const Eigen::MatrixXf x = as_f32(decaying_data(d, t, static_cast<uint64_t>(d) + 1));
    const Truth truth = truth_of(x.cast<double>());
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", d " + std::to_string(d) + ", t " + std::to_string(t));
      testing::ScopedIsa cap(isa);
      expect_model(learn(x, options(5, LearnMethod::kExact)), truth, t, 5, kExactFloat, true);
    }
  }
}

// exact learning on random data without structure (close eigenvalues): the exact
// method does not care about gaps
TEST(Learn, ExactOnUnstructuredData) {
  const MatrixU8 wide = testing::random_u8(300, 40, 1);
  expect_model(learn(wide, options(8, LearnMethod::kExact)), truth_of(wide.cast<double>()), 40, 8, kExact,
               true);
  const Eigen::MatrixXf tall = testing::random_f32(30, 500, 2);
  expect_model(learn(tall, options(8, LearnMethod::kExact)), truth_of(tall.cast<double>()), 500, 8,
               kExactFloat, true);
}

// randomized learning on data with a decaying spectrum, uint8 and float, wide and tall,
// on every kernel level; adaptive and fixed power iterations
TEST(Learn, RandomizedMatchesSvd) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{400, 60}, {50, 700}}) {
    SCOPED_TRACE("d " + std::to_string(d) + ", t " + std::to_string(t));
    const Eigen::MatrixXd raw = decaying_data(d, t, static_cast<uint64_t>(t));
    const MatrixU8 u8 = as_u8(raw);
    const Eigen::MatrixXf f32 = as_f32(raw);
    const Truth truth_u8 = truth_of(u8.cast<double>()), truth_f32 = truth_of(f32.cast<double>());
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa));
      testing::ScopedIsa cap(isa);
      expect_model(learn(u8, options(5, LearnMethod::kRandomized)), truth_u8, t, 5, kRandomized, true);
      expect_model(learn(f32, options(5, LearnMethod::kRandomized)), truth_f32, t, 5, kRandomized, true);
    }
    LearnOptions fixed = options(5, LearnMethod::kRandomized);
    fixed.power_iterations = 4;
    expect_model(learn(u8, fixed), truth_u8, t, 5, kRandomized, true);
  }
}

// kAuto is exact at these sizes: the same model as kExact, bit for bit
TEST(Learn, AutoIsExactBelowTheLimit) {
  const MatrixU8 x = as_u8(decaying_data(200, 30, 3));
  const Eigenspace a = learn(x, options(4, LearnMethod::kAuto));
  const Eigenspace b = learn(x, options(4, LearnMethod::kExact));
  EXPECT_EQ(a.singular_values(), b.singular_values());
  EXPECT_EQ(a.components(), b.components());
  EXPECT_EQ(a.mean(), b.mean());
}

// kAuto on uint8 predicts the randomized method cheaper for wide data with few
// components, runs it within half the exact cost and reports it; when that budget
// cannot certify, the model is the exact method's, bit for bit; float data are exact,
// and so is uint8 on the levels above AVX2
TEST(Learn, AutoPredictsTheFasterMethodAndFallsBack) {
  // auto weighs the randomized method on the AVX2 and scalar levels
  testing::ScopedIsa cap(std::min(detected_isa(), Isa::kAvx2));
  const Eigen::MatrixXd raw = decaying_data(3000, 700, 13);
  const MatrixU8 x = as_u8(raw);
  const Truth truth = truth_of(x.cast<double>());
  LearnReport report;
  LearnOptions o = options(2, LearnMethod::kAuto);
  o.report = &report;
  const Eigenspace a = learn(x, o);
  EXPECT_EQ(report.method, LearnMethod::kRandomized);
  EXPECT_FALSE(report.fell_back);
  EXPECT_TRUE(report.certified);
  EXPECT_LE(report.bound, 1e-6);
  EXPECT_EQ(report.passes, 1 + 2 * report.blocks);  // moments and blocks
  expect_model(a, truth, 700, 2, kRandomized, true);
  for (int i = 0; i < 2; ++i) {
    const double lambda = truth.sigma[i] * truth.sigma[i];
    EXPECT_LE(lambda - a.eigenvalues()[i], 1e-6 * lambda * (1 + 1e-9)) << "within the tolerance, " << i;
  }

  o.tolerance = 1e-12;
  o.power_iterations = 0;  // one block: not certified to 1e-12
  const Eigenspace b = learn(x, o);
  EXPECT_EQ(report.method, LearnMethod::kExact);
  EXPECT_TRUE(report.fell_back);
  EXPECT_EQ(report.blocks, 1);
  EXPECT_EQ(report.passes, 1 + 2 + 2);
  const Eigenspace exact = learn(x, options(2, LearnMethod::kExact));
  EXPECT_EQ(b.singular_values(), exact.singular_values());
  EXPECT_EQ(b.components(), exact.components());

  LearnOptions f = options(2, LearnMethod::kAuto);
  f.report = &report;
  learn(as_f32(raw), f);
  EXPECT_EQ(report.method, LearnMethod::kExact);
  EXPECT_FALSE(report.fell_back);
  EXPECT_EQ(report.passes, 2);
  for (Isa isa : supported_isas()) {
    if (isa <= Isa::kAvx2) continue;
    testing::ScopedIsa above(isa);
    learn(x, f);
    EXPECT_EQ(report.method, LearnMethod::kExact) << isa_name(isa);
  }
}

// samples further apart than their length (a view into a wider buffer), through
// both the Eigen::Ref and the raw-view entry points, give the contiguous result
TEST(Learn, StridedSamplesGiveTheSameModel) {
  const MatrixU8 x = as_u8(decaying_data(120, 25, 4));
  MatrixU8 wider = MatrixU8::Constant(127, 25, 255);
  wider.topRows(120) = x;
  const Eigen::Map<const MatrixU8, 0, Eigen::OuterStride<>> view(wider.data(), 120, 25,
                                                                 Eigen::OuterStride<>(127));
  for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
    const Eigenspace a = learn(x, options(4, method));
    const Eigenspace b = learn(SamplesRef<uint8_t>(view), options(4, method));
    const Eigenspace c = learn(SampleView<uint8_t>{wider.data(), 25, 120, 127}, options(4, method));
    for (const Eigenspace* other : {&b, &c}) {
      EXPECT_EQ(other->mean(), a.mean());
      EXPECT_LE((other->singular_values() - a.singular_values()).cwiseAbs().maxCoeff(),
                1e-12 * a.singular_values()[0]);
      EXPECT_LE((other->components() - a.components()).cwiseAbs().maxCoeff(), 1e-6);
    }
  }
}

// the same input and seed give the same model, bit for bit
TEST(Learn, SameInputSameModel) {
  const MatrixU8 x = as_u8(decaying_data(300, 50, 5));
  for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
    SCOPED_TRACE(method == LearnMethod::kExact ? "exact" : "randomized");
    LearnOptions o = options(6, method);
    o.seed = 99;
    const Eigenspace a = learn(x, o), b = learn(x, o);
    EXPECT_EQ(a.singular_values(), b.singular_values());
    EXPECT_EQ(a.components(), b.components());
    EXPECT_EQ(a.total_variance(), b.total_variance());
    // another seed: another sketch, the same model to the tolerance
    o.seed = 100;
    const Eigenspace c = learn(x, o);
    EXPECT_LE((c.singular_values() - a.singular_values()).cwiseAbs().maxCoeff(),
              1e-6 * a.singular_values()[0]);
  }
}

// the thread count does not change an exact model, bit for bit (every Gram tile and
// feature block is summed in a fixed order); randomized learning sums per-thread
// partial products, so there it changes only the last bits
TEST(Learn, ThreadCountDoesNotChangeTheModel) {
  const testing::DefaultThreads restore;
  for (auto [d, t] : {std::pair<int64_t, int64_t>{3000, 70}, {40, 3000}}) {
    const Eigen::MatrixXd raw = decaying_data(d, t, 6);
    const MatrixU8 u8 = as_u8(raw);
    const Eigen::MatrixXf f32 = as_f32(raw);
    for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
      set_num_threads(1);
      const Eigenspace u8_alone = learn(u8, options(5, method)), f32_alone = learn(f32, options(5, method));
      for (int threads : {2, 3}) {
        SCOPED_TRACE("d " + std::to_string(d) + ", " + std::to_string(threads) + " threads" +
                     (method == LearnMethod::kExact ? ", exact" : ", randomized"));
        set_num_threads(threads);
        for (const auto& [alone, model] : {std::pair{&u8_alone, learn(u8, options(5, method))},
                                           std::pair{&f32_alone, learn(f32, options(5, method))}}) {
          EXPECT_EQ(model.mean(), alone->mean());
          if (method == LearnMethod::kExact) {
            EXPECT_EQ(model.singular_values(), alone->singular_values());
            EXPECT_EQ(model.components(), alone->components());
            EXPECT_EQ(model.total_variance(), alone->total_variance());
          } else {
            EXPECT_LE((model.singular_values() - alone->singular_values()).cwiseAbs().maxCoeff(),
                      1e-12 * alone->singular_values()[0]);
            EXPECT_LE((model.components() - alone->components()).cwiseAbs().maxCoeff(), 1e-6);
          }
        }
      }
    }
  }
}

// the smallest cases: two samples (one component) and one feature
TEST(Learn, SmallestShapes) {
  Eigen::MatrixXf two(3, 2);
  two << 1, 3, 2, 2, 5, 1;  // x1 - x0 = (2, 0, -4)
  const Eigenspace e = learn(two);
  ASSERT_EQ(e.n_components(), 1);
  EXPECT_NEAR(e.singular_values()[0], std::sqrt(20.0 / 2.0), 1e-6);
  EXPECT_NEAR(std::abs(e.components()(0, 0)), 2.0 / std::sqrt(20.0), 1e-6);
  EXPECT_NEAR(e.components()(2, 0), 4.0 / std::sqrt(20.0), 1e-6);  // the sign rule makes -4's entry positive
  const MatrixU8 one = testing::random_u8(1, 9, 6);
  const Eigenspace f = learn(one, options(1, LearnMethod::kExact));
  EXPECT_EQ(f.components()(0, 0), 1.0f);
  EXPECT_NEAR(f.singular_values()[0], std::sqrt(truth_of(one.cast<double>()).total), 1e-9);
}

// rank-deficient data asked for more components than its rank: the extra
// components are still orthonormal, and the real ones are right
TEST(Learn, MoreComponentsThanTheRank) {
  testing::Rng rng(7);
  const int64_t d = 200, t = 30;
  Eigen::MatrixXi patterns(d, 3);
  for (int64_t i = 0; i < patterns.size(); ++i) patterns.data()[i] = static_cast<int>(rng.integer(0, 20));
  MatrixU8 x(d, t);
  for (int64_t j = 0; j < t; ++j) {
    const Eigen::Vector3i w(static_cast<int>(rng.integer(0, 4)), static_cast<int>(rng.integer(0, 4)),
                            static_cast<int>(rng.integer(0, 4)));
    x.col(j) = (patterns * w).cast<uint8_t>();
  }
  const Truth truth = truth_of(x.cast<double>());
  for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
    SCOPED_TRACE(method == LearnMethod::kExact ? "exact" : "randomized");
    const Eigenspace e = learn(x, options(6, method));
    ASSERT_EQ(e.n_components(), 6);
    const Eigen::MatrixXd c = e.components().cast<double>();
    EXPECT_LE(testing::orthonormality_error(c), 1e-5);
    EXPECT_LE(testing::largest_principal_angle(c.leftCols(3), truth.u.leftCols(3)), 1e-4);
    for (int64_t i = 3; i < 6; ++i) EXPECT_LE(e.singular_values()[i], 1e-6 * e.singular_values()[0]);
  }
}

// retained variance: the smallest count whose eigenvalues reach the fraction of
// the total, on both methods and both sides; the default is 0.95
TEST(Learn, RetainedVarianceChoosesTheSmallestCount) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{400, 60}, {50, 700}}) {
    const MatrixU8 x = as_u8(decaying_data(d, t, 8));
    const Truth truth = truth_of(x.cast<double>());
    const Eigen::VectorXd lambda = truth.sigma.array().square();
    std::vector<double> cumulative(lambda.size());
    double sum = 0;
    for (int64_t i = 0; i < lambda.size(); ++i) cumulative[i] = (sum += lambda[i]) / truth.total;
    auto count_for = [&](double fraction) {
      int64_t n = 0;
      while (cumulative[n] < fraction) ++n;
      return n + 1;
    };
    // fractions half-way between two cumulative sums, far from either
    for (int64_t expected : {1, 2, 4, 7}) {
      const double below = expected > 1 ? cumulative[expected - 2] : 0.0;
      const double fraction = (below + cumulative[expected - 1]) / 2;
      ASSERT_EQ(count_for(fraction), expected);
      for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
        SCOPED_TRACE("d " + std::to_string(d) + ", fraction " + std::to_string(fraction) +
                     (method == LearnMethod::kExact ? ", exact" : ", randomized"));
        LearnOptions o;
        o.retained_variance = fraction;
        o.method = method;
        LearnReport report;
        o.report = &report;
        const Eigenspace e = learn(x, o);
        EXPECT_EQ(e.n_components(), expected) << "certified " << report.certified << ", bound " << report.bound
                                              << ", blocks " << report.blocks;
        const Eigen::VectorXd ratio = e.explained_variance_ratio();
        EXPECT_GE(ratio.sum(), fraction);
        EXPECT_LT(ratio.head(expected - 1).sum(), fraction);
      }
    }
    LearnOptions defaults;
    const int64_t n95 = count_for(0.95);
    ASSERT_GT(std::abs(cumulative[n95 - 1] - 0.95), 1e-6);
    EXPECT_EQ(learn(x, defaults).n_components(), n95) << "the default keeps 95%";
    // all of it: as many components as there are (t - 1 on the samples side, d otherwise)
    LearnOptions all;
    all.retained_variance = 1.0;
    all.method = LearnMethod::kExact;
    EXPECT_EQ(learn(x, all).n_components(), std::min(t - 1, d));
  }
}

// progress: from 0 to 1, never backwards, always on the calling thread; a callback
// that throws cancels learning and its exception reaches the caller
TEST(Learn, ReportsProgressAndCanBeCancelled) {
  const MatrixU8 x = as_u8(decaying_data(3000, 40, 9));
  for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
    SCOPED_TRACE(method == LearnMethod::kExact ? "exact" : "randomized");
    std::vector<double> seen;
    bool other_thread = false;
    const auto caller = std::this_thread::get_id();
    LearnOptions o = options(3, method);
    o.progress = [&](double f) {
      seen.push_back(f);
      if (std::this_thread::get_id() != caller) other_thread = true;
    };
    learn(x, o);
    ASSERT_GE(seen.size(), 2u);
    EXPECT_EQ(seen.front(), 0.0);
    EXPECT_EQ(seen.back(), 1.0);
    for (size_t i = 1; i < seen.size(); ++i) EXPECT_GE(seen[i], seen[i - 1]) << "report " << i;
    EXPECT_FALSE(other_thread);
    o.progress = [](double f) {
      if (f > 0.3) throw std::runtime_error("cancelled by the user");
    };
    EXPECT_TRUE(throws_with<std::runtime_error>([&] { learn(x, o); }, "cancelled by the user"));
    // and learning works afterwards
    o.progress = nullptr;
    EXPECT_EQ(learn(x, o).n_components(), 3);
  }
}

// bad arguments: std::invalid_argument naming the bad value
TEST(Learn, RejectsBadShapesAndCounts) {
  const MatrixU8 x = testing::random_u8(10, 5, 10);
  const MatrixU8 one = testing::random_u8(10, 1, 11);
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { learn(one); }, "expected at least 2 samples, got 1 samples of 10 features"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(SampleView<uint8_t>{x.data(), 0, 10, 10}); },
                                                 "got 0 samples"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(SampleView<uint8_t>{nullptr, 5, 10, 10}); },
                                                 "non-empty"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(SampleView<uint8_t>{x.data(), 5, 10, 9}); },
                                                 "stride 9 < 10"));
  // n_components in [1, min(t - 1, d)]; 0 means "choose by retained variance"
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { learn(x, options(5, LearnMethod::kExact)); }, "[1, 4]"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { learn(x, options(5, LearnMethod::kExact)); }, "got 5"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { learn(x, options(-1, LearnMethod::kExact)); }, "got -1"));
  const MatrixU8 narrow = testing::random_u8(3, 20, 12);  // min(t - 1, d) = d = 3
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(narrow, options(4, LearnMethod::kRandomized)); },
                                                 "[1, 3]"));
  EXPECT_EQ(learn(narrow, options(3, LearnMethod::kExact)).n_components(), 3);
  EXPECT_EQ(learn(x, options(4, LearnMethod::kExact)).n_components(), 4);
}

TEST(Learn, RejectsBadRetainedVariance) {
  const MatrixU8 x = testing::random_u8(10, 8, 13);
  auto with = [](double fraction) {
    LearnOptions o;
    o.retained_variance = fraction;
    return o;
  };
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, with(1.5)); }, "got 1.5"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, with(-0.25)); }, "got -0.25"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, with(-0.0)); },
                                                 "retained_variance must be in (0, 1]"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, with(std::nan(""))); }, "got nan"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { learn(x, with(std::numeric_limits<double>::infinity())); }, "got inf"));
  // both a count and a fraction
  LearnOptions both;
  both.n_components = 3;
  both.retained_variance = 0.5;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, both); }, "not both (got 3 and 0.5"));
  // randomized knobs
  LearnOptions o = options(2, LearnMethod::kRandomized);
  o.oversampling = -1;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, o); }, "got -1 and -1"));
  o.oversampling = 0;
  o.power_iterations = -2;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, o); }, "got 0 and -2"));
  o.power_iterations = -1;
  for (double tolerance : {0.0, 1.0, -1e-6, std::nan("")}) {
    o.tolerance = tolerance;
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(x, o); }, "tolerance must be in (0, 1)"));
  }
  // a preprocessing that does not produce d features
  LearnOptions p;
  p.preprocess = Preprocess::vector(12);
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { learn(x, p); }, "produces 12 features, the data has 10"));
}

// NaN and Inf in float data: the message names the value and where it is, for
// both methods and both sides
TEST(Learn, RejectsNonFiniteFloatData) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{30, 10}, {6, 40}}) {
    for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                      -std::numeric_limits<float>::infinity()}) {
      Eigen::MatrixXf x = testing::random_f32(d, t, 14);
      x(4, 3) = bad;
      const std::string value = std::isnan(bad) ? "nan" : (bad > 0 ? "inf" : "-inf");
      for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
        SCOPED_TRACE("d " + std::to_string(d) + ", " + value +
                     (method == LearnMethod::kExact ? ", exact" : ", randomized"));
        EXPECT_TRUE(throws_with<std::invalid_argument>(
            [&] { learn(x, options(2, method)); },
            "expected finite values, got " + value + " at sample 3, feature 4"));
      }
    }
  }
}

// identical samples have no eigenspace
TEST(Learn, RejectsConstantData) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{30, 10}, {6, 40}}) {
    const MatrixU8 u8 = MatrixU8::Constant(d, t, 200);
    const Eigen::MatrixXf f32 = Eigen::MatrixXf::Constant(d, t, 0.1f);
    const std::string message = "all " + std::to_string(t) + " samples are identical";
    for (LearnMethod method : {LearnMethod::kExact, LearnMethod::kRandomized}) {
      SCOPED_TRACE("d " + std::to_string(d) + (method == LearnMethod::kExact ? ", exact" : ", randomized"));
      EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(u8, options(2, method)); }, message));
      EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn(f32, options(2, method)); }, message));
    }
  }
}

// the two-halves tests' data: uint8 samples (wide or tall), centred, and the Gram of
// the smaller side with its trace
struct GramCase {
  MatrixU8 x;
  testing::Centred c;
  bool wide;
  Eigen::MatrixXd gram;
  double trace;
  GramCase(int64_t d, int64_t t)
      : x(as_u8(decaying_data(d, t, static_cast<uint64_t>(d) + 7))),
        c(testing::centre(x.cast<double>())),
        wide(t <= d),
        gram(wide ? Eigen::MatrixXd(c.phi.transpose() * c.phi) : Eigen::MatrixXd(c.phi * c.phi.transpose())),
        trace(c.phi.squaredNorm()) {}
};

// rule 0: n_components; rule 1: retained_variance with a cap
LearnOptions gram_rule(int rule) {
  LearnOptions o;
  if (rule == 0) {
    o.n_components = 6;
  } else {
    o.retained_variance = 0.9;
    o.max_components = 8;
  }
  return o;
}

// body(d, t, case, options) for a wide (400 x 60) and a tall (50 x 700) case under each rule
void for_each_gram_case(
    const std::function<void(int64_t d, int64_t t, const GramCase&, LearnOptions)>& body) {
  for (auto [d, t] : {std::pair<int64_t, int64_t>{400, 60}, {50, 700}}) {
    const GramCase g(d, t);
    for (int rule = 0; rule < 2; ++rule) {
      SCOPED_TRACE("d " + std::to_string(d) + ", t " + std::to_string(t) + ", rule " + std::to_string(rule));
      body(d, t, g, gram_rule(rule));
    }
  }
}

// exact learning in two halves from a Gram summed elsewhere (mlr.distributed): the
// same model as learn()'s exact method, wide (phi^T phi) and tall (phi phi^T), by
// n_components and by retained_variance with a cap
TEST(Learn, TwoHalvesFromAGramGiveTheExactModel) {
  for_each_gram_case([](int64_t d, int64_t t, const GramCase& g, LearnOptions o) {
    const GramEigenpairs top = gram_eigenpairs(g.gram, g.trace, t, d, o);
    const Eigen::MatrixXd components = g.wide ? Eigen::MatrixXd(g.c.phi * top.vectors) : top.vectors;
    const Eigenspace halves = eigenspace_from_gram(g.c.mean, components, top.values, g.trace, t, true, o);
    LearnOptions exact = o;
    exact.method = LearnMethod::kExact;
    const Eigenspace whole = learn(g.x, exact);
    ASSERT_EQ(halves.n_components(), whole.n_components());
    EXPECT_EQ(halves.n_samples(), t);
    for (int64_t i = 0; i < whole.n_components(); ++i) {
      EXPECT_NEAR(halves.singular_values()[i], whole.singular_values()[i], 1e-9 * whole.singular_values()[i]);
    }
    EXPECT_NEAR(halves.total_variance(), whole.total_variance(), 1e-12 * whole.total_variance());
    EXPECT_LE((halves.components() - whole.components()).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_LE((halves.mean() - whole.mean()).cwiseAbs().maxCoeff(), 1e-6);
  });
}

// the randomized halves: the Gram seen only through its products, certified, and the
// eigenspace from them the exact model's to the certified accuracy
TEST(Learn, TwoHalvesFromGramProductsGiveTheModelToItsBound) {
  for_each_gram_case([](int64_t d, int64_t t, const GramCase& g, LearnOptions o) {
    o.tolerance = 1e-9;
    LearnReport report;
    o.report = &report;
    int calls = 0;
    const GramEigenpairs top = gram_products_eigenpairs(
        [&](const Eigen::MatrixXd& u) {
          ++calls;
          return Eigen::MatrixXd(g.gram * u);
        },
        g.trace, t, d, o);
    EXPECT_EQ(report.method, LearnMethod::kRandomized);
    EXPECT_TRUE(report.certified);
    EXPECT_LE(report.bound, 1e-9);
    EXPECT_EQ(report.passes, report.blocks);
    EXPECT_EQ(calls, report.blocks);
    const Eigen::MatrixXd components = g.wide ? Eigen::MatrixXd(g.c.phi * top.vectors) : top.vectors;
    const Eigenspace halves = eigenspace_from_gram(g.c.mean, components, top.values, g.trace, t, false, o);
    LearnOptions exact = o;
    exact.method = LearnMethod::kExact;
    exact.report = nullptr;
    const Eigenspace whole = learn(g.x, exact);
    ASSERT_EQ(halves.n_components(), whole.n_components());
    for (int64_t i = 0; i < whole.n_components(); ++i) {
      const double value = whole.singular_values()[i] * whole.singular_values()[i];
      EXPECT_NEAR(top.values[i], value, 1e-9 * value + 1e-12 * g.trace) << i;
    }
    EXPECT_LE((halves.components() - whole.components()).cwiseAbs().maxCoeff(), 1e-4);
  });
  const MatrixU8 x = as_u8(decaying_data(30, 12, 3));
  const testing::Centred c = testing::centre(x.cast<double>());
  const Eigen::MatrixXd gram = c.phi.transpose() * c.phi;
  const auto product = [&](const Eigen::MatrixXd& u) { return Eigen::MatrixXd(gram * u); };
  LearnOptions o;
  o.n_components = 3;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { gram_products_eigenpairs(product, 0.0, 12, 30, o); },
                                                 "finite, positive trace"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { gram_products_eigenpairs([](const Eigen::MatrixXd& u) { return Eigen::MatrixXd(u.leftCols(1)); },
                                     c.phi.squaredNorm(), 12, 30, o); },
      "came back 12 x 1"));
  EXPECT_TRUE(throws_with<std::runtime_error>(
      [&] { gram_products_eigenpairs([](const Eigen::MatrixXd&) -> Eigen::MatrixXd { throw std::runtime_error("lost a worker"); },
                                     c.phi.squaredNorm(), 12, 30, o); },
      "lost a worker"));
  LearnOptions too_many;
  too_many.n_components = 12;
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { gram_products_eigenpairs(product, c.phi.squaredNorm(), 12, 30, too_many); }, "[1, 11]"));
}

TEST(Learn, TwoHalvesRejectPartsThatDoNotFit) {
  const MatrixU8 x = as_u8(decaying_data(30, 12, 3));
  const testing::Centred c = testing::centre(x.cast<double>());
  const Eigen::MatrixXd gram = c.phi.transpose() * c.phi;  // 12 x 12
  const double trace = c.phi.squaredNorm();
  LearnOptions o;
  o.n_components = 3;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { gram_eigenpairs(gram, trace, 13, 30, o); },
                                                 "expected the 13 x 13 Gram of the smaller side of 13 samples of 30 "
                                                 "features, got 12 x 12"));
  Eigen::MatrixXd skew = gram;
  skew(0, 1) += 1.0;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { gram_eigenpairs(skew, trace, 12, 30, o); }, "not symmetric"));
  Eigen::MatrixXd bad = gram;
  bad(2, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { gram_eigenpairs(bad, trace, 12, 30, o); }, "not finite"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { gram_eigenpairs(gram, 0.0, 12, 30, o); },
                                                 "finite, positive trace"));
  LearnOptions too_many;
  too_many.n_components = 12;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { gram_eigenpairs(gram, trace, 12, 30, too_many); }, "[1, 11]"));
  const GramEigenpairs top = gram_eigenpairs(gram, trace, 12, 30, o);
  const Eigen::MatrixXd images = c.phi * top.vectors;
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { eigenspace_from_gram(c.mean, images.topRows(29), top.values, trace, 12, true, o); },
      "expected 30 x k components for k = 3"));
  Eigen::VectorXd rising = top.values.reverse();
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { eigenspace_from_gram(c.mean, images, rising, trace, 12, true, o); }, "must decrease"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { eigenspace_from_gram(c.mean, images, top.values, 0.0, 12, true, o); }, "zero variance"));
  EXPECT_EQ(eigenspace_from_gram(c.mean, images, top.values, trace, 12, true, o).n_components(), 3);
}

// out of core: the samples in a file, read a chunk at a time within a memory limit, give
// the model the same samples give in memory under that limit, bit for bit
TEST(Learn, FromAFileInChunksGivesTheModelInMemory) {
  testing::TempDir dir;
  const int64_t d = 300, t = 1500;
  const MatrixU8 x = as_u8(decaying_data(d, t, 41));
  const std::string path = dir.file("samples.npy");
  const std::string header(128, ' ');
  testing::write_bytes(path, header + std::string(reinterpret_cast<const char*>(x.data()), x.size()));
  LearnOptions o = options(5, LearnMethod::kRandomized);
  o.memory_limit = 2'000'000;  // chunks of a few hundred samples: several passes' worth
  LearnReport file_report, memory_report;
  o.report = &file_report;
  const Eigenspace from_file = learn_file(path, 128, t, d, o);
  o.report = &memory_report;
  const Eigenspace in_memory = learn(x, o);
  EXPECT_EQ(from_file.singular_values(), in_memory.singular_values());
  EXPECT_EQ(from_file.components(), in_memory.components());
  EXPECT_EQ(from_file.mean(), in_memory.mean());
  EXPECT_EQ(file_report.passes, memory_report.passes);
  EXPECT_TRUE(file_report.certified);
  expect_model(from_file, truth_of(x.cast<double>()), t, 5, kRandomized, true);
  // auto learns out of core too; the exact method needs the data in memory
  o.method = LearnMethod::kAuto;
  o.report = nullptr;
  EXPECT_EQ(learn_file(path, 128, t, d, o).n_components(), 5);
  o.method = LearnMethod::kExact;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn_file(path, 128, t, d, o); }, "needs the samples in memory"));
  o.method = LearnMethod::kRandomized;
  o.memory_limit = 100'000;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { learn_file(path, 128, t, d, o); },
                                                 "memory_limit 100000 bytes is below the"));
  o.memory_limit = 0;  // the default bound
  EXPECT_EQ(learn_file(path, 128, t, d, o).n_components(), 5);
  EXPECT_THROW(learn_file(path, 129, t, d, o), FormatError);  // one byte short
  EXPECT_THROW(learn_file(dir.file("missing.npy"), 0, t, d, o), IoError);
}

}  // namespace
}  // namespace mlr
