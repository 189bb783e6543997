// learn(): validates, picks the method, and assembles the Eigenspace. Exact:
// centred Gram of the smaller side -> top eigenpairs -> (samples side) a second
// pass nu = phi V / Lambda. Randomized: block Krylov over products with the data
// (krylov.h), certified by residuals, and the same second pass.
#include "mlr/learn.h"

#include <algorithm>
#include <cmath>
#include <functional>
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
  bool images = false;  // components are phi v, not yet divided by sigma
  // complete_basis()'s floor: components of sigma at or below it are re-orthogonalised
  double basis_floor = std::numeric_limits<double>::infinity();
};

// How many components: n wanted (0: by the fraction), the fraction, and the cap.
struct Rule {
  int64_t n = 0;
  double fraction = 0;
  int64_t cap = 0;
};

// The options' rule for t samples of d features; throws for options learn() refuses.
Rule rule_of(int64_t t, int64_t d, const LearnOptions& o) {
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
  if (o.memory_limit < 0) {
    throw std::invalid_argument("learn: memory_limit must be >= 0 bytes (0: no bound), got " +
                                std::to_string(o.memory_limit));
  }
  // a cap computes that many components, and keeps the fewest that reach the fraction
  Rule rule;
  rule.cap = std::min(o.max_components, max_n);
  rule.n = o.n_components > 0 ? o.n_components : rule.cap;
  rule.fraction = o.n_components > 0 ? 0.0 : (o.retained_variance > 0 ? o.retained_variance : 0.95);
  return rule;
}

// The transform recorded with the model: the options' one, or a vector of d values.
Preprocess preprocess_of(int64_t d, const LearnOptions& o) {
  if (o.preprocess.output_size() == 0) return Preprocess::vector(d);
  if (o.preprocess.output_size() != d) {
    throw std::invalid_argument("learn: the preprocessing produces " + std::to_string(o.preprocess.output_size()) +
                                " features, the data has " + std::to_string(d));
  }
  return o.preprocess;
}

// The steps every method ends with: components normalised and completed to an
// orthonormal basis, the count cut to the rule's fraction, signs fixed.
Eigenspace finish(Result r, const Rule& rule, int64_t t, Preprocess preprocess) {
  if (r.images) {
    for (int64_t c = 0; c < r.components.cols(); ++c) {
      if (r.sigma[c] > 0) r.components.col(c) /= r.sigma[c];
    }
  }
  complete_basis(r.components, r.sigma, r.basis_floor);
  if (rule.cap > 0) {
    const int64_t k = detail::count_for_fraction(r.sigma.array().square().matrix(), rule.fraction, r.total);
    r.sigma.conservativeResize(k);
    r.components.conservativeResize(Eigen::NoChange, k);
  }
  fix_signs(r.components);
  return Eigenspace(r.mean.cast<float>(), r.components.cast<float>(), r.sigma, t, r.total, std::move(preprocess));
}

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
  r.images = gram.samples_side;
  if (gram.samples_side) {
    gram.storage.resize(0, 0);  // the t x t Gram is no longer needed
    r.components = detail::centred_times(x, top.vectors.leftCols(k), r.mean, progress.slice(0.85, 1.0));
  } else {
    r.components = top.vectors.leftCols(k);
  }
  // the Gram of uint8 data is exact (eps_gram ~ 1e-16): only sigma < 1e-3 sigma_0
  // needs care; float products carry eps_gram ~ 1e-6, so every column does
  const bool exact_gram = std::is_same_v<T, uint8_t> || !gram.samples_side;
  if (exact_gram && k > 0) r.basis_floor = 1e-3 * r.sigma[0];
  return r;
}

// The block size: the components wanted (a fraction's first guess: 32, or its cap)
// and the oversampling.
int64_t block_of(int64_t n, int64_t max_n, int oversampling) {
  return (n > 0 ? n : std::min<int64_t>(max_n, 32)) + oversampling;
}

// The working memory of the randomized method beyond the data and the model, for a
// block of l columns: the block's vectors on both sides, the space's bases, the
// products' rounded multipliers and integer sums, and two blocks of images.
double block_memory(int64_t t, int64_t d, int64_t l) {
  const double s = static_cast<double>(std::min(t, d)), L = static_cast<double>(std::max(t, d));
  const double cols = static_cast<double>(l);
  return 8.0 * cols * (12.0 * s + 6.0 * L) + 16.0 * cols * static_cast<double>(d) + 16.0 * L * cols;
}

