// AVX2 thin-product kernels: 4 features by 6 columns of double accumulators in
// registers, rows prefetched a cache line ahead.
#if defined(__x86_64__)

#include <immintrin.h>

#include "kernels/thin_kernels.h"

#define MLR_AVX2 __attribute__((target("avx2,fma")))

namespace mlr::detail {
namespace {

MLR_AVX2 inline __m256d load4(const uint8_t* p) {
  int32_t quad;
  __builtin_memcpy(&quad, p, 4);
  return _mm256_cvtepi32_pd(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(quad)));
}
MLR_AVX2 inline __m256d load4(const float* p) { return _mm256_cvtps_pd(_mm_loadu_ps(p)); }

MLR_AVX2 inline double reduce(__m256d v) {
  const __m128d s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}

template <typename T>
MLR_AVX2 inline void times(const T* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                             const double* w, double* acc, double* sums) {
  constexpr int64_t kPerLine = 64 / sizeof(T);
  for (int64_t p = 0; p < n; p += 4) {
    __m256d a[kThinGroup];
    for (auto& v : a) v = _mm256_setzero_pd();
    __m256d s = _mm256_setzero_pd();
    const __m256d off = _mm256_loadu_pd(offset + p);
    const bool prefetch = p % kPerLine == 0 && p + kPerLine < n;
    for (int64_t j = 0; j < t; ++j) {
      const T* at = x + j * stride + p;
      if (prefetch) _mm_prefetch(reinterpret_cast<const char*>(at + kPerLine), _MM_HINT_T0);
      const __m256d raw = load4(at);
      if (sums != nullptr) s = _mm256_add_pd(s, raw);
      const __m256d v = _mm256_sub_pd(raw, off);
      const double* wj = w + j * kThinGroup;
      for (int c = 0; c < kThinGroup; ++c) a[c] = _mm256_fmadd_pd(v, _mm256_set1_pd(wj[c]), a[c]);
    }
    if (sums != nullptr) _mm256_storeu_pd(sums + p, s);
    for (int c = 0; c < kThinGroup; ++c) {
      double* out = acc + c * n + p;
      _mm256_storeu_pd(out, _mm256_add_pd(_mm256_loadu_pd(out), a[c]));
    }
  }
}

template <typename T>
MLR_AVX2 inline void transpose_times(const T* x, int64_t stride, int64_t t, int64_t n,
                                       const double* offset, const double* q, double* z) {
  for (int64_t j = 0; j < t; ++j) {
    const T* row = x + j * stride;
    if (j + 1 < t) _mm_prefetch(reinterpret_cast<const char*>(row + stride), _MM_HINT_T0);
    __m256d a[kThinGroup];
    for (auto& v : a) v = _mm256_setzero_pd();
    for (int64_t p = 0; p < n; p += 4) {
      const __m256d v = _mm256_sub_pd(load4(row + p), _mm256_loadu_pd(offset + p));
      for (int c = 0; c < kThinGroup; ++c) a[c] = _mm256_fmadd_pd(v, _mm256_loadu_pd(q + c * n + p), a[c]);
    }
    for (int c = 0; c < kThinGroup; ++c) z[j * kThinGroup + c] += reduce(a[c]);
  }
}

MLR_AVX2 void times_u8(const uint8_t* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                         const double* w, double* acc, double* sums) {
  times(x, stride, t, n, offset, w, acc, sums);
}
MLR_AVX2 void times_f32(const float* x, int64_t stride, int64_t t, int64_t n, const double* offset,
                          const double* w, double* acc, double* sums) {
  times(x, stride, t, n, offset, w, acc, sums);
}
MLR_AVX2 void transpose_times_u8(const uint8_t* x, int64_t stride, int64_t t, int64_t n,
                                   const double* offset, const double* q, double* z) {
  transpose_times(x, stride, t, n, offset, q, z);
}
MLR_AVX2 void transpose_times_f32(const float* x, int64_t stride, int64_t t, int64_t n,
                                    const double* offset, const double* q, double* z) {
  transpose_times(x, stride, t, n, offset, q, z);
}

}  // namespace

const ThinKernels kThinAvx2 = {times_u8, times_f32, transpose_times_u8, transpose_times_f32};

}  // namespace mlr::detail

#endif  // __x86_64__
