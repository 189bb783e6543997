// AVX2 projection kernels: a block of 16 features as two 8-lane halves.
#if defined(__x86_64__)

#include <immintrin.h>

#include <algorithm>
#include <cstring>

#include "kernels/project_kernels.h"

#define MLR_AVX2 __attribute__((target("avx2,fma")))

namespace mlr::detail {
namespace {

constexpr int64_t kChunk = 64;

// eight values starting at x + at, zero beyond d
MLR_AVX2 inline __m256 load8(const uint8_t* x, int64_t at, int64_t d) {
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
MLR_AVX2 inline __m256 load8(const float* x, int64_t at, int64_t d) {
  if (d - at >= 8) return _mm256_loadu_ps(x + at);
  float buffer[8] = {};
  std::memcpy(buffer, x + at, sizeof(float) * static_cast<size_t>(std::max<int64_t>(0, d - at)));
  return _mm256_loadu_ps(buffer);
}

MLR_AVX2 inline double reduce(__m256 v) {
  const __m256d s = _mm256_add_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(v)), _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1)));
  const __m128d h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd(s, 1));
  return _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
}

template <int kRows, bool kCentred, typename T>
MLR_AVX2 void project_rows(const T* x, int64_t d, const float* blocked, int64_t b0, int64_t b1, double* sums) {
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

template <typename T>
MLR_AVX2 void project(const T* x, int64_t d, const float* blocked, int rows, bool centred, int64_t b0, int64_t b1,
                        double* sums) {
  if (centred) {
    switch (rows) {
      case 1: return project_rows<1, true>(x, d, blocked, b0, b1, sums);
      case 2: return project_rows<2, true>(x, d, blocked, b0, b1, sums);
      case 3: return project_rows<3, true>(x, d, blocked, b0, b1, sums);
      case 4: return project_rows<4, true>(x, d, blocked, b0, b1, sums);
      case 5: return project_rows<5, true>(x, d, blocked, b0, b1, sums);
      case 6: return project_rows<6, true>(x, d, blocked, b0, b1, sums);
      case 7: return project_rows<7, true>(x, d, blocked, b0, b1, sums);
      default: return project_rows<8, true>(x, d, blocked, b0, b1, sums);
    }
  }
  switch (rows) {
    case 1: return project_rows<1, false>(x, d, blocked, b0, b1, sums);
    case 2: return project_rows<2, false>(x, d, blocked, b0, b1, sums);
    case 3: return project_rows<3, false>(x, d, blocked, b0, b1, sums);
    case 4: return project_rows<4, false>(x, d, blocked, b0, b1, sums);
    case 5: return project_rows<5, false>(x, d, blocked, b0, b1, sums);
    case 6: return project_rows<6, false>(x, d, blocked, b0, b1, sums);
    case 7: return project_rows<7, false>(x, d, blocked, b0, b1, sums);
    default: return project_rows<8, false>(x, d, blocked, b0, b1, sums);
  }
}

MLR_AVX2 void project_u8(const uint8_t* x, int64_t d, const float* blocked, int rows, bool centred, int64_t b0,
                         int64_t b1, double* sums) {
  project(x, d, blocked, rows, centred, b0, b1, sums);
}
MLR_AVX2 void project_f32(const float* x, int64_t d, const float* blocked, int rows, bool centred, int64_t b0,
                          int64_t b1, double* sums) {
  project(x, d, blocked, rows, centred, b0, b1, sums);
}

}  // namespace

const ProjectKernels kProjectAvx2 = {project_u8, project_f32};

}  // namespace mlr::detail

#endif  // __x86_64__
