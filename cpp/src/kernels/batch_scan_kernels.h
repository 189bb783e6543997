// The scan of several query vectors at once, over coordinates stored in float or in
// half precision: one pass over the stored samples feeds up to kMaxScanVectors dot
// products per sample, so a batch of queries shares the memory traffic that bounds a
// scan of a large memory. One version per instruction-set level (select_kernels() in
// kernels/dispatch.h picks; levels above AVX2 use AVX2's).
#pragma once

#include <cstdint>

#include "kernels/dispatch.h"
#include "kernels/scan_kernels.h"
#include "mlr/cpu.h"

namespace mlr::detail {

/// The most vectors one pass takes.
inline constexpr int kMaxScanVectors = 8;

/// The half-precision store: blocks of kScanBlock samples, each n rows of 16 halves
/// (sample coordinates divided by the row's power-of-two scale), then the
/// kScanNormRows float rows of ScanIndex (of the unscaled coordinates).
struct HalfScanIndex {
  const uint16_t* blocked;
  int n;
  int64_t count;
  /// halves per block: n * 16 coordinates and 3 * 16 floats of norms
  int64_t block_halves() const { return static_cast<int64_t>(n) * kScanBlock + 2 * kScanNormRows * kScanBlock; }
  const uint16_t* coordinates(int64_t b) const { return blocked + b * block_halves(); }
  const float* norms(int64_t b) const {
    return reinterpret_cast<const float*>(coordinates(b) + static_cast<int64_t>(n) * kScanBlock);
  }
};

/// One list the scan fills: metric `metric`'s key (ScanFunction's keys, with the dot
/// product of vector `vector`) of each sample, offered to `list`.
struct ScanTarget {
  int vector;
  int metric;
  TopK* list;
};

/// Offers each sample of blocks [begin, end) to every target. vectors[v] has n values
/// in the store's units (for the half store, each coordinate multiplied by its row's
/// scale); 1 <= n_vectors <= kMaxScanVectors.
using BatchScanF32 = void (*)(const ScanIndex& index, const float* const* vectors, int n_vectors, int64_t begin,
                              int64_t end, const ScanTarget* targets, int n_targets);
using BatchScanF16 = void (*)(const HalfScanIndex& index, const float* const* vectors, int n_vectors, int64_t begin,
                              int64_t end, const ScanTarget* targets, int n_targets);

struct BatchScanKernels {
  Isa isa;
  BatchScanF32 f32;
  BatchScanF16 f16;
};

}  // namespace mlr::detail
