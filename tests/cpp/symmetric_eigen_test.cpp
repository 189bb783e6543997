// Tests the top eigenpairs of a symmetric PSD matrix (symmetric_eigen.h): the dense
// path and Lanczos against Eigen's SelfAdjointEigenSolver or a known spectrum.
#include "symmetric_eigen.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <limits>

#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::Rng;

// Lanczos runs above this size (k given); below it, and for k == 0 up to four times
// it, the dense solver does
constexpr int64_t kDenseLimit = 400;

// a in the top-left corner of a larger buffer whose padding is NaN, as the Gram
// driver hands it over (outer stride m_pad): reading outside a would show
struct Padded {
  Eigen::MatrixXd storage;
  int64_t m;
  SymmetricRef ref() const { return {storage.data(), m, m, Eigen::OuterStride<>(storage.rows())}; }
};

Padded padded(const Eigen::MatrixXd& a, int64_t pad = 5) {
  Padded p{
      Eigen::MatrixXd::Constant(a.rows() + pad, a.cols() + pad, std::numeric_limits<double>::quiet_NaN()),
      a.rows()};
  p.storage.topLeftCorner(a.rows(), a.cols()) = a;
  return p;
}

// Q diag(values) Q^T with a random orthogonal Q; q receives Q
Eigen::MatrixXd with_spectrum(const Eigen::VectorXd& values, uint64_t seed,
                              Eigen::MatrixXd* q_out = nullptr) {
  Rng rng(seed);
  const Eigen::MatrixXd q = testing::random_orthonormal(values.size(), values.size(), rng);
  if (q_out) *q_out = q;
  Eigen::MatrixXd a = q * values.asDiagonal() * q.transpose();
  return (a + a.transpose()) / 2;  // exactly symmetric
}

Eigen::MatrixXd wishart(int64_t m, int64_t rank, uint64_t seed) {
  Rng rng(seed);
  const Eigen::MatrixXd g = testing::gaussian(m, rank, rng);
  Eigen::MatrixXd a = g * g.transpose() / static_cast<double>(rank);
  return (a + a.transpose()) / 2;
}

struct Reference {
  Eigen::VectorXd values;   // decreasing
  Eigen::MatrixXd vectors;  // matching columns
};

Reference reference(const Eigen::MatrixXd& a) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(a);
  return {solver.eigenvalues().reverse(), solver.eigenvectors().rowwise().reverse()};
}

// values within rel of the reference (relative to the largest), vectors orthonormal,
// each pair an eigenpair of a, and the span of the vectors that of the reference's
void expect_top(const TopEigen& got, const Eigen::MatrixXd& a, const Reference& ref, int64_t k, double rel,
                double angle) {
  ASSERT_EQ(got.values.size(), k);
  ASSERT_EQ(got.vectors.rows(), a.rows());
  ASSERT_EQ(got.vectors.cols(), k);
  const double top = ref.values[0];
  for (int64_t i = 0; i < k; ++i) {
    EXPECT_NEAR(got.values[i], ref.values[i], rel * top) << "eigenvalue " << i;
    if (i > 0) {
      EXPECT_LE(got.values[i], got.values[i - 1]) << "values decrease";
    }
    const double residual = (a * got.vectors.col(i) - got.values[i] * got.vectors.col(i)).norm();
    EXPECT_LE(residual, 1e-9 * top) << "|A v - lambda v| of pair " << i;
  }
  EXPECT_LE(testing::orthonormality_error(got.vectors), 1e-10);
  EXPECT_LE(testing::largest_principal_angle(got.vectors, ref.vectors.leftCols(k)), angle);
}

// below the dense limit: the dense solver, so the reference itself
TEST(TopEigenpairs, SmallMatrixMatchesSelfAdjointEigenSolver) {
  const Eigen::MatrixXd a = wishart(150, 150, 1);
  const Padded p = padded(a);
  const Reference ref = reference(a);
  for (int64_t k : {1, 5, 20, 150}) {
    SCOPED_TRACE("k " + std::to_string(k));
    expect_top(top_eigenpairs(p.ref(), k, 0.0, a.trace(), 0, Progress{}), a, ref, k, 1e-12, 1e-8);
  }
}