// What a memory limit leaves the space's images and a file's chunk of samples.
struct Budget {
  double images = 0;       // 0: the default (krylov.h)
  int64_t chunk_rows = 0;  // learn_file: samples read at a time
};

Budget budget_of(int64_t t, int64_t d, int64_t l, int64_t limit, bool file) {
  Budget b;
  if (limit <= 0) return b;
  const double fixed = block_memory(t, d, l);
  const double chunk = file ? static_cast<double>(detail::kChunkAlign) * static_cast<double>(d) : 0.0;
  const double need = fixed + 3.0 * chunk + 3.0 * 8.0 * static_cast<double>(std::max(t, d));
  if (static_cast<double>(limit) < need) {
    throw std::invalid_argument("learn: memory_limit " + std::to_string(limit) + " bytes is below the " +
                                std::to_string(static_cast<int64_t>(std::ceil(need))) + " that learning " +
                                shape_text(t, d) + " in blocks of " + std::to_string(l) +
                                " columns needs" + (file ? " (reading at least " +
                                std::to_string(detail::kChunkAlign) + " samples at a time)" : ""));
  }
  const double third = (static_cast<double>(limit) - fixed) / 3.0;
  b.images = third;
  if (file) b.chunk_rows = static_cast<int64_t>(third / static_cast<double>(d));
  return b;
}

// The largest bound relative to its value (numerically zero values are certified as
// zero instead, and left out).
double relative_bound(const detail::KrylovResult& kr) {
  double bound = 0;
  const double zero = kr.values.size() > 0 ? detail::kZero * std::max(kr.values[0], 0.0) : 0.0;
  for (int64_t i = 0; i < kr.values.size(); ++i) {
    if (kr.values[i] <= zero && kr.bounds[i] <= zero) continue;
    bound = std::max(bound, kr.values[i] > 0 ? kr.bounds[i] / kr.values[i] : std::numeric_limits<double>::infinity());
  }
  return bound;
}

