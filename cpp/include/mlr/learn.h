// Learning: the eigenspace of recorded inputs. An exact method for up to tens of
// thousands of samples (Gram matrix of the smaller side) and a randomized one.
#pragma once

#include <cstdint>
#include <functional>

#include "mlr/eigenspace.h"
#include "mlr/preprocess.h"
#include "mlr/samples.h"

namespace mlr {

enum class LearnMethod {
  kAuto,        ///< exact when min(t, d) <= kExactLimit, else randomized
  kExact,       ///< Gram matrix of the smaller side, top eigenpairs, exact to rounding
  kRandomized,  ///< Halko et al. range finder with power iterations, streaming over pixels
};

/// Above this min(t, d), kAuto chooses the randomized method.
inline constexpr int64_t kExactLimit = 20000;

struct LearnOptions {
  /// Components to keep; 0 chooses by retained_variance.
  int64_t n_components = 0;
  /// Fraction of the total variance to keep, in (0, 1]; 0 means 0.95 when
  /// n_components is 0 too. Give at most one of the two.
  double retained_variance = 0.0;
  /// With retained_variance (or its default): keep at most this many components,
  /// whichever limit comes first (the paper's rule). 0: no cap. A cap above
  /// min(t - 1, d) is that bound.
  int64_t max_components = 0;
  LearnMethod method = LearnMethod::kAuto;
  /// Randomized: extra columns of the random sketch.
  int oversampling = 10;
  /// Randomized: power iterations; -1 iterates until the leading singular values
  /// change by less than 1e-10 of the largest (at most 40 iterations).
  int power_iterations = -1;
  /// Seed of the random start vectors (randomized sketch, Lanczos start).
  uint64_t seed = 0;
  /// Recorded in the model as the transform that produced the samples; not applied.
  /// Default: a vector transform of d values.
  Preprocess preprocess;
  /// Called on the calling thread with the fraction of work done, in [0, 1]. It may
  /// throw to cancel learning; the exception reaches the caller.
  std::function<void(double)> progress;
};

/// Learns the eigenspace of t samples given as the columns of x (d x t; the bytes of
/// a C-order numpy array (t, d)); x is read in place, never copied whole.
///
/// Throws std::invalid_argument, naming expected and actual values, for t < 2, d < 1,
/// n_components outside [1, min(t - 1, d)], retained_variance outside (0, 1], both
/// given, n_components with max_components or max_components < 0, NaN or Inf values, or data with zero variance.
Eigenspace learn(const SamplesRef<uint8_t>& x, const LearnOptions& options = {});
Eigenspace learn(const SamplesRef<float>& x, const LearnOptions& options = {});
Eigenspace learn(SampleView<uint8_t> x, const LearnOptions& options = {});
Eigenspace learn(SampleView<float> x, const LearnOptions& options = {});

}  // namespace mlr
