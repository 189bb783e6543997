// AVX-512 thin-product kernels: 8 features by 6 columns of double accumulators in
// registers (the loops are thin_simd.h's).
#if defined(__x86_64__)

// GCC 12 warns inside its own AVX-512 headers (_mm512_undefined_*, bug 105593)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#define MLR_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,fma")))
#include "kernels/thin_simd.h"

namespace mlr::detail {
namespace {

struct Avx512 {
  using Vec = __m512d;
  static constexpr int kLanes = 8;
  MLR_TARGET static Vec zero() { return _mm512_setzero_pd(); }
  MLR_TARGET static Vec set1(double v) { return _mm512_set1_pd(v); }
  MLR_TARGET static Vec loadu(const double* p) { return _mm512_loadu_pd(p); }
  MLR_TARGET static void storeu(double* p, Vec v) { _mm512_storeu_pd(p, v); }
  MLR_TARGET static Vec load(const uint8_t* p) {
    return _mm512_cvtepi32_pd(_mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
  }
  MLR_TARGET static Vec load(const float* p) { return _mm512_cvtps_pd(_mm256_loadu_ps(p)); }
  MLR_TARGET static Vec add(Vec a, Vec b) { return _mm512_add_pd(a, b); }
  MLR_TARGET static Vec sub(Vec a, Vec b) { return _mm512_sub_pd(a, b); }
  MLR_TARGET static Vec fmadd(Vec a, Vec b, Vec c) { return _mm512_fmadd_pd(a, b, c); }
  MLR_TARGET static double reduce(Vec v) { return _mm512_reduce_add_pd(v); }
};

}  // namespace

const ThinKernels kThinAvx512 = thin_kernels_of<Avx512>(Isa::kAvx512);

}  // namespace mlr::detail

#endif  // __x86_64__
