// The learned eigenspace {mu, Lambda, nu} of the paper: mean, singular values and
// orthonormal components, with projection, reconstruction and the model file.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "mlr/preprocess.h"
#include "mlr/samples.h"

namespace mlr {

/// The eigenspace of d-dimensional samples: mean mu (d), n orthonormal components nu
/// (d x n, one component per column) and the singular values Lambda (n) of the
/// centred data matrix, in decreasing order. Eigenvalues are lambda = Lambda^2.
class Eigenspace {
 public:
  /// Assembles an eigenspace. Throws std::invalid_argument unless mean has d values,
  /// components is d x n with n >= 1, singular_values has n finite values >= 0 in
  /// decreasing order, n_samples >= 1 and total_variance >= sum(Lambda^2) (up to
  /// rounding), and preprocess.output_size() == d.
  Eigenspace(Eigen::VectorXf mean, Eigen::MatrixXf components, Eigen::VectorXd singular_values,
             int64_t n_samples, double total_variance, Preprocess preprocess);

  int64_t n_features() const noexcept { return mean_.size(); }
  int64_t n_components() const noexcept { return components_.cols(); }
  int64_t n_samples() const noexcept { return n_samples_; }
  /// mu, d values.
  const Eigen::VectorXf& mean() const noexcept { return mean_; }
  /// nu, d x n column-major: the bytes of a C-order (n, d) array.
  const Eigen::MatrixXf& components() const noexcept { return components_; }
  /// Lambda, the singular values of the centred d x t data matrix.
  const Eigen::VectorXd& singular_values() const noexcept { return singular_values_; }
  /// lambda = Lambda^2.
  Eigen::VectorXd eigenvalues() const { return singular_values_.array().square(); }
  /// The sum of squares of the centred data (the sum of all t - 1 eigenvalues).
  double total_variance() const noexcept { return total_variance_; }
  /// lambda / total_variance.
  Eigen::VectorXd explained_variance_ratio() const;
  const Preprocess& preprocess() const noexcept { return preprocess_; }

  /// omega = nu^T (x - mu) for each column of x (d x m): returns n x m.
  /// Throws std::invalid_argument if x has other than d rows.
  Eigen::MatrixXf project(const SamplesRef<uint8_t>& x) const;
  Eigen::MatrixXf project(const SamplesRef<float>& x) const;
  /// The same into caller-owned memory: out has room for m * n floats and receives
  /// sample j's coordinates at out + j * n.
  void project(SampleView<uint8_t> x, float* out) const;
  void project(SampleView<float> x, float* out) const;

  /// mu + nu w for each column of w (n x m): returns d x m.
  Eigen::MatrixXf reconstruct(const Eigen::Ref<const Eigen::MatrixXf>& w) const;

  /// |x - mu - nu nu^T (x - mu)| per column: the distance of each sample from the
  /// eigenspace (m values).
  Eigen::VectorXf reconstruction_error(const SamplesRef<uint8_t>& x) const;
  Eigen::VectorXf reconstruction_error(const SamplesRef<float>& x) const;
  void reconstruction_error(SampleView<uint8_t> x, float* out) const;
  void reconstruction_error(SampleView<float> x, float* out) const;

  /// Writes the model file (format in docs/model-format.md): a checksummed container,
  /// written to a temporary file and renamed, so an existing file is never half
  /// overwritten. Throws IoError.
  void save(const std::string& path) const;
  /// Reads a model file. Throws FormatError (naming the file and the problem) for
  /// anything truncated, corrupted, foreign or of an unknown version; IoError if it
  /// cannot be read. Never allocates more than the file's size.
  static Eigenspace load(const std::string& path);

  /// The file's bytes, as save() writes them.
  std::string serialize() const;
  /// Parses bytes from serialize(); `name` is used in error messages.
  static Eigenspace deserialize(const std::string& bytes, const std::string& name);

 private:
  template <typename T>
  void project_impl(SampleView<T> x, float* out) const;
  template <typename T>
  void residual_impl(SampleView<T> x, float* out) const;

  Eigen::VectorXf mean_;
  Eigen::MatrixXf components_;
  Eigen::VectorXd singular_values_;
  int64_t n_samples_ = 0;
  double total_variance_ = 0;
  Preprocess preprocess_;
};

}  // namespace mlr
