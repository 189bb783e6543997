// Portable thin-product kernels: the reference for the vector ones.
#include "kernels/thin_kernels.h"

namespace mlr::detail {
namespace {

template <typename T>
void times(const T* x, int64_t stride, int64_t t, int64_t n, const double* offset, const double* w,
           double* acc, double* sums) {
  if (sums != nullptr) {
    for (int64_t p = 0; p < n; ++p) sums[p] = 0;
  }
  for (int64_t j = 0; j < t; ++j) {
    const T* row = x + j * stride;
    const double* wj = w + j * kThinGroup;
    for (int64_t p = 0; p < n; ++p) {
      if (sums != nullptr) sums[p] += row[p];
      const double v = row[p] - offset[p];
      for (int c = 0; c < kThinGroup; ++c) acc[c * n + p] += v * wj[c];
    }
  }
}

template <typename T>
void transpose_times(const T* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                     const double* q, double* z) {
  for (int64_t j = 0; j < t; ++j) {
    const T* row = x + j * stride;
    double s[kThinGroup] = {};
    for (int64_t p = 0; p < n; ++p) {
      const double v = row[p] - offset[p];
      for (int c = 0; c < kThinGroup; ++c) s[c] += v * q[c * n + p];
    }
    for (int c = 0; c < kThinGroup; ++c) z[j * kThinGroup + c] += s[c];
  }
}

}  // namespace

const ThinKernels kThinScalar = {Isa::kScalar, times<uint8_t>, times<float>, transpose_times<uint8_t>,
                                 transpose_times<float>};

}  // namespace mlr::detail
