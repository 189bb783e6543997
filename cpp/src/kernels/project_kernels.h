// Projection kernels: a query's dot products with up to kProjectRows rows of a
// feature-blocked matrix (16 features a block, rows interleaved within a block), in
// float within chunks of 64 blocks and in double across them. One set per level;
// select_kernels() in kernels/dispatch.h picks.
#pragma once

#include <cstdint>

#include "kernels/dispatch.h"
#include "mlr/cpu.h"

namespace mlr::detail {

inline constexpr int kProjectBlock = 16;
inline constexpr int kProjectRows = 8;

/// Over features [16 * b0, min(16 * b1, d)) of x: sums[r] += sum_p x[p] * w_r[p] for
/// r < rows, except that with `centred` row 0 is the mean and sums[0] += sum_p
/// (x[p] - w_0[p])^2 (no cancellation: the distance from the mean comes out as
/// accurately as float allows). w_r[p] for the block b holding p is at
/// blocked[(b * rows + r) * 16 + p % 16]; rows are zero beyond d, and x is never read
/// beyond d.
struct ProjectKernels {
  Isa isa;
  void (*u8)(const uint8_t* x, int64_t d, const float* blocked, int rows, bool centred, int64_t b0, int64_t b1,
             double* sums);
  void (*f32)(const float* x, int64_t d, const float* blocked, int rows, bool centred, int64_t b0, int64_t b1,
              double* sums);
};

}  // namespace mlr::detail
