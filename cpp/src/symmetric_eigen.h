// Internal: the largest eigenpairs of a symmetric positive semi-definite matrix,
// by a dense solver for small matrices and Lanczos (full reorthogonalisation)
// otherwise.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "progress.h"

namespace mlr::detail {

struct TopEigen {
  Eigen::VectorXd values;   ///< decreasing
  Eigen::MatrixXd vectors;  ///< m x k, orthonormal columns
};

using SymmetricRef = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;

/// The k largest eigenpairs of a (m x m, both triangles filled). With k == 0, as
/// many as it takes for their eigenvalues to sum to `fraction` of `trace`.
TopEigen top_eigenpairs(const SymmetricRef& a, int64_t k, double fraction, double trace,
                        uint64_t seed, const Progress& progress);

/// The smallest count whose leading values sum to at least fraction * trace
/// (values decreasing); values.size() if none does.
int64_t count_for_fraction(const Eigen::VectorXd& values, double fraction, double trace);

}  // namespace mlr::detail