// above the dense limit: Lanczos, with well separated values at the top
TEST(TopEigenpairs, LargeMatrixMatchesSelfAdjointEigenSolver) {
  const int64_t m = 600;
  ASSERT_GT(m, kDenseLimit);
  Eigen::VectorXd values(m);
  for (int64_t i = 0; i < m; ++i) values[i] = 1.0 + 99.0 * std::pow(0.95, static_cast<double>(i));
  const Eigen::MatrixXd a = with_spectrum(values, 2);
  const Padded p = padded(a, 7);
  const Reference ref = reference(a);
  for (int64_t i = 0; i < 10; ++i) EXPECT_NEAR(ref.values[i], values[i], 1e-10 * values[0]);
  for (int64_t k : {1, 6, 40}) {
    SCOPED_TRACE("k " + std::to_string(k));
    expect_top(top_eigenpairs(p.ref(), k, 0.0, a.trace(), 3, Progress{}), a, ref, k, 1e-10, 1e-7);
  }
}

// above the dense limit, a Wishart matrix (values close together in the bulk)
TEST(TopEigenpairs, LargeWishartMatchesSelfAdjointEigenSolver) {
  const Eigen::MatrixXd a = wishart(500, 2000, 4);
  const Reference ref = reference(a);
  const Padded p = padded(a);
  const int64_t k = 8;
  expect_top(top_eigenpairs(p.ref(), k, 0.0, a.trace(), 5, Progress{}), a, ref, k, 1e-10, 1e-6);
}

// the fraction mode of the dense path: the smallest count whose values reach the
// fraction of the trace
TEST(TopEigenpairs, FractionModeDense) {
  const Eigen::MatrixXd a = wishart(150, 300, 6);
  const Reference ref = reference(a);
  const Padded p = padded(a);
  const double trace = a.trace();
  for (double fraction : {0.1, 0.5, 0.9, 1.0}) {
    SCOPED_TRACE("fraction " + std::to_string(fraction));
    int64_t expected = 0;
    double sum = 0;
    while (expected < ref.values.size() && sum < fraction * trace * (1 - 1e-12))
      sum += ref.values[expected++];
    const TopEigen got = top_eigenpairs(p.ref(), 0, fraction, trace, 0, Progress{});
    expect_top(got, a, ref, expected, 1e-12, 1e-8);
  }
}

// the fraction mode of Lanczos (k == 0 runs Lanczos above 4 x 400) on a matrix whose
// spectrum is known by construction: U diag(s) U^T + c I has values s_i + c and c
TEST(TopEigenpairs, FractionModeLanczosKnownSpectrum) {
  const int64_t m = 4 * kDenseLimit + 100, r = 30;
  Rng rng(7);
  const Eigen::MatrixXd u = testing::random_orthonormal(m, r, rng);
  const Eigen::VectorXd s = testing::decaying(r, 100.0, 0.8);
  const double c = 1e-3;
  Eigen::MatrixXd a = u * s.asDiagonal() * u.transpose();
  a = (a + a.transpose()) / 2;
  a.diagonal().array() += c;
  Eigen::VectorXd values = Eigen::VectorXd::Constant(m, c);
  values.head(r) = s.array() + c;
  const double trace = values.sum();
  const Padded p = padded(a, 3);
  for (double fraction : {0.5, 0.9, 0.99}) {
    SCOPED_TRACE("fraction " + std::to_string(fraction));
    const int64_t expected = count_for_fraction(values, fraction, trace);
    ASSERT_LT(expected, r);
    const TopEigen got = top_eigenpairs(p.ref(), 0, fraction, trace, 8, Progress{});
    expect_top(got, a, Reference{values, u}, expected, 1e-10, 1e-7);
  }
}

// rank-deficient: the Krylov space runs out after `rank` steps and Lanczos must go
// on from a fresh direction to find the zero eigenvalues asked for
TEST(TopEigenpairs, RankDeficientMatrix) {
  const int64_t m = 500, rank = 8;
  const Eigen::MatrixXd a = wishart(m, rank, 9);
  const Reference ref = reference(a);
  const Padded p = padded(a);
  // the top `rank` values, by Lanczos
  expect_top(top_eigenpairs(p.ref(), 5, 0.0, a.trace(), 10, Progress{}), a, ref, 5, 1e-10, 1e-7);
  expect_top(top_eigenpairs(p.ref(), rank, 0.0, a.trace(), 11, Progress{}), a, ref, rank, 1e-10, 1e-7);
  // more than the rank: the extra values are zero and their vectors lie in the null space
  const int64_t k = rank + 4;
  const TopEigen got = top_eigenpairs(p.ref(), k, 0.0, a.trace(), 12, Progress{});
  ASSERT_EQ(got.values.size(), k);
  ASSERT_EQ(got.vectors.cols(), k);
  for (int64_t i = 0; i < rank; ++i) EXPECT_NEAR(got.values[i], ref.values[i], 1e-10 * ref.values[0]);
  for (int64_t i = rank; i < k; ++i) EXPECT_NEAR(got.values[i], 0.0, 1e-10 * ref.values[0]);
  EXPECT_LE(testing::orthonormality_error(got.vectors), 1e-10);
  EXPECT_LE(testing::largest_principal_angle(got.vectors.leftCols(rank), ref.vectors.leftCols(rank)), 1e-7);
  EXPECT_LE((a * got.vectors.rightCols(k - rank)).norm(), 1e-9 * ref.values[0]);
}

