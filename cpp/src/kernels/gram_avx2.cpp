// AVX2 Gram kernels for CPUs without AVX-512: uint8 widened to int16 and multiplied
// with vpmaddwd (exact, no saturation), float with FMA.
#if defined(__x86_64__)

#include <immintrin.h>

#include <cstring>

#include "kernels/gram_kernels.h"

#define MLR_AVX2 __attribute__((target("avx2,fma")))

namespace mlr::detail {
namespace {

// packed block: a (m_pad x block_k uint8, staging), a16 (m_pad x block_k int16),
// b16 (block_k/2 x m_pad x 2 int16: the pairs vpmaddwd sums)
size_t avx2_packed_bytes(int m_pad, int block_k) {
  return 5 * static_cast<size_t>(m_pad) * block_k;
}

MLR_AVX2 void avx2_pack(const GramSource& src, int64_t k0, int k_len, int m, int m_pad,
                        int block_k, int v0, int v1, void* packed, int64_t* sums) {
  auto* a = static_cast<uint8_t*>(packed);
  auto* a16 = reinterpret_cast<int16_t*>(a + static_cast<size_t>(m_pad) * block_k);
  int16_t* b16 = a16 + static_cast<size_t>(m_pad) * block_k;
  pack_vectors_u8(src, k0, k_len, m, block_k, v0, v1, a, sums);
  for (int i = v0; i < v1; ++i) {
    const uint8_t* in = a + static_cast<size_t>(i) * block_k;
    int16_t* out = a16 + static_cast<size_t>(i) * block_k;
    for (int k = 0; k < block_k; ++k) out[k] = in[k];
  }
  for (int p = 0; p < block_k / 2; ++p) {
    int16_t* out = b16 + (static_cast<size_t>(p) * m_pad) * 2;
    for (int i = v0; i < v1; ++i) {
      const uint8_t* in = a + static_cast<size_t>(i) * block_k + 2 * p;
      out[2 * i] = in[0];
      out[2 * i + 1] = in[1];
    }
  }
}

// acc rows i0..i0+3, columns j0..j0+15
MLR_AVX2 inline void avx2_micro_4x16(const int16_t* a16, const int16_t* b16, int m_pad,
                                     int block_k, int i0, int j0, int32_t* acc) {
  __m256i c[4][2];
  for (int r = 0; r < 4; ++r) {
    const int32_t* row = acc + static_cast<size_t>(i0 + r) * m_pad + j0;
    c[r][0] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row));
    c[r][1] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + 8));
  }
  for (int p = 0; p < block_k / 2; ++p) {
    const int16_t* bp = b16 + (static_cast<size_t>(p) * m_pad + j0) * 2;
    const __m256i b0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bp));
    const __m256i b1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bp + 16));
    for (int r = 0; r < 4; ++r) {
      int32_t pair;
      std::memcpy(&pair, a16 + static_cast<size_t>(i0 + r) * block_k + 2 * p, 4);
      const __m256i av = _mm256_set1_epi32(pair);
      c[r][0] = _mm256_add_epi32(c[r][0], _mm256_madd_epi16(av, b0));
      c[r][1] = _mm256_add_epi32(c[r][1], _mm256_madd_epi16(av, b1));
    }
  }
  for (int r = 0; r < 4; ++r) {
    int32_t* row = acc + static_cast<size_t>(i0 + r) * m_pad + j0;
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(row), c[r][0]);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(row + 8), c[r][1]);
  }
}

MLR_AVX2 void avx2_accumulate_u8(const void* packed, int m_pad, int block_k, const int* rows,
                                 int n, int32_t* acc) {
  const auto* a16 = reinterpret_cast<const int16_t*>(static_cast<const uint8_t*>(packed) +
                                                     static_cast<size_t>(m_pad) * block_k);
  const int16_t* b16 = a16 + static_cast<size_t>(m_pad) * block_k;
  for (int t = 0; t < n; ++t) {
    const int i0 = rows[t] * kGramTile;
    for (int j0 = i0; j0 < m_pad; j0 += 16) {
      for (int i = i0; i < i0 + kGramTile; i += 4) avx2_micro_4x16(a16, b16, m_pad, block_k, i, j0, acc);
    }
  }
}

// gram rows i0..i0+3, columns j0..j0+15 += the block's float products
MLR_AVX2 inline void avx2_micro_f32_4x16(const float* p, int m_pad, int block_k, int i0, int j0,
                                         double* gram) {
  __m256 c[4][2];
  for (int r = 0; r < 4; ++r) c[r][0] = c[r][1] = _mm256_setzero_ps();
  for (int k = 0; k < block_k; ++k) {
    const float* row = p + static_cast<size_t>(k) * m_pad;
    const __m256 b0 = _mm256_loadu_ps(row + j0);
    const __m256 b1 = _mm256_loadu_ps(row + j0 + 8);
    for (int r = 0; r < 4; ++r) {
      const __m256 av = _mm256_broadcast_ss(row + i0 + r);
      c[r][0] = _mm256_fmadd_ps(av, b0, c[r][0]);
      c[r][1] = _mm256_fmadd_ps(av, b1, c[r][1]);
    }
  }
  for (int r = 0; r < 4; ++r) {
    double* out = gram + static_cast<size_t>(i0 + r) * m_pad + j0;
    for (int h = 0; h < 2; ++h) {
      const __m256d lo = _mm256_cvtps_pd(_mm256_castps256_ps128(c[r][h]));
      const __m256d hi = _mm256_cvtps_pd(_mm256_extractf128_ps(c[r][h], 1));
      _mm256_storeu_pd(out + 8 * h, _mm256_add_pd(_mm256_loadu_pd(out + 8 * h), lo));
      _mm256_storeu_pd(out + 8 * h + 4, _mm256_add_pd(_mm256_loadu_pd(out + 8 * h + 4), hi));
    }
  }
}

MLR_AVX2 void avx2_accumulate_f32(const float* packed, int m_pad, int block_k, const int* rows,
                                  int n, double* gram) {
  for (int t = 0; t < n; ++t) {
    const int i0 = rows[t] * kGramTile;
    for (int j0 = i0; j0 < m_pad; j0 += 16) {
      for (int i = i0; i < i0 + kGramTile; i += 4) avx2_micro_f32_4x16(packed, m_pad, block_k, i, j0, gram);
    }
  }
}

}  // namespace

const GramU8Kernel kGramU8Avx2 = {Isa::kAvx2, 1024, 32, 0, avx2_packed_bytes, avx2_pack,
                                  avx2_accumulate_u8};
const GramF32Kernel kGramF32Avx2 = {Isa::kAvx2, 256, avx2_accumulate_f32};

}  // namespace mlr::detail

#endif  // __x86_64__
