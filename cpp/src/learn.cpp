// learn(): validates, picks the method, and assembles the Eigenspace. Exact:
// centred Gram of the smaller side -> top eigenpairs -> (samples side) a second
// pass nu = phi V / Lambda. Randomized: block Krylov over products with the data
// (krylov.h), certified by residuals, and the same second pass.
#include "mlr/learn.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <type_traits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "block_products.h"
#include "mlr/cpu.h"
#include "centred_data.h"
#include "gram.h"
#include "krylov.h"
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

void check_variance(double total, int64_t t) {
  if (total <= 0) {
    throw std::invalid_argument("learn: all " + std::to_string(t) +
                                " samples are identical (zero variance): there is no eigenspace to learn");
  }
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
  check_variance(gram.trace, x.samples);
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

// The block size: the components wanted (a fraction's first guess: 32, or its cap)
// and the oversampling.
int64_t block_of(int64_t n, int64_t max_n, int oversampling) {
  return (n > 0 ? n : std::min<int64_t>(max_n, 32)) + oversampling;
}

// nullopt when a budget (work_limit > 0) ran out before every eigenvalue was certified
template <typename T>
std::optional<Result> randomized(SampleView<T> x, const detail::CentredData& phi, int64_t n, double fraction,
                                 const LearnOptions& o, double work_limit, LearnReport& report,
                                 const Progress& progress) {
  if (!std::isfinite(phi.total())) throw_not_finite(x);
  check_variance(phi.total(), x.samples);
  detail::KrylovOptions k;
  k.n = n;
  k.fraction = fraction > 0 ? fraction : 1.0;
  k.block = block_of(n, std::min(x.samples - 1, x.features), o.oversampling);
  k.tolerance = o.tolerance;
  k.blocks = o.power_iterations >= 0 ? o.power_iterations + 1 : 0;
  k.work_limit = work_limit;
  k.seed = o.seed;
  const detail::KrylovResult kr = detail::block_krylov(phi, k, progress.slice(0, 0.9));
  report.passes += kr.passes;
  report.blocks = kr.blocks;
  report.multiply_adds += kr.work;
  report.certified = kr.certified;
  report.bound = 0;
  // relative to each value; numerically zero values are certified as zero instead
  const double zero = kr.values.size() > 0 ? detail::kZero * std::max(kr.values[0], 0.0) : 0.0;
  for (int64_t i = 0; i < kr.values.size(); ++i) {
    if (kr.values[i] <= zero && kr.bounds[i] <= zero) continue;
    report.bound = std::max(report.bound, kr.values[i] > 0 ? kr.bounds[i] / kr.values[i]
                                                           : std::numeric_limits<double>::infinity());
  }
  if (!kr.certified && work_limit > 0) return std::nullopt;
  const int64_t kept = std::min<int64_t>(kr.values.size(), std::min(x.samples - 1, x.features));
  Result r;
  r.mean = phi.mean();
  r.total = phi.total();
  r.sigma = kr.values.head(kept).cwiseMax(0.0).cwiseSqrt();
  if (kr.samples_side) {  // nu = phi v / sigma, from the images the iteration kept
    if (kr.images.rows() != x.features) throw std::logic_error("learn: the randomized method kept no images");
    r.components = kr.images.leftCols(kept);
    for (int64_t c = 0; c < kept; ++c) {
      if (r.sigma[c] > 0) r.components.col(c) /= r.sigma[c];
    }
    // phi v_i / sigma_i are orthogonal only to within the residuals: orthonormalise all
    complete_basis(r.components, r.sigma, std::numeric_limits<double>::infinity());
  } else {
    r.components = kr.vectors.leftCols(kept);
  }
  progress.report(1.0);
  return r;
}

// Multiply-adds of the exact method (the Gram of the smaller side, and for wide data
// the pass mapping n eigenvectors back) and of kAutoBlocks randomized blocks.
double exact_work(int64_t t, int64_t d, int64_t n) {
  const double s = static_cast<double>(std::min(t, d)), l = static_cast<double>(std::max(t, d));
  return s * s * l / 2 + (t <= d ? static_cast<double>(t) * static_cast<double>(d) * static_cast<double>(n) : 0.0);
}
double randomized_work(int64_t t, int64_t d, int64_t block) {
  return kAutoBlocks * 3.0 * static_cast<double>(t) * static_cast<double>(d) * static_cast<double>(block);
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
  if (!(o.tolerance > 0 && o.tolerance < 1)) {
    std::ostringstream msg;
    msg << "learn: tolerance must be in (0, 1), got " << o.tolerance;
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
  const Progress progress{&o.progress, 0.0, 1.0};
  progress.report(0.0);
  LearnReport report;
  std::optional<Result> r;
  const int64_t block = block_of(n, max_n, o.oversampling);
  const double exact_cost = exact_work(t, d, n > 0 ? n : std::min<int64_t>(max_n, 32));
  bool randomized_first = o.method == LearnMethod::kRandomized;
  double budget = 0;
  if (o.method == LearnMethod::kAuto) {
    if (std::min(t, d) > kExactLimit) {
      randomized_first = true;
    } else if (std::is_same_v<T, uint8_t> && active_isa() <= Isa::kAvx2 &&
               randomized_work(t, d, block) < 0.5 * exact_cost) {
      // (above AVX2 the exact Gram has faster kernels of its own, AVX-512 VNNI or AMX,
      // and the randomized products do not: there the prediction would not hold)
      randomized_first = true;
      budget = 0.5 * exact_cost;
    }
  }
  if (randomized_first) {
    const std::unique_ptr<detail::CentredData> phi = detail::centred_data(x);
    report.passes = 1;  // the moments
    report.method = LearnMethod::kRandomized;
    r = randomized(x, *phi, n, fraction, o, budget, report,
                   budget > 0 ? progress.slice(0, 0.5) : progress);
    report.fell_back = !r.has_value();
  }
  if (!r) {
    const Progress rest = report.fell_back ? progress.slice(0.5, 1.0) : progress;
    r = exact(x, n, fraction, o.seed, rest);
    report.method = LearnMethod::kExact;
    report.passes += std::min(t, d) == t ? 2 : 1;
    report.multiply_adds += exact_work(t, d, static_cast<int64_t>(r->sigma.size()));
    report.certified = true;
    report.bound = 0;
    report.blocks = report.fell_back ? report.blocks : 0;
  }
  if (cap > 0) {
    const int64_t k = detail::count_for_fraction(r->sigma.array().square().matrix(), fraction, r->total);
    r->sigma.conservativeResize(k);
    r->components.conservativeResize(Eigen::NoChange, k);
  }
  fix_signs(r->components);
  progress.report(1.0);
  if (o.report != nullptr) *o.report = report;
  return Eigenspace(r->mean.cast<float>(), r->components.cast<float>(), r->sigma, t, r->total,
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
