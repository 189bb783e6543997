// Learning: the eigenspace of recorded inputs. An exact method for up to tens of
// thousands of samples (Gram matrix of the smaller side) and a randomized one.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>

#include "mlr/eigenspace.h"
#include "mlr/preprocess.h"
#include "mlr/samples.h"

namespace mlr {

enum class LearnMethod {
  kAuto,        ///< the one predicted to be faster (see learn()), exact where in doubt
  kExact,       ///< Gram matrix of the smaller side, top eigenpairs, exact to rounding
  kRandomized,  ///< block Krylov over products with the data, certified to `tolerance`
};

/// Above this min(t, d), kAuto chooses the randomized method whatever the cost model says.
inline constexpr int64_t kExactLimit = 20000;
/// kAuto's prediction of the randomized method's blocks (the paper's workload takes 2
/// at 1e-6: bench/learn_bench.py).
inline constexpr int kAutoBlocks = 3;
/// Randomized: the default columns of a block beyond the components wanted (on the
/// paper's workload 3 and 4 were fastest, 2 and 6 to 10 slower: bench/learn_bench.py).
inline constexpr int kDefaultOversampling = 4;

/// What learning did (LearnOptions::report).
struct LearnReport {
  LearnMethod method = LearnMethod::kExact;  ///< the method that produced the model
  /// kAuto tried the randomized method, which was not certified within its budget, so
  /// the model is the exact method's.
  bool fell_back = false;
  int passes = 0;          ///< passes over the data (products; the exact method: 1 or 2)
  int blocks = 0;          ///< randomized: Krylov blocks
  bool certified = true;   ///< every kept eigenvalue within `tolerance` (exact: true)
  /// Randomized: the largest certified bound on |lambda - value| / value over the kept
  /// eigenvalues (exact: 0).
  double bound = 0;
  /// Multiply-adds of the passes over the data (exact: the Gram's min(t, d)^2 max(t, d)
  /// / 2 and the mapping back; randomized: its products), both methods' when one fell back.
  double multiply_adds = 0;
};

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
  /// Randomized: columns of a block beyond the components wanted (a retained_variance
  /// rule first wants min(32, max_components or min(t - 1, d))).
  int oversampling = kDefaultOversampling;
  /// Randomized: -1 adds blocks until every kept eigenvalue is certified to `tolerance`;
  /// q >= 0 stops after q + 1 blocks, certified or not.
  int power_iterations = -1;
  /// Randomized: the relative eigenvalue error to certify, in (0, 1): for each kept
  /// eigenvalue, a bound from its residual (Kato-Temple, else Bauer-Fike) and the
  /// products' rounding (2^-30 of each column, amplified by at most sqrt(total) / value)
  /// on |lambda - value| <= tolerance * value
  /// (a value below 2^-20 of the largest, as in rank-deficient data, is certified as
  /// numerically zero: its bound below 2^-20 of the largest).
  /// Below what the rounding allows, learning stops uncertified (LearnReport says so).
  /// The certificate assumes the space found every eigenvalue above the kept ones (a
  /// random start misses one only when it repeats more than a block's columns); for
  /// float data the double products' own rounding is not counted.
  double tolerance = 1e-6;
  /// Randomized: bytes of working memory learning may take beyond the data and the
  /// model (0: no bound): the images of the space searched within a third of what is
  /// left after the block's own vectors, and for learn_file the chunk of samples read
  /// at a time within another third. Below what one block needs, std::invalid_argument
  /// names the least.
  int64_t memory_limit = 0;
  /// Seed of the random start vectors (randomized sketch, Lanczos start).
  uint64_t seed = 0;
  /// Recorded in the model as the transform that produced the samples; not applied.
  /// Default: a vector transform of d values.
  Preprocess preprocess;
  /// Called on the calling thread with the fraction of work done, in [0, 1]. It may
  /// throw to cancel learning; the exception reaches the caller.
  std::function<void(double)> progress;
  /// If not null, receives what learning did.
  LearnReport* report = nullptr;
};

/// Learns the eigenspace of t samples given as the columns of x (d x t; the bytes of
/// a C-order numpy array (t, d)); x is read in place, never copied whole.
///
/// kAuto, for uint8 data on the AVX2 and scalar kernel levels, predicts both costs in
/// multiply-adds: the exact Gram's min(t, d)^2 max(t, d) / 2 (plus t d n for mapping
/// back) against kAutoBlocks blocks of 3 t d l (l columns a block). Where the
/// randomized method's is below half the exact one's, it runs with that half as its
/// budget, and the exact method takes over if it is not certified within it. Float
/// data, uint8 where the prediction says otherwise, and every level above AVX2 (whose
/// exact Gram kernels are faster, the randomized products being AVX2's) learn exactly
/// up to min(t, d) = kExactLimit.
///
/// Throws std::invalid_argument, naming expected and actual values, for t < 2, d < 1,
/// n_components outside [1, min(t - 1, d)], retained_variance outside (0, 1], both
/// given, n_components with max_components or max_components < 0, oversampling < 0,
/// power_iterations < -1, tolerance outside (0, 1), NaN or Inf values, or data with zero variance.
Eigenspace learn(const SamplesRef<uint8_t>& x, const LearnOptions& options = {});
Eigenspace learn(const SamplesRef<float>& x, const LearnOptions& options = {});
Eigenspace learn(SampleView<uint8_t> x, const LearnOptions& options = {});
Eigenspace learn(SampleView<float> x, const LearnOptions& options = {});

