// Top eigenpairs of a symmetric PSD matrix. Lanczos with full reorthogonalisation
// ("twice is enough") restarts on an invariant subspace, so rank-deficient Grams
// work; it stops once the wanted Ritz pairs have residuals below 1e-11 |A|. A
// second, deflated run from a fresh start vector then checks that no eigenvalue of
// the wanted range was missed (a repeated eigenvalue shows once per Krylov space);
// if one was, the dense solver decides.
#include "symmetric_eigen.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "parallel_for.h"

namespace mlr::detail {
namespace {

constexpr int64_t kDenseLimit = 400;
constexpr double kResidualTolerance = 1e-11;

Eigen::VectorXd gaussian(int64_t n, std::mt19937_64& rng) {
  // Box-Muller on 53-bit uniforms: the same numbers on every platform
  Eigen::VectorXd v(n);
  for (int64_t i = 0; i < n; i += 2) {
    const double u1 = (static_cast<double>(rng() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    v[i] = r * std::cos(2 * M_PI * u2);
    if (i + 1 < n) v[i + 1] = r * std::sin(2 * M_PI * u2);
  }
  return v;
}

TopEigen dense(const SymmetricRef& a, int64_t k, double fraction, double trace) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(a);
  const int64_t m = a.rows();
  const Eigen::VectorXd all = solver.eigenvalues().reverse();
  if (k == 0) k = std::max<int64_t>(1, count_for_fraction(all, fraction, trace));
  k = std::min(k, m);
  TopEigen out;
  out.values = all.head(k);
  // eigenvalues come increasing: the last k columns, in reverse order
  out.vectors = solver.eigenvectors().rightCols(k).rowwise().reverse();
  return out;
}

// y = a x with the rows split over threads; a is symmetric, so row i is column i
void multiply(const SymmetricRef& a, const Eigen::VectorXd& x, Eigen::VectorXd& y) {
  const int64_t m = a.rows();
  parallel_for(m, std::max<int64_t>(256, m / 16), [&](int64_t begin, int64_t end, int) {
    for (int64_t i = begin; i < end; ++i) y[i] = a.col(i).dot(x);
  });
}

// w -= basis basis^T w, twice
void orthogonalise(const Eigen::Ref<const Eigen::MatrixXd>& basis, Eigen::VectorXd& w) {
  if (basis.cols() == 0) return;
  for (int pass = 0; pass < 2; ++pass) {
    const Eigen::VectorXd h = basis.transpose() * w;
    w.noalias() -= basis * h;
  }
}

struct Lanczos {
  const SymmetricRef& a;
  const Eigen::MatrixXd* deflate;  // the operator is (I - D D^T) a (I - D D^T)
  std::mt19937_64& rng;

  // The top eigenpairs once `want(theta)` of them have converged, or after
  // max_steps steps whatever was reached (converged = false).
  template <typename Want>
  TopEigen run(Want want, int64_t first_check, int64_t max_steps, bool& converged,
               const Progress& progress) {
    const int64_t m = a.rows();
    const int64_t d = deflate ? deflate->cols() : 0;
    const int64_t limit = std::min(max_steps, m - d);
    Eigen::MatrixXd q(m, std::min<int64_t>(limit, std::max<int64_t>(64, 2 * first_check)));
    std::vector<double> alpha, beta;
    Eigen::VectorXd v = gaussian(m, rng), w(m);
    if (deflate) orthogonalise(*deflate, v);
    v.normalize();
    double norm = 0;
    int64_t next_check = std::min(limit, first_check);
    for (int64_t j = 0;; ++j) {
      if (j == q.cols()) q.conservativeResize(Eigen::NoChange, std::min<int64_t>(limit, 2 * q.cols()));
      q.col(j) = v;
      multiply(a, v, w);
      if (deflate) orthogonalise(*deflate, w);
      alpha.push_back(v.dot(w));
      w -= alpha.back() * v;
      if (j > 0) w -= beta.back() * q.col(j - 1);
      orthogonalise(q.leftCols(j + 1), w);
      double b = w.norm();
      norm = std::max(norm, std::abs(alpha.back()) + b);
      const int64_t n = j + 1;
      const bool last = n == limit;
      bool fresh = false;
      if (!last && b <= 1e-10 * std::max(norm, 1e-300)) {
        // invariant subspace: go on from a fresh direction orthogonal to it
        fresh = true;
        w = gaussian(m, rng);
        if (deflate) orthogonalise(*deflate, w);
        orthogonalise(q.leftCols(n), w);
        w.normalize();
        b = 0;
      }
      if (n >= next_check || last) {
        Eigen::VectorXd diag = Eigen::Map<Eigen::VectorXd>(alpha.data(), n);
        Eigen::VectorXd sub = n > 1 ? Eigen::VectorXd(Eigen::Map<Eigen::VectorXd>(beta.data(), n - 1))
                                    : Eigen::VectorXd();
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ritz;
        ritz.computeFromTridiagonal(diag, sub, Eigen::ComputeEigenvectors);
        const Eigen::VectorXd theta = ritz.eigenvalues().reverse();
        const int64_t count = std::min<int64_t>(want(theta), n);
        // the residual of Ritz pair i is |b * (last component of its eigenvector)|
        bool done = true;
        for (int64_t i = 0; i < count && done; ++i) {
          done = std::abs(b * ritz.eigenvectors()(n - 1, n - 1 - i)) <= kResidualTolerance * norm;
        }
        if (done || last) {
          converged = done;
          TopEigen out;
          out.values = theta.head(count);
          out.vectors = q.leftCols(n) * ritz.eigenvectors().rightCols(count).rowwise().reverse();
          return out;
        }
        next_check = std::min(limit, n + std::max<int64_t>(8, n / 4));
        progress.report(static_cast<double>(n) / static_cast<double>(limit));
      }
      beta.push_back(b);
      v = fresh ? w : Eigen::VectorXd(w / b);
    }
  }
};

}  // namespace

int64_t count_for_fraction(const Eigen::VectorXd& values, double fraction, double trace) {
  double sum = 0;
  const double target = fraction * trace * (1 - 1e-12);
  for (int64_t i = 0; i < values.size(); ++i) {
    sum += values[i];
    if (sum >= target) return i + 1;
  }
  return values.size();
}

TopEigen top_eigenpairs(const SymmetricRef& a, int64_t k, double fraction, double trace,
                        uint64_t seed, const Progress& progress) {
  const int64_t m = a.rows();
  if (m <= kDenseLimit || (k == 0 && m <= 4 * kDenseLimit) || 3 * k >= m) {
    TopEigen out = dense(a, k, fraction, trace);
    progress.report(1.0);
    return out;
  }
  std::mt19937_64 rng(seed ^ 0x6d6c722d6c616e63ULL);
  auto want = [&](const Eigen::VectorXd& theta) {
    return k > 0 ? k : count_for_fraction(theta, fraction, trace);
  };
  bool converged = false;
  Lanczos main{a, nullptr, rng};
  TopEigen out = main.run(want, std::max<int64_t>(2 * k + 10, 24), m, converged, progress.slice(0, 0.9));
  // the same values from a fresh start in the deflated space would mean a repeated
  // eigenvalue that the first run saw once
  if (out.values.size() < m) {
    Lanczos check{a, &out.vectors, rng};
    bool ignored = false;
    TopEigen rest = check.run([](const Eigen::VectorXd&) { return int64_t{1}; }, 24, 48, ignored,
                              progress.slice(0.9, 1.0));
    const double smallest = out.values[out.values.size() - 1];
    if (rest.values.size() > 0 && rest.values[0] > smallest * (1 - 1e-9) + 1e-12 * trace) {
      out = dense(a, k, fraction, trace);
    }
  }
  progress.report(1.0);
  return out;
}

}  // namespace mlr::detail
