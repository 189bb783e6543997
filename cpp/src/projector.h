// Internal: fast projection of queries for recognition. The eigenspace's components
// (and its mean) are copied into a feature-blocked layout that one pass over a
// query reads sequentially; omega = nu^T x - nu^T mu with nu^T mu precomputed, and
// the distance from the eigenspace from |x - mu|^2 - |omega|^2 in the same pass (the
// mean is one more row of the blocked copy).
#pragma once

#include <cstdint>
#include <vector>

#include "mlr/eigenspace.h"
#include "mlr/samples.h"

namespace mlr::detail {

class Projector {
 public:
  /// Keeps a reference to e, which must outlive the projector.
  explicit Projector(const Eigenspace& e);

  int64_t n_features() const noexcept { return d_; }
  int64_t n_components() const noexcept { return n_; }

  /// omega (n values) and, if residual is not null, |x - mu - nu omega| for one
  /// sample of n_features() values. Large inputs use all threads; the result is the
  /// same bits on any number of threads. The residual comes from |x - mu|^2 -
  /// |omega|^2, which loses digits when it is small: below a tenth of |x - mu| a
  /// second, exact pass computes it instead.
  void project(const uint8_t* x, float* omega, float* residual) const;
  void project(const float* x, float* omega, float* residual) const;
  /// The same for each sample of a batch (parallel over samples).
  template <typename T>
  void project(SampleView<T> x, float* omega, float* residuals) const;

 private:
  struct Pass {
    int rows;             // rows in this pass (the mean first in pass 0)
    int64_t offset;       // where its blocks start in blocked_
    int first_component;  // the component of its first component row
  };
  template <typename T>
  void project_one(const T* x, float* omega, float* residual, bool parallel) const;

  const Eigenspace* eigenspace_;  // for the exact residual of queries near the eigenspace
  int64_t d_, n_, blocks_, segments_;
  std::vector<Pass> passes_;
  std::vector<float> blocked_;
  std::vector<double> components_dot_mean_;  // nu^T mu
};

}  // namespace mlr::detail
