// What the vector thin-product kernels (thin_<level>.cpp) share, written once: the
// loops, over a vector type V of V::kLanes doubles that a level's .cpp supplies with
//   Vec, zero(), set1(d), loadu(const double*), storeu(double*, Vec), load(const uint8_t*),
//   load(const float*) (kLanes values widened to double), add, sub, fmadd(a, b, c), reduce(Vec)
// after it defines MLR_TARGET (its target attribute). It includes this header once and
// takes its kernels from thin_kernels_of<V>(level).
#pragma once

#include <immintrin.h>

#include <cstdint>

#include "kernels/thin_kernels.h"

#ifndef MLR_TARGET
#error "define MLR_TARGET, the level's target attribute, before including kernels/thin_simd.h"
#endif

namespace mlr::detail {
namespace {  // each level's copy is its own: MLR_TARGET differs between them

// kLanes features by kThinGroup columns of double accumulators in registers, rows
// prefetched a cache line ahead
template <typename V, typename T>
MLR_TARGET void thin_times(const T* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                           const double* w, double* acc, double* sums) {
  using Vec = typename V::Vec;
  constexpr int64_t kPerLine = 64 / sizeof(T);
  for (int64_t p = 0; p < n; p += V::kLanes) {
    Vec a[kThinGroup];
    for (auto& v : a) v = V::zero();
    Vec s = V::zero();
    const Vec off = V::loadu(offset + p);
    const bool prefetch = p % kPerLine == 0 && p + kPerLine < n;
    for (int64_t j = 0; j < t; ++j) {
      const T* at = x + j * stride + p;
      if (prefetch) _mm_prefetch(reinterpret_cast<const char*>(at + kPerLine), _MM_HINT_T0);
      const Vec raw = V::load(at);
      if (sums != nullptr) s = V::add(s, raw);
      const Vec v = V::sub(raw, off);
      const double* wj = w + j * kThinGroup;
      for (int c = 0; c < kThinGroup; ++c) a[c] = V::fmadd(v, V::set1(wj[c]), a[c]);
    }
    if (sums != nullptr) V::storeu(sums + p, s);
    for (int c = 0; c < kThinGroup; ++c) {
      double* out = acc + c * n + p;
      V::storeu(out, V::add(V::loadu(out), a[c]));
    }
  }
}

// one sample at a time, kThinGroup accumulators of kLanes features, the next sample prefetched
template <typename V, typename T>
MLR_TARGET void thin_transpose_times(const T* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                                     const double* q, double* z) {
  using Vec = typename V::Vec;
  for (int64_t j = 0; j < t; ++j) {
    const T* row = x + j * stride;
    if (j + 1 < t) _mm_prefetch(reinterpret_cast<const char*>(row + stride), _MM_HINT_T0);
    Vec a[kThinGroup];
    for (auto& v : a) v = V::zero();
    for (int64_t p = 0; p < n; p += V::kLanes) {
      const Vec v = V::sub(V::load(row + p), V::loadu(offset + p));
      for (int c = 0; c < kThinGroup; ++c) a[c] = V::fmadd(v, V::loadu(q + c * n + p), a[c]);
    }
    for (int c = 0; c < kThinGroup; ++c) z[j * kThinGroup + c] += V::reduce(a[c]);
  }
}

template <typename V>
constexpr ThinKernels thin_kernels_of(Isa isa) {
  static_assert(8 % V::kLanes == 0, "the kernels' n is a multiple of 8");
  return {isa, thin_times<V, uint8_t>, thin_times<V, float>, thin_transpose_times<V, uint8_t>,
          thin_transpose_times<V, float>};
}

}  // namespace
}  // namespace mlr::detail
