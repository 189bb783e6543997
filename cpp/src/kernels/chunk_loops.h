// The loops of ChunkKernels, written once and compiled at each level: a level's .cpp
// defines MLR_TARGET (its target attribute; empty for scalar), includes this header
// once and takes its kernels from chunk_kernels_of(level). The compiler vectorises
// the loops for that level's instructions.
#pragma once

#include <cstdint>

#include "kernels/chunk_kernels.h"

#ifndef MLR_TARGET
#error "define MLR_TARGET, the level's target attribute, before including kernels/chunk_loops.h"
#endif

namespace mlr::detail {
namespace {  // each level's copy is its own: MLR_TARGET differs between them

template <typename T>
MLR_TARGET void chunk_centre(const T* x, const float* mean, int64_t n, double* out) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) out[i] = static_cast<double>(x[i]) - mean[i];
}

MLR_TARGET double chunk_dot_mixed(const double* a, const float* b, int64_t n) {
  double s = 0;
#pragma omp simd reduction(+ : s)
  for (int64_t i = 0; i < n; ++i) s += a[i] * b[i];
  return s;
}

MLR_TARGET void chunk_axpy_mixed(double a, const float* x, double* y, int64_t n) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) y[i] += a * x[i];
}

MLR_TARGET double chunk_dot(const double* a, const double* b, int64_t n) {
  double s = 0;
#pragma omp simd reduction(+ : s)
  for (int64_t i = 0; i < n; ++i) s += a[i] * b[i];
  return s;
}

constexpr ChunkKernels chunk_kernels_of(Isa isa) {
  return {isa, chunk_centre<uint8_t>, chunk_centre<float>, chunk_dot_mixed, chunk_axpy_mixed, chunk_dot};
}

}  // namespace
}  // namespace mlr::detail