/// Learns from t uint8 samples of d bytes stored row after row in the file at `path`
/// from byte `offset` (a .npy file's data, as Memory's input cache writes it), reading
/// them a chunk at a time: out of core, for data larger than memory. Every product of
/// the randomized method is one pass over the file, and the results are the same
/// values as learn() gives for the samples in memory. kAuto and kRandomized learn
/// this way (kExact needs the data in memory: std::invalid_argument);
/// options.memory_limit bounds the working memory (0: 256 MiB, or an eighth of the
/// data if more). Throws IoError and FormatError for a file that cannot be read or is
/// shorter than offset + t d bytes, and what learn() throws.
Eigenspace learn_file(const std::string& path, int64_t offset, int64_t t, int64_t d,
                      const LearnOptions& options = {});

/// Exact learning in two halves, for a centred Gram matrix summed elsewhere
/// (mlr.distributed reduces one over a cluster's pixel blocks or sample partitions),
/// by the same rules as learn()'s exact method.
struct GramEigenpairs {
  Eigen::VectorXd values;   ///< the kept eigenvalues, decreasing
  Eigen::MatrixXd vectors;  ///< m x k, orthonormal columns
};

/// The top eigenpairs of the exactly centred Gram of the smaller side of t samples of d
/// features: t x t (phi^T phi) where t <= d, else d x d (phi phi^T), both triangles
/// filled, with `trace` the sum of squares of the centred data. As many as `options`
/// ask: n_components, or the fewest reaching retained_variance of the trace (capped by
/// max_components); the method and randomized options are not used. Throws
/// std::invalid_argument for a Gram of another size, one not symmetric or not finite,
/// a trace that is not finite and positive, and the options learn() refuses.
GramEigenpairs gram_eigenpairs(const Eigen::Ref<const Eigen::MatrixXd>& gram, double trace, int64_t t, int64_t d,
                               const LearnOptions& options = {});

/// Randomized learning in two halves, for products computed elsewhere (mlr.distributed
/// maps each block over a cluster's pieces of the data, each read once a block): the
/// top eigenpairs of the centred Gram of the smaller side, A (t x t where t <= d, else
/// d x d), seen only through `apply(u)`, which returns A u (m x l) for a block u (m x l),
/// in float64, each entry a sum of centred products (at most t + d terms in all). As
/// many as `options` ask (as gram_eigenpairs), by learn()'s randomized method: block
/// Krylov iteration, every kept eigenvalue certified to options.tolerance by its
/// residual and the products' rounding (the standard bound for such float64 sums:
/// (t + d) 2^-52 of the trace), or options.power_iterations + 1 blocks; oversampling and seed as
/// there. options.report, if set, receives the method, blocks, passes (one a block),
/// certified, bound and multiply-adds. Throws std::invalid_argument for an `apply` whose
/// result has another shape or is not finite, a trace that is not finite and positive,
/// and the options learn() refuses; what `apply` throws passes through. `perturbation`:
/// how far (spectral norm) the Gram `apply` multiplies by may be from the exact one
/// (the data's own rounding before its products, such as a mean in float64), added to
/// every bound (Weyl).
GramEigenpairs gram_products_eigenpairs(const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& apply,
                                        double trace, int64_t t, int64_t d, const LearnOptions& options = {},
                                        double perturbation = 0);

/// The eigenspace from gram_eigenpairs() or gram_products_eigenpairs(): the mean (d values) and `components`, d x k:
/// where t <= d the images phi v of the eigenvectors (the centred data times each, not
/// yet divided by its singular value), else the eigenvectors themselves; `values` the k
/// eigenvalues. `exact_gram`: the Gram was exact to rounding (integer data, or the
/// features side), so only components of tiny singular values need
/// re-orthogonalising. Counts, caps and signs follow learn(). Throws
/// std::invalid_argument for shapes that do not fit and the options learn() refuses.
Eigenspace eigenspace_from_gram(const Eigen::Ref<const Eigen::VectorXd>& mean,
                                const Eigen::Ref<const Eigen::MatrixXd>& components,
                                const Eigen::Ref<const Eigen::VectorXd>& values, double trace, int64_t t,
                                bool exact_gram, const LearnOptions& options = {});

}  // namespace mlr
