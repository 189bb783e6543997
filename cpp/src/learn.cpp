// learn(): validates, picks the method, and assembles the Eigenspace. Exact:
// centred Gram of the smaller side -> top eigenpairs -> (samples side) a second
// pass nu = phi V / Lambda. Randomized: Halko et al., streaming over features.
#include "mlr/learn.h"

#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include "block_products.h"
#include "gram.h"
#include "parallel_for.h"
#include "symmetric_eigen.h"

namespace mlr {
namespace {

using detail::Progress;

std::string shape_text(int64_t t, int64_t d) {
  return std::to_string(t) + " samples of " + std::to_string(d) + " features";
}

// Finds the first NaN or Inf for the error message (only on the failure path).
template <typename T>
[[noreturn]] void throw_not_finite(SampleView<T> x) {
  if constexpr (std::is_floating_point_v<T>) {
    for (int64_t j = 0; j < x.samples; ++j) {
      const T* s = x.sample(j);
      for (int64_t p = 0; p < x.features; ++p) {
        if (!std::isfinite(s[p])) {
          std::ostringstream msg;
          msg << "learn: expected finite values, got " << s[p] << " at sample " << j << ", feature " << p;
          throw std::invalid_argument(msg.str());
        }
      }
    }
  }
  throw std::invalid_argument(
      "learn: the data's variance overflows double precision; scale the values down");
}

// Normalises the columns of y. phi v / sigma loses orthogonality like
// eps_gram * (sigma_0 / sigma)^2 and carries no direction at all for a numerically
// zero sigma, so columns with sigma <= floor are also orthogonalised against all
// before them (twice); a column left empty becomes the unit vector least
// represented so far.
void complete_basis(Eigen::MatrixXd& y, const Eigen::VectorXd& sigma, double floor) {
  for (int64_t c = 0; c < y.cols(); ++c) {
    const double norm = y.col(c).norm();
    if (norm > 0) y.col(c) /= norm;
    if (sigma[c] > floor && norm > 0) continue;
    for (int attempt = 0; attempt < 2; ++attempt) {
      for (int pass = 0; pass < 2; ++pass) {
        for (int64_t p = 0; p < c; ++p) y.col(c) -= y.col(p).dot(y.col(c)) * y.col(p);
      }
      const double left = y.col(c).norm();
      if (left > 1e-3) {
        y.col(c) /= left;
        break;
      }
      Eigen::Index row;
      y.leftCols(c).rowwise().squaredNorm().minCoeff(&row);
      y.col(c).setZero();
      y(row, c) = 1.0;
    }
  }
}

// Largest-magnitude entry of each component positive (the first such, on ties).
void fix_signs(Eigen::MatrixXd& y) {
  for (int64_t c = 0; c < y.cols(); ++c) {
    Eigen::Index at;
    y.col(c).cwiseAbs().maxCoeff(&at);
    if (y(at, c) < 0) y.col(c) = -y.col(c);
  }
}

Eigen::MatrixXd orthonormal_columns(const Eigen::MatrixXd& y) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(y);
  return qr.householderQ() * Eigen::MatrixXd::Identity(y.rows(), y.cols());
}

Eigen::MatrixXd gaussian_matrix(int64_t rows, int64_t cols, uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0x6d6c722d72616e64ULL);
  Eigen::MatrixXd g(rows, cols);
  for (int64_t i = 0; i < g.size(); i += 2) {
    const double u1 = (static_cast<double>(rng() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    g.data()[i] = r * std::cos(2 * M_PI * u2);
    if (i + 1 < g.size()) g.data()[i + 1] = r * std::sin(2 * M_PI * u2);
  }
  return g;
}

struct Result {
  Eigen::VectorXd mean;
  Eigen::MatrixXd components;  // d x n
  Eigen::VectorXd sigma;
  double total = 0;
};

template <typename T>
Result exact(SampleView<T> x, int64_t n, double fraction, uint64_t seed, const Progress& progress) {
  detail::CentredGram gram = detail::centred_gram(x, progress.slice(0, 0.8));
  if (!std::isfinite(gram.trace)) throw_not_finite(x);
  if (gram.trace <= 0) {
    throw std::invalid_argument("learn: all " + std::to_string(x.samples) +
                                " samples are identical (zero variance): there is no eigenspace to learn");
  }
  detail::TopEigen top = detail::top_eigenpairs(gram.matrix(), n, fraction, gram.trace, seed,
                                                progress.slice(0.8, 0.85));
  const int64_t max_n = std::min(x.samples - 1, x.features);
  const int64_t k = std::min<int64_t>(top.values.size(), max_n);
  Result r;
  r.total = gram.trace;
  r.sigma = top.values.head(k).cwiseMax(0.0).cwiseSqrt();
  r.mean = std::move(gram.mean);
  if (gram.samples_side) {
    gram.storage.resize(0, 0);  // the t x t Gram is no longer needed
    r.components = detail::centred_times(x, top.vectors.leftCols(k), r.mean, progress.slice(0.85, 1.0));
    for (int64_t c = 0; c < k; ++c) {
      if (r.sigma[c] > 0) r.components.col(c) /= r.sigma[c];
    }
  } else {
    r.components = top.vectors.leftCols(k);
  }
  // the Gram of uint8 data is exact (eps_gram ~ 1e-16): only sigma < 1e-3 sigma_0
  // needs care; float products carry eps_gram ~ 1e-6, so every column does
  const bool exact_gram = std::is_same_v<T, uint8_t> || !gram.samples_side;
  complete_basis(r.components, r.sigma,
                 exact_gram ? 1e-3 * r.sigma[0] : std::numeric_limits<double>::infinity());
  return r;
}

template <typename T>
Result randomized(SampleView<T> x, int64_t n, double fraction, const LearnOptions& o,
                  const Progress& progress) {
  const int64_t t = x.samples, d = x.features, side = std::min(t, d), max_n = std::min(t - 1, d);
  Result r;
  detail::feature_moments(x, r.mean, r.total);
  if (!std::isfinite(r.total)) throw_not_finite(x);
  if (r.total <= 0) {
    throw std::invalid_argument("learn: all " + std::to_string(t) +
                                " samples are identical (zero variance): there is no eigenspace to learn");
  }
  int64_t guess = n > 0 ? n : std::min<int64_t>(max_n, 32);
  for (;;) {
    const int64_t l = std::min(side, guess + o.oversampling);
    // fixed power iterations when asked for; otherwise iterate until the leading
    // singular values settle (to 1e-10, which puts the subspace within about 1e-5 rad)
    const bool adaptive = o.power_iterations < 0;
    const int max_iterations = adaptive ? 40 : o.power_iterations;
    const int64_t watched = std::min<int64_t>(l, n > 0 ? n : guess);
    Eigen::MatrixXd basis = orthonormal_columns(
        detail::centred_times(x, gaussian_matrix(t, l, o.seed), r.mean, progress.slice(0, 0.05)));
    Eigen::MatrixXd bt;  // phi^T basis (t x l)
    Eigen::VectorXd previous;
    for (int it = 0;; ++it) {
      const double at = 0.05 + 0.9 * it / (max_iterations + 1.0);
      const double step = 0.9 / (max_iterations + 1.0);
      bt = detail::centred_transpose_times(x, r.mean, basis, progress.slice(at, at + step / 2));
      if (it == max_iterations) break;
      if (adaptive) {
        const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(bt).singularValues().head(watched);
        if (previous.size() == s.size() &&
            ((s - previous).cwiseAbs().array() <= 1e-10 * s[0]).all()) {
          break;
        }
        previous = s;
      }
      basis = orthonormal_columns(
          detail::centred_times(x, orthonormal_columns(bt), r.mean, progress.slice(at + step / 2, at + step)));
    }
    // phi ~ basis B with B^T = phi^T basis; B = U S V^T gives nu = basis U
    Eigen::BDCSVD<Eigen::MatrixXd> svd(bt, Eigen::ComputeThinV);
    const Eigen::VectorXd sigma = svd.singularValues();
    int64_t k = n;
    if (k == 0) {
      k = detail::count_for_fraction(sigma.array().square().matrix(), fraction, r.total);
      if (k == l && l < side && guess < max_n) {  // the sketch holds too little: widen it
        guess = std::min(max_n, 2 * guess);
        continue;
      }
    }
    k = std::min({k, l, max_n});
    r.sigma = sigma.head(k);
    r.components = basis * svd.matrixV().leftCols(k);
    complete_basis(r.components, r.sigma, 1e-6 * r.sigma[0]);
    progress.report(1.0);
    return r;
  }
}

template <typename T>
Eigenspace learn_impl(SampleView<T> x, const LearnOptions& o) {
  const int64_t t = x.samples, d = x.features;
  if (x.data == nullptr || t < 1 || d < 1) {
    throw std::invalid_argument("learn: expected a non-empty sample matrix, got " + shape_text(t, d));
  }
  if (t < 2) throw std::invalid_argument("learn: expected at least 2 samples, got " + shape_text(t, d));
  if (x.stride < d) {
    throw std::invalid_argument("learn: samples overlap (stride " + std::to_string(x.stride) +
                                " < " + std::to_string(d) + " features)");
  }
  const int64_t max_n = std::min(t - 1, d);
  if (o.n_components != 0 && o.retained_variance != 0) {
    throw std::invalid_argument("learn: give n_components or retained_variance, not both (got " +
                                std::to_string(o.n_components) + " and " +
                                std::to_string(o.retained_variance) + ")");
  }
  if (o.max_components < 0 || (o.max_components != 0 && o.n_components != 0)) {
    throw std::invalid_argument("learn: max_components caps a retained_variance rule: expected 0 or more and no "
                                "n_components, got max_components " + std::to_string(o.max_components) +
                                " with n_components " + std::to_string(o.n_components));
  }
  if (o.n_components < 0 || o.n_components > max_n) {
    throw std::invalid_argument("learn: n_components must be in [1, " + std::to_string(max_n) +
                                "] (min(t - 1, d) for " + shape_text(t, d) + "), got " +
                                std::to_string(o.n_components));
  }
  if (!(o.retained_variance >= 0 && o.retained_variance <= 1) ||
      (o.retained_variance == 0 && std::signbit(o.retained_variance))) {
    std::ostringstream msg;
    msg << "learn: retained_variance must be in (0, 1], got " << o.retained_variance;
    throw std::invalid_argument(msg.str());
  }
  if (o.oversampling < 0 || o.power_iterations < -1) {
    throw std::invalid_argument("learn: oversampling must be >= 0 and power_iterations >= -1, got " +
                                std::to_string(o.oversampling) + " and " +
                                std::to_string(o.power_iterations));
  }
  Preprocess preprocess = o.preprocess;
  if (preprocess.output_size() == 0) {
    preprocess = Preprocess::vector(d);
  } else if (preprocess.output_size() != d) {
    throw std::invalid_argument("learn: the preprocessing produces " +
                                std::to_string(preprocess.output_size()) + " features, the data has " +
                                std::to_string(d));
  }
  // a cap computes that many components, and keeps the fewest that reach the fraction
  const int64_t cap = std::min(o.max_components, max_n);
  const int64_t n = o.n_components > 0 ? o.n_components : cap;
  const double fraction = o.n_components > 0 ? 0.0 : (o.retained_variance > 0 ? o.retained_variance : 0.95);
  LearnMethod method = o.method;
  if (method == LearnMethod::kAuto) {
    method = std::min(t, d) <= kExactLimit ? LearnMethod::kExact : LearnMethod::kRandomized;
  }
  const Progress progress{&o.progress, 0.0, 1.0};
  progress.report(0.0);
  Result r = method == LearnMethod::kExact ? exact(x, n, fraction, o.seed, progress)
                                           : randomized(x, n, fraction, o, progress);
  if (cap > 0) {
    const int64_t k = detail::count_for_fraction(r.sigma.array().square().matrix(), fraction, r.total);
    r.sigma.conservativeResize(k);
    r.components.conservativeResize(Eigen::NoChange, k);
  }
  fix_signs(r.components);
  progress.report(1.0);
  return Eigenspace(r.mean.cast<float>(), r.components.cast<float>(), r.sigma, t, r.total,
                    std::move(preprocess));
}

}  // namespace

Eigenspace learn(SampleView<uint8_t> x, const LearnOptions& o) { return learn_impl(x, o); }
Eigenspace learn(SampleView<float> x, const LearnOptions& o) { return learn_impl(x, o); }
Eigenspace learn(const SamplesRef<uint8_t>& x, const LearnOptions& o) {
  return learn_impl(SampleView<uint8_t>::from(x), o);
}
Eigenspace learn(const SamplesRef<float>& x, const LearnOptions& o) {
  return learn_impl(SampleView<float>::from(x), o);
}

}  // namespace mlr