// nullopt when a budget (work_limit > 0) ran out before every eigenvalue was certified
std::optional<Result> randomized(const detail::CentredData& phi, const std::function<void()>& not_finite, int64_t n,
                                 double fraction, const LearnOptions& o, double work_limit, double image_budget,
                                 LearnReport& report, const Progress& progress) {
  const int64_t t = phi.samples(), d = phi.features();
  if (!std::isfinite(phi.total())) not_finite();
  check_variance(phi.total(), t);
  detail::KrylovOptions k;
  k.n = n;
  k.fraction = fraction > 0 ? fraction : 1.0;
  k.block = block_of(n, std::min(t - 1, d), o.oversampling);
  k.image_budget = image_budget;
  k.tolerance = o.tolerance;
  k.blocks = o.power_iterations >= 0 ? o.power_iterations + 1 : 0;
  k.work_limit = work_limit;
  k.seed = o.seed;
  const detail::KrylovResult kr = detail::block_krylov(phi, k, progress.slice(0, 0.9));
  report.passes += kr.passes;
  report.blocks = kr.blocks;
  report.multiply_adds += kr.work;
  report.certified = kr.certified;
  report.bound = relative_bound(kr);
  if (!kr.certified && work_limit > 0) return std::nullopt;
  const int64_t kept = std::min<int64_t>(kr.values.size(), std::min(t - 1, d));
  Result r;
  r.mean = phi.mean();
  r.total = phi.total();
  r.sigma = kr.values.head(kept).cwiseMax(0.0).cwiseSqrt();
  if (kr.samples_side) {  // nu = phi v / sigma, from the images the iteration kept
    if (kr.images.rows() != d) throw std::logic_error("learn: the randomized method kept no images");
    r.components = kr.images.leftCols(kept);
    r.images = true;  // phi v_i / sigma_i are orthogonal only to within the residuals: all completed
  } else {
    r.components = kr.vectors.leftCols(kept);  // Ritz vectors: orthonormal already
    r.basis_floor = -std::numeric_limits<double>::infinity();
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
  const Rule rule = rule_of(t, d, o);
  Preprocess preprocess = preprocess_of(d, o);
  const int64_t n = rule.n;
  const double fraction = rule.fraction;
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
    const double images = budget_of(t, d, block, o.memory_limit, false).images;
    const std::unique_ptr<detail::CentredData> phi = detail::centred_data(x);
    report.passes = 1;  // the moments
    report.method = LearnMethod::kRandomized;
    r = randomized(*phi, [&] { throw_not_finite(x); }, n, fraction, o, budget, images, report,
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
  Eigenspace e = finish(std::move(*r), rule, t, std::move(preprocess));
  progress.report(1.0);
  if (o.report != nullptr) *o.report = report;
  return e;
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

Eigenspace learn_file(const std::string& path, int64_t offset, int64_t t, int64_t d, const LearnOptions& o) {
  if (t < 2 || d < 1) throw std::invalid_argument("learn_file: expected at least 2 samples, got " + shape_text(t, d));
  if (offset < 0) throw std::invalid_argument("learn_file: expected an offset >= 0, got " + std::to_string(offset));
  if (o.method == LearnMethod::kExact) {
    throw std::invalid_argument("learn_file: the exact method needs the samples in memory; out of core learning is "
                                "randomized (method 'auto' or 'randomized')");
  }
  if (o.memory_limit < 0) {
    throw std::invalid_argument("learn_file: expected a memory_limit >= 0 bytes, got " +
                                std::to_string(o.memory_limit));
  }
  const Rule rule = rule_of(t, d, o);
  Preprocess preprocess = preprocess_of(d, o);
  const int64_t max_n = std::min(t - 1, d);
  const int64_t block = block_of(rule.n, max_n, o.oversampling);
  int64_t limit = o.memory_limit;
  if (limit == 0) {
    const double least = 2.0 * block_memory(t, d, block) + 4.0 * static_cast<double>(detail::kChunkAlign) * d;
    limit = static_cast<int64_t>(std::max({static_cast<double>(int64_t{256} << 20),
                                           static_cast<double>(t) * static_cast<double>(d) / 8.0, least}));
  }
  const Budget budget = budget_of(t, d, block, limit, true);
  const Progress progress{&o.progress, 0.0, 1.0};
  progress.report(0.0);
  LearnReport report;
  report.method = LearnMethod::kRandomized;
  report.passes = 1;  // the moments
  const std::unique_ptr<detail::CentredData> phi =
      detail::centred_data(detail::samples_in_file(path, offset, t, d, budget.chunk_rows));
  std::optional<Result> r = randomized(*phi, [] { throw std::logic_error("learn_file: uint8 sums are finite"); },
                                       rule.n, rule.fraction, o, 0, budget.images, report, progress);
  Eigenspace e = finish(std::move(*r), rule, t, std::move(preprocess));
  progress.report(1.0);
  if (o.report != nullptr) *o.report = report;
  return e;
}

GramEigenpairs gram_eigenpairs(const Eigen::Ref<const Eigen::MatrixXd>& gram, double trace, int64_t t, int64_t d,
                               const LearnOptions& o) {
  if (t < 2 || d < 1) throw std::invalid_argument("gram_eigenpairs: expected at least 2 samples, got " + shape_text(t, d));
  const Rule rule = rule_of(t, d, o);
  const int64_t m = std::min(t, d);
  if (gram.rows() != m || gram.cols() != m) {
    throw std::invalid_argument("gram_eigenpairs: expected the " + std::to_string(m) + " x " + std::to_string(m) +
                                " Gram of the smaller side of " + shape_text(t, d) + ", got " +
                                std::to_string(gram.rows()) + " x " + std::to_string(gram.cols()));
  }
  if (!gram.allFinite()) throw std::invalid_argument("gram_eigenpairs: the Gram has values that are not finite");
  const double scale = gram.cwiseAbs().maxCoeff();
  for (int64_t j = 0; j < m; ++j) {
    for (int64_t i = j + 1; i < m; ++i) {
      if (std::abs(gram(i, j) - gram(j, i)) > 1e-12 * scale) {
        std::ostringstream msg;
        msg << "gram_eigenpairs: the Gram is not symmetric: (" << i << ", " << j << ") is " << gram(i, j)
            << ", (" << j << ", " << i << ") is " << gram(j, i);
        throw std::invalid_argument(msg.str());
      }
    }
  }
  if (!(std::isfinite(trace) && trace > 0)) {
    std::ostringstream msg;
    msg << "gram_eigenpairs: expected a finite, positive trace (the centred data's sum of squares), got " << trace;
    throw std::invalid_argument(msg.str());
  }
  const detail::SymmetricRef a(gram.data(), m, m, Eigen::OuterStride<>(gram.outerStride()));
  detail::TopEigen top = detail::top_eigenpairs(a, rule.n, rule.fraction, trace, o.seed, Progress{});
  const int64_t k = std::min<int64_t>(top.values.size(), std::min(t - 1, d));
  return GramEigenpairs{top.values.head(k), top.vectors.leftCols(k)};
}

GramEigenpairs gram_products_eigenpairs(const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& apply,
                                        double trace, int64_t t, int64_t d, const LearnOptions& o,
                                        double perturbation) {
  if (t < 2 || d < 1) {
    throw std::invalid_argument("gram_products_eigenpairs: expected at least 2 samples, got " + shape_text(t, d));
  }
  if (!(std::isfinite(trace) && trace > 0)) {
    std::ostringstream msg;
    msg << "gram_products_eigenpairs: expected a finite, positive trace (the centred data's sum of squares), got "
        << trace;
    throw std::invalid_argument(msg.str());
  }
  if (!apply) throw std::invalid_argument("gram_products_eigenpairs: expected a product, got none");
  const Rule rule = rule_of(t, d, o);  // and the tolerance, oversampling and seed learn() refuses
  const int64_t max_n = std::min(t - 1, d);
  detail::GramProducts a;
  a.side = std::min(t, d);
  a.long_side = std::max(t, d);
  a.max_n = max_n;
  a.samples_side = t <= d;
  a.total = trace;
  a.work_per_column = static_cast<double>(t) * static_cast<double>(d);
  a.perturbation = perturbation;
  a.apply = apply;
  detail::KrylovOptions k;
  k.n = rule.n;
  k.fraction = rule.fraction > 0 ? rule.fraction : 1.0;
  k.block = block_of(rule.n, max_n, o.oversampling);
  k.tolerance = o.tolerance;
  k.blocks = o.power_iterations >= 0 ? o.power_iterations + 1 : 0;
  k.seed = o.seed;
  const detail::KrylovResult kr = detail::block_krylov(a, k, Progress{&o.progress, 0.0, 1.0});
  if (o.report != nullptr) {
    LearnReport report;
    report.method = LearnMethod::kRandomized;
    report.passes = kr.passes;
    report.blocks = kr.blocks;
    report.multiply_adds = kr.work;
    report.certified = kr.certified;
    report.bound = relative_bound(kr);
    *o.report = report;
  }
  const int64_t kept = std::min<int64_t>(kr.values.size(), max_n);
  return GramEigenpairs{kr.values.head(kept), kr.vectors.leftCols(kept)};
}

Eigenspace eigenspace_from_gram(const Eigen::Ref<const Eigen::VectorXd>& mean,
                                const Eigen::Ref<const Eigen::MatrixXd>& components,
                                const Eigen::Ref<const Eigen::VectorXd>& values, double trace, int64_t t,
                                bool exact_gram, const LearnOptions& o) {
  const int64_t d = mean.size();
  if (t < 2 || d < 1) {
    throw std::invalid_argument("eigenspace_from_gram: expected at least 2 samples and a mean, got " +
                                shape_text(t, d));
  }
  const Rule rule = rule_of(t, d, o);
  const int64_t k = values.size();
  if (k < 1 || k > std::min(t - 1, d) || components.rows() != d || components.cols() != k) {
    throw std::invalid_argument("eigenspace_from_gram: expected " + std::to_string(d) + " x k components for k = " +
                                std::to_string(k) + " eigenvalues in [1, " + std::to_string(std::min(t - 1, d)) +
                                "], got " + std::to_string(components.rows()) + " x " +
                                std::to_string(components.cols()));
  }
  if (!mean.allFinite() || !components.allFinite() || !values.allFinite()) {
    throw std::invalid_argument("eigenspace_from_gram: the mean, components and eigenvalues must be finite");
  }
  for (int64_t i = 1; i < k; ++i) {
    if (values[i] > values[i - 1]) throw std::invalid_argument("eigenspace_from_gram: the eigenvalues must decrease");
  }
  check_variance(trace, t);
  // as many as the rule asks of those given (gram_eigenpairs gives just that many)
  const int64_t use = rule.n > 0 ? std::min(k, rule.n)
                                 : std::min(k, std::max<int64_t>(1, detail::count_for_fraction(values, rule.fraction,
                                                                                                trace)));
  Result r;
  r.mean = mean;
  r.components = components.leftCols(use);
  r.sigma = values.head(use).cwiseMax(0.0).cwiseSqrt();
  r.total = trace;
  r.images = t <= d;
  if (!r.images || exact_gram) r.basis_floor = 1e-3 * r.sigma[0];
  return finish(std::move(r), rule, t, preprocess_of(d, o));
}

}  // namespace mlr
