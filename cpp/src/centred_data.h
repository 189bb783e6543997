// Internal: the centred data phi = X - mu 1^T (d x t) seen only through its products
// with thin matrices, as randomized learning sees it (krylov.h). uint8 data multiply
// exactly in integers, by multipliers rounded to int16 digits; float data in double.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "mlr/samples.h"
#include "progress.h"
#include "sample_source.h"

namespace mlr::detail {

class CentredData {
 public:
  virtual ~CentredData() = default;
  int64_t samples() const { return samples_; }
  int64_t features() const { return features_; }
  /// Per-feature mean (d values), exact for uint8.
  const Eigen::VectorXd& mean() const { return mean_; }
  /// Sum of squares of the centred data (trace of phi^T phi), exact for uint8.
  double total() const { return total_; }

  /// What a product multiplied: its multiplier rounded, and how far each column moved.
  struct Rounded {
    Eigen::MatrixXd* used = nullptr;     ///< if set, receives the rounded multiplier
    Eigen::VectorXd* moved = nullptr;    ///< if set, receives each column's |change|
  };

  /// phi w (d x l) for w (t x l). Each product is exact but for one rounding of each
  /// entry, for the multiplier it was given after rounding it to `digits` (1 or 2)
  /// int16 digits, 15 or 30 significant bits of each column's largest magnitude
  /// (uint8 data; float data multiply w itself, which moves nothing).
  virtual Eigen::MatrixXd times(const Eigen::MatrixXd& w, int digits, Rounded rounded,
                                const Progress& progress) const = 0;
  /// phi^T q (t x l) for q (d x l), likewise.
  virtual Eigen::MatrixXd transpose_times(const Eigen::MatrixXd& q, int digits, Rounded rounded,
                                          const Progress& progress) const = 0;

  /// Multiply-adds of one product with l columns rounded to `digits`.
  virtual double work(int64_t l, int digits) const = 0;

 protected:
  int64_t samples_ = 0, features_ = 0;
  Eigen::VectorXd mean_;
  double total_ = 0;
};

/// The data read in place (it must outlive the result); one pass computes the mean
/// and total.
std::unique_ptr<CentredData> centred_data(SampleView<uint8_t> x);
std::unique_ptr<CentredData> centred_data(SampleView<float> x);
/// uint8 samples a chunk at a time (a file larger than memory): each product one pass.
std::unique_ptr<CentredData> centred_data(std::unique_ptr<SampleSource> x);

}  // namespace mlr::detail
