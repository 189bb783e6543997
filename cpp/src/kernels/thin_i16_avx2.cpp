// AVX2 exact thin products: uint8 widened to int16 and multiplied with vpmaddwd,
// which adds the products of two samples (times, from pairs packed once a block) or
// two features (transpose_times) into each 32-bit lane; lanes are widened to 64 bits
// once a call.
#if defined(__x86_64__)

#include <immintrin.h>

#include <cstring>

#include "kernels/thin_i16_kernels.h"

#define MLR_AVX2 __attribute__((target("avx2")))

namespace mlr::detail {
namespace {

MLR_AVX2 inline __m128i load16(const uint8_t* p) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)); }

// out[0..7] += the eight 32-bit lanes of v, widened
MLR_AVX2 inline void add_lanes(int64_t* out, __m256i v) {
  const __m256i lo = _mm256_cvtepi32_epi64(_mm256_castsi256_si128(v));
  const __m256i hi = _mm256_cvtepi32_epi64(_mm256_extracti128_si256(v, 1));
  auto* o = reinterpret_cast<__m256i*>(out);
  _mm256_storeu_si256(o, _mm256_add_epi64(_mm256_loadu_si256(o), lo));
  _mm256_storeu_si256(o + 1, _mm256_add_epi64(_mm256_loadu_si256(o + 1), hi));
}

// the sum of the eight 32-bit lanes of v, widened
MLR_AVX2 inline int64_t sum_lanes(__m256i v) {
  const __m256i w = _mm256_add_epi64(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(v)),
                                     _mm256_cvtepi32_epi64(_mm256_extracti128_si256(v, 1)));
  const __m128i s = _mm_add_epi64(_mm256_castsi256_si128(w), _mm256_extracti128_si256(w, 1));
  return _mm_cvtsi128_si64(s) + _mm_extract_epi64(s, 1);
}

// two rows' bytes interleaved (a0 b0 a1 b1 ...) and widened to int16, 16 features a step
MLR_AVX2 void pack_pairs(const uint8_t* x, int64_t stride, int64_t t, int64_t n, int16_t* pairs) {
  const __m128i zero = _mm_setzero_si128();
  for (int64_t j = 0; j < t; j += 2) {
    const uint8_t* r0 = x + j * stride;
    const uint8_t* r1 = r0 + stride;
    const bool two = j + 1 < t;
    auto* out = reinterpret_cast<__m256i*>(pairs + (j / 2) * n * 2);
    for (int64_t p = 0; p < n; p += 16) {
      const __m128i a = load16(r0 + p), b = two ? load16(r1 + p) : zero;
      _mm256_storeu_si256(out++, _mm256_cvtepu8_epi16(_mm_unpacklo_epi8(a, b)));
      _mm256_storeu_si256(out++, _mm256_cvtepu8_epi16(_mm_unpackhi_epi8(a, b)));
    }
  }
}

// 16 features by G columns, a packed pair of samples a step times the pair's two
// weights broadcast
template <int G>
MLR_AVX2 void times_g(const int16_t* pairs, int64_t t, int64_t n, const int16_t* w, int64_t* acc) {
  const int64_t half = (t + 1) / 2;
  for (int64_t p = 0; p < n; p += 16) {
    __m256i lo[G], hi[G];
    for (int c = 0; c < G; ++c) lo[c] = hi[c] = _mm256_setzero_si256();
    const int16_t* at = pairs + p * 2;
    for (int64_t i = 0; i < half; ++i, at += n * 2) {
      const __m256i xl = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(at));
      const __m256i xh = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(at + 16));
      const int16_t* pair = w + i * G * 2;
      for (int c = 0; c < G; ++c) {
        int32_t both;
        std::memcpy(&both, pair + 2 * c, sizeof both);
        const __m256i wc = _mm256_set1_epi32(both);
        lo[c] = _mm256_add_epi32(lo[c], _mm256_madd_epi16(xl, wc));
        hi[c] = _mm256_add_epi32(hi[c], _mm256_madd_epi16(xh, wc));
      }
    }
    for (int c = 0; c < G; ++c) {
      add_lanes(acc + c * n + p, lo[c]);
      add_lanes(acc + c * n + p + 8, hi[c]);
    }
  }
}

// two samples by G columns, 16 features a step; an odd t's last sample alone
template <int G>
MLR_AVX2 void transpose_times_g(const uint8_t* x, int64_t stride, int64_t t, int64_t n, const int16_t* q,
                                int64_t* z) {
  for (int64_t j = 0; j < t; j += 2) {
    const uint8_t* r0 = x + j * stride;
    const bool two = j + 1 < t;
    const uint8_t* r1 = two ? r0 + stride : r0;
    if (j + 2 < t) {
      _mm_prefetch(reinterpret_cast<const char*>(r0 + 2 * stride), _MM_HINT_T0);
      if (j + 3 < t) _mm_prefetch(reinterpret_cast<const char*>(r0 + 3 * stride), _MM_HINT_T0);
    }
    __m256i a0[G], a1[G];
    for (int c = 0; c < G; ++c) a0[c] = a1[c] = _mm256_setzero_si256();
    for (int64_t p = 0; p < n; p += 16) {
      const __m256i x0 = _mm256_cvtepu8_epi16(load16(r0 + p));
      const __m256i x1 = _mm256_cvtepu8_epi16(load16(r1 + p));
      for (int c = 0; c < G; ++c) {
        const __m256i qc = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q + c * n + p));
        a0[c] = _mm256_add_epi32(a0[c], _mm256_madd_epi16(x0, qc));
        a1[c] = _mm256_add_epi32(a1[c], _mm256_madd_epi16(x1, qc));
      }
    }
    for (int c = 0; c < G; ++c) {
      z[j * G + c] += sum_lanes(a0[c]);
      if (two) z[(j + 1) * G + c] += sum_lanes(a1[c]);
    }
  }
}

void times(const int16_t* pairs, int64_t t, int64_t n, int g, const int16_t* w, int64_t* acc) {
  switch (g) {
    case 1: return times_g<1>(pairs, t, n, w, acc);
    case 2: return times_g<2>(pairs, t, n, w, acc);
    case 3: return times_g<3>(pairs, t, n, w, acc);
    default: return times_g<4>(pairs, t, n, w, acc);
  }
}

void transpose_times(const uint8_t* x, int64_t stride, int64_t t, int64_t n, int g, const int16_t* q,
                     int64_t* z) {
  switch (g) {
    case 1: return transpose_times_g<1>(x, stride, t, n, q, z);
    case 2: return transpose_times_g<2>(x, stride, t, n, q, z);
    case 3: return transpose_times_g<3>(x, stride, t, n, q, z);
    default: return transpose_times_g<4>(x, stride, t, n, q, z);
  }
}

static_assert(kThinI16Group == 4, "the switches above cover 1 to kThinI16Group columns");

}  // namespace

const ThinI16Kernels kThinI16Avx2 = {Isa::kAvx2, pack_pairs, times, transpose_times};

}  // namespace mlr::detail

#endif  // __x86_64__
