// Internal: the top eigenpairs of phi^T phi (t <= d) or phi phi^T (d < t) by block
// Krylov iteration over products with the centred data, stopped when every kept
// eigenvalue is certified by its residual to a relative tolerance.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>

#include "centred_data.h"
#include "progress.h"

namespace mlr::detail {

/// Values below this fraction of the largest are numerically zero: certified as zero
/// once their bound is below it too, not relative to themselves.
inline constexpr double kZero = 0x1p-20;

struct KrylovOptions {
  /// Eigenpairs to certify; 0: the fewest whose values reach `fraction` of the total.
  int64_t n = 0;
  double fraction = 0.95;
  /// Columns of a block (at least n + 1 when n is given).
  int64_t block = 16;
  /// Relative bound to certify: |lambda_i - value_i| <= tolerance * value_i (for a value
  /// numerically zero, see kZero).
  double tolerance = 1e-6;
  /// > 0: exactly this many blocks, certified or not. Otherwise blocks are added until
  /// certified, or until the bounds stall (a tolerance below the rounding's reach).
  int blocks = 0;
  /// > 0: give up (uncertified) before a block would pass this many multiply-adds.
  double work_limit = 0;
  /// > 0: bytes the images of the space (on the long side, in double) may take; at
  /// least two blocks' are kept whatever it says. 0: a quarter of the data's t d
  /// values' count, or 64 MiB, whichever is more.
  double image_budget = 0;
  uint64_t seed = 0;
};

struct KrylovResult {
  /// Ritz values (eigenvalues of the short side's Gram), descending, k of them.
  Eigen::VectorXd values;
  /// Their Ritz vectors on the short side (samples when t <= d), orthonormal.
  Eigen::MatrixXd vectors;
  /// t <= d: phi vectors (d x k), from the images the iteration kept (no further pass);
  /// empty when a budget stopped it right after a restart.
  Eigen::MatrixXd images;
  /// Upper bounds on |lambda_i - values_i|, if the space missed no eigenvalue above the
  /// kept ones. The Ritz values are lower bounds but for the products' rounding, whose
  /// share the bounds include.
  Eigen::VectorXd bounds;
  /// Residual norms |A v_i - values_i v_i|, rounding of the products included.
  Eigen::VectorXd residuals;
  bool samples_side = true;
  bool certified = false;
  int passes = 0;  ///< products with the data (each one pass over it)
  int blocks = 0;
  double work = 0;  ///< multiply-adds of those products
};

KrylovResult block_krylov(const CentredData& phi, const KrylovOptions& options, const Progress& progress);

/// The short side's Gram A (side x side, symmetric, positive semidefinite) seen only
/// through A u for blocks u, computed elsewhere in float64 (mlr.distributed's workers,
/// each reading its piece of the data once a block). The iteration is the one above,
/// its Gram taken as u^T A u; the products' rounding is counted by the standard bound
/// for float64 sums of side + long_side centred products, (side + long_side) 2^-52
/// total |u| a column, and no images are kept (map the vectors back yourself).
struct GramProducts {
  int64_t side = 0;
  int64_t long_side = 0;     ///< terms summed in each of A's entries
  int64_t max_n = 0;         ///< eigenpairs at most (min(t - 1, d)); 0: side
  bool samples_side = true;  ///< reported back in the result
  double total = 0;          ///< trace(A): the variance a fraction is of
  double work_per_column = 0;  ///< multiply-adds of one column's phi u (A u costs twice that)
  /// |A' - A| (spectral norm) at most, for the A' that apply() multiplies by (the data's
  /// own rounding before its products, such as its centring): added to every bound.
  double perturbation = 0;
  std::function<Eigen::MatrixXd(const Eigen::MatrixXd& u)> apply;  ///< A u, side x columns
};
KrylovResult block_krylov(const GramProducts& a, const KrylovOptions& options, const Progress& progress);

/// rows x cols standard normal values from `seed` (the same on every platform).
Eigen::MatrixXd gaussian_matrix(int64_t rows, int64_t cols, uint64_t seed);

}  // namespace mlr::detail
