// AVX2 projection kernels: a block of 16 features as two 8-lane halves.
#if defined(__x86_64__)

#include <immintrin.h>

#include <algorithm>
#include <cstring>

#define MLR_TARGET __attribute__((target("avx2,fma")))
#include "kernels/project_simd.h"

namespace mlr::detail {
namespace {

constexpr int64_t kChunk = 64;

// eight values starting at x + at, zero beyond d
MLR_TARGET inline __m256 load8(const uint8_t* x, int64_t at, int64_t d) {
  uint8_t buffer[8] = {};
  const uint8_t* p = x + at;
  if (d - at < 8) {
    std::memcpy(buffer, p, static_cast<size_t>(std::max<int64_t>(0, d - at)));
    p = buffer;
  }
  int64_t eight;
  std::memcpy(&eight, p, 8);
  return _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(eight)));
}
MLR_TARGET inline __m256 load8(const float* x, int64_t at, int64_t d) {
  if (d - at >= 8) return _mm256_loadu_ps(x + at);
  float buffer[8] = {};
  std::memcpy(buffer, x + at, sizeof(float) * static_cast<size_t>(std::max<int64_t>(0, d - at)));
  return _mm256_loadu_ps(buffer);
}

MLR_TARGET inline double reduce(__m256 v) {
  const __m256d s = _mm256_add_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(v)), _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1)));
  const __m128d h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd(s, 1));
  return _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
}

// ProjectKernels' contract for exactly kRows rows
struct Avx2 {
  template <int kRows, bool kCentred, typename T>
  MLR_TARGET static void rows(const T* x, int64_t d, const float* blocked, int64_t b0, int64_t b1,
                              double* sums) {
    for (int64_t c0 = b0; c0 < b1; c0 += kChunk) {
      const int64_t c1 = std::min(b1, c0 + kChunk);
      __m256 acc[kRows];
      for (auto& a : acc) a = _mm256_setzero_ps();
      for (int64_t b = c0; b < c1; ++b) {
        const float* w = blocked + b * kRows * kProjectBlock;
        for (int half = 0; half < 2; ++half) {
          const __m256 v = load8(x, b * kProjectBlock + 8 * half, d);
          for (int r = 0; r < kRows; ++r) {
            const __m256 row = _mm256_loadu_ps(w + r * kProjectBlock + 8 * half);
            if (kCentred && r == 0) {
              const __m256 c = _mm256_sub_ps(v, row);
              acc[0] = _mm256_fmadd_ps(c, c, acc[0]);
            } else {
              acc[r] = _mm256_fmadd_ps(v, row, acc[r]);
            }
          }
        }
      }
      for (int r = 0; r < kRows; ++r) sums[r] += reduce(acc[r]);
    }
  }
};

}  // namespace

const ProjectKernels kProjectAvx2 = project_kernels_of<Avx2>(Isa::kAvx2);

}  // namespace mlr::detail

#endif  // __x86_64__
