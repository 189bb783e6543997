// Internal: the Recognizer's scan copy of its stored samples. Coordinates in float,
// or in half precision (each dimension divided by a power of two that brings its
// largest value inside the half range), in blocks of 16 with each sample's norms;
// the approximate scans over it (one query and its four metrics, or a batch of query
// vectors), on every thread for a large memory; and how far a scan's key may be from
// the exact one, which the exact re-rank needs to prove its answer.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "aligned_buffer.h"
#include "kernels/batch_scan_kernels.h"
#include "kernels/scan_kernels.h"
#include "mlr/recognizer.h"

namespace mlr::detail {

class ScanStore {
 public:
  /// projections: n x N; inverse_lambda2: 1 / Lambda^2 per dimension (0 where Lambda
  /// is 0). precision kAuto is resolved here (see resolve()).
  ScanStore(const Eigen::MatrixXf& projections, const Eigen::VectorXd& inverse_lambda2, ScanPrecision precision);

  /// kFloat32 or kFloat16: what `wanted` means for N samples of n coordinates.
  static ScanPrecision resolve(ScanPrecision wanted, int64_t count, int64_t n);

  ScanPrecision precision() const noexcept { return precision_; }
  /// The bytes the store holds.
  int64_t bytes() const noexcept;
  int64_t blocks() const noexcept { return (count_ + kScanBlock - 1) / kScanBlock; }

  /// One query (q = omega, q2 = omega / Lambda^2, n values each): offers every sample
  /// to lists[m] for each metric m whose bit is set, under ScanFunction's keys.
  void scan_query(const double* q, const double* q2, unsigned metrics, TopK* lists) const;
  /// Several query vectors in one pass (each n values: an omega or an omega / Lambda^2),
  /// n_vectors <= kMaxScanVectors; targets[t].list points into lists[0, n_lists).
  void scan_vectors(const double* const* vectors, int n_vectors, const ScanTarget* targets, int n_targets,
                    TopK* lists, int n_lists) const;

  /// Whether key_bound() holds for this query (q, q2 as for scan_query, with their
  /// norms): its vectors in the store's units and every key well inside float's range.
  /// When not, a scan's list proves nothing and the caller scores every sample.
  bool in_range(const double* q, const double* q2, double norm, double scaled_norm) const;
  /// A bound on |scan key - exact key| (the exact key from the float coordinates the
  /// Recognizer keeps, in real arithmetic) of any sample under `metric`, for a query of
  /// norm |omega| and scaled norm |omega / Lambda| that is in_range().
  double key_bound(int metric, double norm, double scaled_norm) const;

 private:
  // a query vector in the store's units, as floats
  void to_store_units(const double* v, float* out) const;
  // kernel(begin, end, lists) over all blocks, split over the threads for a large memory
  template <typename Kernel>
  void over_blocks(TopK* lists, int n_lists, const Kernel& kernel) const;

  ScanPrecision precision_;
  int n_ = 0;
  int64_t count_ = 0;
  AlignedBuffer<float> floats_;     // kFloat32: ScanIndex's layout
  AlignedBuffer<uint16_t> halves_;  // kFloat16: HalfScanIndex's layout
  std::vector<double> scales_;      // kFloat16: each dimension's power of two
  double max_scale_ = 1;
  double max_norm_ = 0, max_scaled_norm_ = 0, min_norm_ = 0;  // min over the non-zero samples
  double scale_norm_ = 0, scaled_scale_norm_ = 0;              // |s| and |s / Lambda|
};

}  // namespace mlr::detail
