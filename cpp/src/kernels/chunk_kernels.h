// The double-precision loops over a chunk of features behind project_one() and
// residual_squared() (block_products.cpp): centring, and dot products and axpy with
// float components. One set per level (select_kernels() in kernels/dispatch.h picks),
// all compiled from chunk_loops.h.
#pragma once

#include <cstdint>

#include "kernels/dispatch.h"
#include "mlr/cpu.h"

namespace mlr::detail {

struct ChunkKernels {
  Isa isa;
  /// out[i] = x[i] - mean[i] in double, for i < n.
  void (*centre_u8)(const uint8_t* x, const float* mean, int64_t n, double* out);
  void (*centre_f32)(const float* x, const float* mean, int64_t n, double* out);
  /// sum_i a[i] * b[i], for i < n.
  double (*dot_mixed)(const double* a, const float* b, int64_t n);
  /// y[i] += a * x[i], for i < n.
  void (*axpy_mixed)(double a, const float* x, double* y, int64_t n);
  /// sum_i a[i] * b[i], for i < n.
  double (*dot)(const double* a, const double* b, int64_t n);
};

}  // namespace mlr::detail
