// Products of the centred data with thin matrices (at most kThinGroup columns at a
// time), one set per instruction-set level (select_kernels() in kernels/dispatch.h
// picks); block_products.cpp drives them over blocks of features.
#pragma once

#include <cstdint>

#include "kernels/dispatch.h"
#include "mlr/cpu.h"

namespace mlr::detail {

/// Columns handled per call.
inline constexpr int kThinGroup = 6;

/// Over features p < n (a multiple of 8) of a block whose sample j starts at
/// x + j * stride:
///   times:           acc[c * n + p] += sum_j (x_j[p] - offset[p]) * w[j * kThinGroup + c]
///                    and, if sums is not null, sums[p] = sum_j x_j[p]
///   transpose_times: z[j * kThinGroup + c] += sum_p (x_j[p] - offset[p]) * q[c * n + p]
struct ThinKernels {
  Isa isa;
  void (*times_u8)(const uint8_t* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                   const double* w, double* acc, double* sums);
  void (*times_f32)(const float* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                    const double* w, double* acc, double* sums);
  void (*transpose_times_u8)(const uint8_t* x, int64_t stride, int64_t t, int64_t n,
                             const double* offset, const double* q, double* z);
  void (*transpose_times_f32)(const float* x, int64_t stride, int64_t t, int64_t n,
                              const double* offset, const double* q, double* z);
};

}  // namespace mlr::detail
