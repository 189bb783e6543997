// AVX-512 projection kernels: 16 features a vector, one accumulator a row.
#if defined(__x86_64__)

// GCC 12 warns inside its own AVX-512 headers (_mm512_undefined_*, bug 105593)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#include <algorithm>

#define MLR_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,fma")))
#include "kernels/project_simd.h"

namespace mlr::detail {
namespace {

constexpr int64_t kChunk = 64;  // blocks summed in float before a double flush

MLR_TARGET inline __m512 load16(const uint8_t* x, __mmask16 mask) {
  return _mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(_mm_maskz_loadu_epi8(mask, x)));
}
MLR_TARGET inline __m512 load16(const float* x, __mmask16 mask) { return _mm512_maskz_loadu_ps(mask, x); }

// ProjectKernels' contract for exactly kRows rows
struct Avx512 {
  template <int kRows, bool kCentred, typename T>
  MLR_TARGET static void rows(const T* x, int64_t d, const float* blocked, int64_t b0, int64_t b1,
                              double* sums) {
    for (int64_t c0 = b0; c0 < b1; c0 += kChunk) {
      const int64_t c1 = std::min(b1, c0 + kChunk);
      __m512 acc[kRows];
      for (auto& a : acc) a = _mm512_setzero_ps();
      for (int64_t b = c0; b < c1; ++b) {
        const int64_t first = b * kProjectBlock;
        const int64_t left = d - first;
        const __mmask16 mask = left >= kProjectBlock ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1);
        const __m512 v = load16(x + first, mask);
        const float* w = blocked + b * kRows * kProjectBlock;
        for (int r = 0; r < kRows; ++r) {
          const __m512 row = _mm512_loadu_ps(w + r * kProjectBlock);
          if (kCentred && r == 0) {
            const __m512 c = _mm512_sub_ps(v, row);
            acc[0] = _mm512_fmadd_ps(c, c, acc[0]);
          } else {
            acc[r] = _mm512_fmadd_ps(v, row, acc[r]);
          }
        }
      }
      for (int r = 0; r < kRows; ++r) {
        const __m512d lo = _mm512_cvtps_pd(_mm512_castps512_ps256(acc[r]));
        const __m512d hi = _mm512_cvtps_pd(_mm512_extractf32x8_ps(acc[r], 1));
        sums[r] += _mm512_reduce_add_pd(_mm512_add_pd(lo, hi));
      }
    }
  }
};

}  // namespace

const ProjectKernels kProjectAvx512 = project_kernels_of<Avx512>(Isa::kAvx512);

}  // namespace mlr::detail

#endif  // __x86_64__
