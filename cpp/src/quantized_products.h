// Internal: products of the centred uint8 data phi = X - mu 1^T (d x t) with thin
// matrices rounded to int16 digits, exact in integers and then rounded once:
// randomized learning's passes (see krylov.h).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mlr/samples.h"
#include "progress.h"
#include "sample_source.h"

namespace mlr::detail {

/// The exact per-feature sums of uint8 samples, and what follows from them.
struct IntegerMoments {
  std::vector<int64_t> sums;  ///< d values
  Eigen::VectorXd mean;       ///< sums / t
  double total = 0;           ///< sum of squares of the centred data
};

/// One pass over the samples.
IntegerMoments integer_moments(SampleView<uint8_t> x);
IntegerMoments integer_moments(const SampleSource& x);

/// A thin matrix rounded by columns to `digits` (1 or 2) int16 digits: column c is
/// 2^unit[c] times integers of 15 (one digit) or 30 (two) significant bits of its
/// largest magnitude, integer = sum_k digit_k 2^(15 (digits - 1 - k)).
struct RoundedColumns {
  int64_t rows = 0, cols = 0;
  int digits = 1;
  std::vector<int16_t> values;  ///< rows x (cols * digits), column-major; column c's digit k is column c * digits + k
  std::vector<int> unit;        ///< cols values
  /// The rounded values, exactly (rows x cols).
  Eigen::MatrixXd matrix() const;
  /// |w - rounded| of each column (what the rounding moved it by).
  Eigen::VectorXd error;
};

/// Rounds w (finite) as RoundedColumns describes.
RoundedColumns round_columns(const Eigen::MatrixXd& w, int digits);

/// phi w (d x l) for the rounded w (t x l): exact but for one rounding of each entry.
/// From a source of several chunks, the same values (the sums are integers): one pass
/// over it, with d x l x digits 64-bit sums kept meanwhile.
Eigen::MatrixXd quantized_times(SampleView<uint8_t> x, const IntegerMoments& moments, const RoundedColumns& w,
                                const Progress& progress);
Eigen::MatrixXd quantized_times(const SampleSource& x, const IntegerMoments& moments, const RoundedColumns& w,
                                const Progress& progress);
/// phi^T q (t x l) for the rounded q (d x l), likewise (one chunk's rows at a time).
Eigen::MatrixXd quantized_transpose_times(SampleView<uint8_t> x, const IntegerMoments& moments,
                                          const RoundedColumns& q, const Progress& progress);
Eigen::MatrixXd quantized_transpose_times(const SampleSource& x, const IntegerMoments& moments,
                                          const RoundedColumns& q, const Progress& progress);

}  // namespace mlr::detail
