// Internal: products of the centred data matrix phi = X - mu 1^T (d x t) with thin
// matrices, streaming over blocks of features. Pass 2 of exact learning
// (nu = phi V / Lambda) and the passes of randomized learning use them.
#pragma once

#include <Eigen/Core>

#include "mlr/samples.h"
#include "progress.h"

namespace mlr::detail {

/// y = phi w for w (t x l): returns d x l. If `mean` is empty on entry it is
/// computed in the same pass (exactly, in double) and returned through it.
template <typename T>
Eigen::MatrixXd centred_times(SampleView<T> x, const Eigen::MatrixXd& w, Eigen::VectorXd& mean,
                              const Progress& progress);

/// z = phi^T q for q (d x l): returns t x l.
template <typename T>
Eigen::MatrixXd centred_transpose_times(SampleView<T> x, const Eigen::VectorXd& mean,
                                        const Eigen::MatrixXd& q, const Progress& progress);

}  // namespace mlr::detail

namespace mlr::detail {

/// out[k] = nu_k . (x - mu) for the n components of a d x n column-major matrix,
/// accumulated in double.
void project_one(const uint8_t* x, const float* mean, const float* components, int64_t d,
                 int64_t n, double* out);
void project_one(const float* x, const float* mean, const float* components, int64_t d,
                 int64_t n, double* out);
/// |x - mu - nu omega|, omega from project_one.
double residual_one(const uint8_t* x, const float* mean, const float* components, int64_t d,
                    int64_t n, const double* omega);
double residual_one(const float* x, const float* mean, const float* components, int64_t d,
                    int64_t n, const double* omega);
/// The part of |x - mu - nu omega|^2 over features [p0, p1).
double residual_squared(const uint8_t* x, const float* mean, const float* components, int64_t d, int64_t n,
                        const double* omega, int64_t p0, int64_t p1);
double residual_squared(const float* x, const float* mean, const float* components, int64_t d, int64_t n,
                        const double* omega, int64_t p0, int64_t p1);

}  // namespace mlr::detail
