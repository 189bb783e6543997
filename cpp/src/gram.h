// Internal: the exactly centred Gram matrix of the smaller side of a sample matrix,
// the first pass of exact learning.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "mlr/samples.h"
#include "progress.h"

namespace mlr::detail {

struct CentredGram {
  /// m x m symmetric, both triangles filled; storage has outer stride `stride`.
  Eigen::MatrixXd storage;
  int64_t m = 0;
  /// true: K = phi^T phi (t x t, samples side, t <= d); false: C = phi phi^T (d x d).
  bool samples_side = true;
  /// The per-feature mean (d values); filled for the features side and for float
  /// samples-side input (empty otherwise: pass 2 computes it).
  Eigen::VectorXd mean;
  /// trace = sum of squares of the centred data.
  double trace = 0;

  Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>> matrix() const {
    return {storage.data(), m, m, Eigen::OuterStride<>(storage.rows())};
  }
};

/// uint8: raw integer products (exact), then centred exactly in 128-bit integers.
CentredGram centred_gram(SampleView<uint8_t> x, const Progress& progress);
/// float: each block centred by its exact per-feature mean, float products added
/// block by block into double.
CentredGram centred_gram(SampleView<float> x, const Progress& progress);

/// Per-feature mean (d) and the total sum of squares of the centred data, in one
/// pass (exact for uint8).
void feature_moments(SampleView<uint8_t> x, Eigen::VectorXd& mean, double& total);
void feature_moments(SampleView<float> x, Eigen::VectorXd& mean, double& total);

}  // namespace mlr::detail
