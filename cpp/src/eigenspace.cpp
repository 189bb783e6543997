// Eigenspace: validation, projection (omega = nu^T (x - mu)), reconstruction and
// the distance from the eigenspace. File I/O is in model_file.cpp.
#include "mlr/eigenspace.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "block_products.h"
#include "parallel_for.h"

namespace mlr {
namespace {

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument("Eigenspace: " + message);
}

void check_features(const char* what, int64_t got, int64_t expected) {
  if (got != expected) {
    throw std::invalid_argument(std::string(what) + ": expected samples of " + std::to_string(expected) +
                                " features, got " + std::to_string(got));
  }
}

}  // namespace

Eigenspace::Eigenspace(Eigen::VectorXf mean, Eigen::MatrixXf components,
                       Eigen::VectorXd singular_values, int64_t n_samples, double total_variance,
                       Preprocess preprocess)
    : mean_(std::move(mean)),
      components_(std::move(components)),
      singular_values_(std::move(singular_values)),
      n_samples_(n_samples),
      total_variance_(total_variance),
      preprocess_(std::move(preprocess)) {
  const int64_t d = mean_.size(), n = components_.cols();
  require(d >= 1, "expected a mean of at least 1 feature, got 0");
  require(components_.rows() == d, "expected components of " + std::to_string(d) + " features, got " +
                                       std::to_string(components_.rows()));
  require(n >= 1, "expected at least 1 component, got 0");
  require(singular_values_.size() == n, "expected " + std::to_string(n) + " singular values, got " +
                                            std::to_string(singular_values_.size()));
  require(mean_.allFinite() && components_.allFinite(), "mean and components must be finite");
  for (int64_t k = 0; k < n; ++k) {
    require(std::isfinite(singular_values_[k]) && singular_values_[k] >= 0,
            "singular values must be finite and >= 0");
    require(k == 0 || singular_values_[k] <= singular_values_[k - 1], "singular values must decrease");
  }
  require(n_samples_ >= 1, "expected n_samples >= 1, got " + std::to_string(n_samples_));
  const double sum = singular_values_.squaredNorm();
  require(std::isfinite(total_variance_) && total_variance_ >= sum * (1 - 1e-6),
          "total_variance must be finite and at least the sum of the eigenvalues");
  require(preprocess_.output_size() == d, "the preprocessing produces " +
                                              std::to_string(preprocess_.output_size()) +
                                              " features, expected " + std::to_string(d));
}

Eigen::VectorXd Eigenspace::explained_variance_ratio() const {
  return eigenvalues() / total_variance_;
}

template <typename T>
void Eigenspace::project_impl(SampleView<T> x, float* out) const {
  check_features("project", x.features, n_features());
  const int64_t n = n_components(), d = n_features();
  detail::parallel_for(x.samples, 1, [&](int64_t begin, int64_t end, int) {
    std::vector<double> omega(n);
    for (int64_t j = begin; j < end; ++j) {
      detail::project_one(x.sample(j), mean_.data(), components_.data(), d, n, omega.data());
      for (int64_t k = 0; k < n; ++k) out[j * n + k] = static_cast<float>(omega[k]);
    }
  });
}

template <typename T>
void Eigenspace::residual_impl(SampleView<T> x, float* out) const {
  check_features("reconstruction_error", x.features, n_features());
  const int64_t n = n_components(), d = n_features();
  detail::parallel_for(x.samples, 1, [&](int64_t begin, int64_t end, int) {
    std::vector<double> omega(n);
    for (int64_t j = begin; j < end; ++j) {
      detail::project_one(x.sample(j), mean_.data(), components_.data(), d, n, omega.data());
      out[j] = static_cast<float>(
          detail::residual_one(x.sample(j), mean_.data(), components_.data(), d, n, omega.data()));
    }
  });
}

void Eigenspace::project(SampleView<uint8_t> x, float* out) const { project_impl(x, out); }
void Eigenspace::project(SampleView<float> x, float* out) const { project_impl(x, out); }

Eigen::MatrixXf Eigenspace::project(const SamplesRef<uint8_t>& x) const {
  Eigen::MatrixXf out(n_components(), x.cols());
  project_impl(SampleView<uint8_t>::from(x), out.data());
  return out;
}

Eigen::MatrixXf Eigenspace::project(const SamplesRef<float>& x) const {
  Eigen::MatrixXf out(n_components(), x.cols());
  project_impl(SampleView<float>::from(x), out.data());
  return out;
}

Eigen::MatrixXf Eigenspace::reconstruct(const Eigen::Ref<const Eigen::MatrixXf>& w) const {
  if (w.rows() != n_components()) {
    throw std::invalid_argument("reconstruct: expected coordinates of " + std::to_string(n_components()) +
                                " components, got " + std::to_string(w.rows()));
  }
  Eigen::MatrixXf out = components_ * w;
  out.colwise() += mean_;
  return out;
}

void Eigenspace::reconstruction_error(SampleView<uint8_t> x, float* out) const { residual_impl(x, out); }
void Eigenspace::reconstruction_error(SampleView<float> x, float* out) const { residual_impl(x, out); }

Eigen::VectorXf Eigenspace::reconstruction_error(const SamplesRef<uint8_t>& x) const {
  Eigen::VectorXf out(x.cols());
  residual_impl(SampleView<uint8_t>::from(x), out.data());
  return out;
}

Eigen::VectorXf Eigenspace::reconstruction_error(const SamplesRef<float>& x) const {
  Eigen::VectorXf out(x.cols());
  residual_impl(SampleView<float>::from(x), out.data());
  return out;
}

}  // namespace mlr
