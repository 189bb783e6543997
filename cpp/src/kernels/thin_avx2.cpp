// AVX2 thin-product kernels: 4 features by 6 columns of double accumulators in
// registers (the loops are thin_simd.h's).
#if defined(__x86_64__)

#include <immintrin.h>

#define MLR_TARGET __attribute__((target("avx2,fma")))
#include "kernels/thin_simd.h"

namespace mlr::detail {
namespace {

struct Avx2 {
  using Vec = __m256d;
  static constexpr int kLanes = 4;
  MLR_TARGET static Vec zero() { return _mm256_setzero_pd(); }
  MLR_TARGET static Vec set1(double v) { return _mm256_set1_pd(v); }
  MLR_TARGET static Vec loadu(const double* p) { return _mm256_loadu_pd(p); }
  MLR_TARGET static void storeu(double* p, Vec v) { _mm256_storeu_pd(p, v); }
  MLR_TARGET static Vec load(const uint8_t* p) {
    int32_t quad;
    __builtin_memcpy(&quad, p, 4);
    return _mm256_cvtepi32_pd(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(quad)));
  }
  MLR_TARGET static Vec load(const float* p) { return _mm256_cvtps_pd(_mm_loadu_ps(p)); }
  MLR_TARGET static Vec add(Vec a, Vec b) { return _mm256_add_pd(a, b); }
  MLR_TARGET static Vec sub(Vec a, Vec b) { return _mm256_sub_pd(a, b); }
  MLR_TARGET static Vec fmadd(Vec a, Vec b, Vec c) { return _mm256_fmadd_pd(a, b, c); }
  MLR_TARGET static double reduce(Vec v) {
    const __m128d s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
    return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
  }
};

}  // namespace

const ThinKernels kThinAvx2 = thin_kernels_of<Avx2>(Isa::kAvx2);

}  // namespace mlr::detail

#endif  // __x86_64__
