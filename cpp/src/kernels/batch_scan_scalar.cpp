// Portable batch scan (the reference for the vector version).
#include <algorithm>

#include "half.h"
#include "kernels/batch_scan_kernels.h"

namespace mlr::detail {
namespace {

inline float stored(const float* row, int lane) { return row[lane]; }
inline float stored(const uint16_t* row, int lane) { return half_to_float(row[lane]); }

template <typename Index>
void batch_scan(const Index& index, const float* const* vectors, int n_vectors, int64_t begin, int64_t end,
                const ScanTarget* targets, int n_targets) {
  const int n = index.n;
  for (int64_t b = begin; b < end; ++b) {
    const auto* coordinates = index.coordinates(b);
    const float* norms = index.norms(b);
    float dots[kMaxScanVectors][kScanBlock] = {};
    for (int j = 0; j < n; ++j) {
      for (int v = 0; v < n_vectors; ++v) {
        for (int lane = 0; lane < kScanBlock; ++lane) {
          dots[v][lane] += vectors[v][j] * stored(coordinates + j * kScanBlock, lane);
        }
      }
    }
    const int lanes = static_cast<int>(std::min<int64_t>(kScanBlock, index.count - b * kScanBlock));
    for (int lane = 0; lane < lanes; ++lane) {
      for (int t = 0; t < n_targets; ++t) {
        const float a = dots[targets[t].vector][lane];
        float key = 0;
        switch (targets[t].metric) {
          case 0: key = norms[lane] - 2 * a; break;
          case 1: key = norms[kScanBlock + lane] - 2 * a; break;
          case 2: key = -(a * norms[2 * kScanBlock + lane]); break;
          default: key = -a; break;
        }
        targets[t].list->offer(key, b * kScanBlock + lane);
      }
    }
  }
}

void batch_scan_f32(const ScanIndex& index, const float* const* vectors, int n_vectors, int64_t begin, int64_t end,
                    const ScanTarget* targets, int n_targets) {
  batch_scan(index, vectors, n_vectors, begin, end, targets, n_targets);
}

void batch_scan_f16(const HalfScanIndex& index, const float* const* vectors, int n_vectors, int64_t begin,
                    int64_t end, const ScanTarget* targets, int n_targets) {
  batch_scan(index, vectors, n_vectors, begin, end, targets, n_targets);
}

}  // namespace

const BatchScanKernels kBatchScanScalar = {Isa::kScalar, batch_scan_f32, batch_scan_f16};

}  // namespace mlr::detail
