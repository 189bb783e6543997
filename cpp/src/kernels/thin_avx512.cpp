// AVX-512 thin-product kernels: 8 features by 6 columns of double accumulators in
// registers, rows prefetched a cache line ahead.
#if defined(__x86_64__)

// GCC 12 warns inside its own AVX-512 headers (_mm512_undefined_*, bug 105593)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#include "kernels/thin_kernels.h"

#define MLR_AVX512 __attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,fma")))

namespace mlr::detail {
namespace {

MLR_AVX512 inline __m512d load8(const uint8_t* p) {
  return _mm512_cvtepi32_pd(_mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
}
MLR_AVX512 inline __m512d load8(const float* p) { return _mm512_cvtps_pd(_mm256_loadu_ps(p)); }

template <typename T>
MLR_AVX512 inline void times(const T* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                             const double* w, double* acc, double* sums) {
  constexpr int64_t kPerLine = 64 / sizeof(T);
  for (int64_t p = 0; p < n; p += 8) {
    __m512d a[kThinGroup];
    for (auto& v : a) v = _mm512_setzero_pd();
    __m512d s = _mm512_setzero_pd();
    const __m512d off = _mm512_loadu_pd(offset + p);
    const bool prefetch = p % kPerLine == 0 && p + kPerLine < n;
    for (int64_t j = 0; j < t; ++j) {
      const T* at = x + j * stride + p;
      if (prefetch) _mm_prefetch(reinterpret_cast<const char*>(at + kPerLine), _MM_HINT_T0);
      const __m512d raw = load8(at);
      if (sums != nullptr) s = _mm512_add_pd(s, raw);
      const __m512d v = _mm512_sub_pd(raw, off);
      const double* wj = w + j * kThinGroup;
      for (int c = 0; c < kThinGroup; ++c) a[c] = _mm512_fmadd_pd(v, _mm512_set1_pd(wj[c]), a[c]);
    }
    if (sums != nullptr) _mm512_storeu_pd(sums + p, s);
    for (int c = 0; c < kThinGroup; ++c) {
      double* out = acc + c * n + p;
      _mm512_storeu_pd(out, _mm512_add_pd(_mm512_loadu_pd(out), a[c]));
    }
  }
}

template <typename T>
MLR_AVX512 inline void transpose_times(const T* x, int64_t stride, int64_t t, int64_t n,
                                       const double* offset, const double* q, double* z) {
  for (int64_t j = 0; j < t; ++j) {
    const T* row = x + j * stride;
    if (j + 1 < t) _mm_prefetch(reinterpret_cast<const char*>(row + stride), _MM_HINT_T0);
    __m512d a[kThinGroup];
    for (auto& v : a) v = _mm512_setzero_pd();
    for (int64_t p = 0; p < n; p += 8) {
      const __m512d v = _mm512_sub_pd(load8(row + p), _mm512_loadu_pd(offset + p));
      for (int c = 0; c < kThinGroup; ++c) a[c] = _mm512_fmadd_pd(v, _mm512_loadu_pd(q + c * n + p), a[c]);
    }
    for (int c = 0; c < kThinGroup; ++c) z[j * kThinGroup + c] += _mm512_reduce_add_pd(a[c]);
  }
}

MLR_AVX512 void times_u8(const uint8_t* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                         const double* w, double* acc, double* sums) {
  times(x, stride, t, n, offset, w, acc, sums);
}
MLR_AVX512 void times_f32(const float* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                          const double* w, double* acc, double* sums) {
  times(x, stride, t, n, offset, w, acc, sums);
}
MLR_AVX512 void transpose_times_u8(const uint8_t* x, int64_t stride, int64_t t, int64_t n,
                                   const double* offset, const double* q, double* z) {
  transpose_times(x, stride, t, n, offset, q, z);
}
MLR_AVX512 void transpose_times_f32(const float* x, int64_t stride, int64_t t, int64_t n,
                                    const double* offset, const double* q, double* z) {
  transpose_times(x, stride, t, n, offset, q, z);
}

}  // namespace

const ThinKernels kThinAvx512 = {times_u8, times_f32, transpose_times_u8, transpose_times_f32};

}  // namespace mlr::detail

#endif  // __x86_64__