// a repeated top eigenvalue shows once per Krylov space: the deflated second run
// has to notice it, so that k = 2 gives both copies, not the next value down
TEST(TopEigenpairs, RepeatedTopEigenvalueIsFound) {
  const int64_t m = 500;
  for (int copies : {2, 3}) {
    SCOPED_TRACE(std::to_string(copies) + " copies of the top eigenvalue");
    Eigen::VectorXd values(m);
    for (int64_t i = 0; i < m; ++i)
      values[i] = i < copies ? 10.0 : 5.0 * std::pow(0.97, static_cast<double>(i - copies));
    Eigen::MatrixXd q;
    const Eigen::MatrixXd a = with_spectrum(values, 13 + copies, &q);
    const Padded p = padded(a);
    const TopEigen got = top_eigenpairs(p.ref(), copies, 0.0, a.trace(), 14, Progress{});
    ASSERT_EQ(got.values.size(), copies);
    for (int i = 0; i < copies; ++i) EXPECT_NEAR(got.values[i], 10.0, 1e-9) << "eigenvalue " << i;
    EXPECT_LE(testing::orthonormality_error(got.vectors), 1e-10);
    EXPECT_LE(testing::largest_principal_angle(got.vectors, q.leftCols(copies)), 1e-7);
    // one more than the copies: the copies and then the next value
    const TopEigen more = top_eigenpairs(p.ref(), copies + 1, 0.0, a.trace(), 15, Progress{});
    ASSERT_EQ(more.values.size(), copies + 1);
    for (int i = 0; i < copies; ++i) EXPECT_NEAR(more.values[i], 10.0, 1e-9) << "eigenvalue " << i;
    EXPECT_NEAR(more.values[copies], 5.0, 1e-9);
  }
}

// the same seed gives the same result, bit for bit; another seed the same values
TEST(TopEigenpairs, SameSeedSameResult) {
  Eigen::VectorXd values(450);
  for (int64_t i = 0; i < values.size(); ++i) values[i] = 1.0 / (1.0 + static_cast<double>(i));
  const Eigen::MatrixXd a = with_spectrum(values, 16);
  const Padded p = padded(a);
  const TopEigen first = top_eigenpairs(p.ref(), 4, 0.0, a.trace(), 17, Progress{});
  const TopEigen again = top_eigenpairs(p.ref(), 4, 0.0, a.trace(), 17, Progress{});
  const TopEigen other = top_eigenpairs(p.ref(), 4, 0.0, a.trace(), 18, Progress{});
  EXPECT_EQ(first.values, again.values);
  EXPECT_EQ(first.vectors, again.vectors);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(other.values[i], values[i], 1e-12);
}

// count_for_fraction: the smallest count reaching the fraction, all when none does
TEST(CountForFraction, SmallestCountReachingTheFraction) {
  const Eigen::VectorXd values = (Eigen::VectorXd(4) << 4, 3, 2, 1).finished();
  EXPECT_EQ(count_for_fraction(values, 0.4, 10), 1);
  EXPECT_EQ(count_for_fraction(values, 0.41, 10), 2);
  EXPECT_EQ(count_for_fraction(values, 0.7, 10), 2);
  EXPECT_EQ(count_for_fraction(values, 0.71, 10), 3);
  EXPECT_EQ(count_for_fraction(values, 1.0, 10), 4);
  EXPECT_EQ(count_for_fraction(values, 0.9, 20), 4);  // the values reach only half the trace
  EXPECT_EQ(count_for_fraction(Eigen::VectorXd(), 0.5, 1), 0);
}

}  // namespace
}  // namespace mlr::detail
