// AVX-512 Gram kernels: uint8 with VNNI (vpdpbusd, 64 products an instruction)
// and float with FMA. Also the VNNI packing that the AMX kernel shares.
#if defined(__x86_64__)

// GCC 12 warns inside its own AVX-512 headers (_mm512_undefined_*, bug 105593)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#include <algorithm>
#include <cstring>

#include "kernels/gram_kernels.h"

#define MLR_AVX512 __attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,avx512vnni,fma")))

namespace mlr::detail {

size_t vnni_packed_bytes(int m_pad, int block_k) {
  return 2 * static_cast<size_t>(m_pad) * block_k;
}

namespace {

// Transposes 16 rows of 16 dwords (in registers) into 16 rows of 16 dwords
// (column c at out + c * out_stride bytes), flipping each byte's top bit (uint8 v
// becomes int8 v - 128).
MLR_AVX512 void transpose_dwords_16x16(const __m512i* r, int8_t* out, size_t out_stride) {
  __m512i t[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_epi32(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_epi32(r[i], r[i + 1]);
  }
  // u[g][c]: rows 4g..4g+3 of column 4L + c in 128-bit lane L
  __m512i u[4][4];
  for (int g = 0; g < 4; ++g) {
    u[g][0] = _mm512_unpacklo_epi64(t[4 * g], t[4 * g + 2]);
    u[g][1] = _mm512_unpackhi_epi64(t[4 * g], t[4 * g + 2]);
    u[g][2] = _mm512_unpacklo_epi64(t[4 * g + 1], t[4 * g + 3]);
    u[g][3] = _mm512_unpackhi_epi64(t[4 * g + 1], t[4 * g + 3]);
  }
  const __m512i flip = _mm512_set1_epi8(static_cast<char>(0x80));
  for (int c = 0; c < 4; ++c) {
    const __m512i v0 = _mm512_shuffle_i32x4(u[0][c], u[1][c], 0x44);
    const __m512i v1 = _mm512_shuffle_i32x4(u[0][c], u[1][c], 0xEE);
    const __m512i v2 = _mm512_shuffle_i32x4(u[2][c], u[3][c], 0x44);
    const __m512i v3 = _mm512_shuffle_i32x4(u[2][c], u[3][c], 0xEE);
    const __m512i o[4] = {_mm512_shuffle_i32x4(v0, v2, 0x88), _mm512_shuffle_i32x4(v0, v2, 0xDD),
                          _mm512_shuffle_i32x4(v1, v3, 0x88), _mm512_shuffle_i32x4(v1, v3, 0xDD)};
    for (int lane = 0; lane < 4; ++lane) {
      _mm512_storeu_si512(out + (4 * lane + c) * out_stride, _mm512_xor_si512(o[lane], flip));
    }
  }
}

}  // namespace

MLR_AVX512 void vnni_pack(const GramSource& src, int64_t k0, int k_len, int m, int m_pad,
                          int block_k, int v0, int v1, void* packed, int64_t* sums) {
  auto* a = static_cast<uint8_t*>(packed);
  auto* b = reinterpret_cast<int8_t*>(a + static_cast<size_t>(m_pad) * block_k);
  if (src.elem_stride != 1) {
    // vectors are strided (features side): gather them first, then transpose from a
    pack_vectors_u8(src, k0, k_len, m, block_k, v0, v1, a, sums);
    for (int j = v0; j < v1; j += 16) {
      for (int q = 0; q < block_k / 4; q += 16) {
        __m512i r[16];
        for (int i = 0; i < 16; ++i) r[i] = _mm512_loadu_si512(a + static_cast<size_t>(j + i) * block_k + 4 * q);
        transpose_dwords_16x16(r, b + (static_cast<size_t>(q) * m_pad + j) * 4, 4 * m_pad);
      }
    }
    return;
  }
  // one read of the source: copy into a, sum, and transpose into b, 16 x 64 bytes at a time
  const auto* data = static_cast<const uint8_t*>(src.data);
  for (int j = v0; j < v1; j += 16) {
    __m512i sum[16];
    for (auto& s : sum) s = _mm512_setzero_si512();
    for (int q = 0; q < block_k / 4; q += 16) {
      const int k = 4 * q;
      const int valid = std::clamp(k_len - k, 0, 64);
      const __mmask64 mask = valid == 64 ? ~__mmask64{0} : ((__mmask64{1} << valid) - 1);
      __m512i r[16];
      for (int i = 0; i < 16; ++i) {
        const int v = j + i;
        if (v < m && valid > 0) {
          const uint8_t* at = data + v * src.vec_stride + k0 + k;
          r[i] = _mm512_maskz_loadu_epi8(mask, at);
          if (k + 64 < k_len) _mm_prefetch(reinterpret_cast<const char*>(at + 256), _MM_HINT_T0);
        } else {
          r[i] = _mm512_setzero_si512();
        }
        _mm512_storeu_si512(a + static_cast<size_t>(v) * block_k + k, r[i]);
        sum[i] = _mm512_add_epi64(sum[i], _mm512_sad_epu8(r[i], _mm512_setzero_si512()));
      }
      transpose_dwords_16x16(r, b + (static_cast<size_t>(q) * m_pad + j) * 4, 4 * m_pad);
    }
    for (int i = 0; i < 16 && j + i < m; ++i) sums[j + i] += _mm512_reduce_add_epi64(sum[i]);
  }
}

namespace {

// acc rows i0..i0+7, columns j0..j0+31, over the whole block
MLR_AVX512 inline void vnni_micro_8x32(const uint8_t* a, const int8_t* b, int m_pad, int block_k,
                                       int i0, int j0, int32_t* acc) {
  __m512i c[8][2];
  for (int r = 0; r < 8; ++r) {
    int32_t* row = acc + static_cast<size_t>(i0 + r) * m_pad + j0;
    c[r][0] = _mm512_loadu_si512(row);
    c[r][1] = _mm512_loadu_si512(row + 16);
  }
  const uint8_t* arow = a + static_cast<size_t>(i0) * block_k;
  for (int q = 0; q < block_k / 4; ++q) {
    const int8_t* bq = b + (static_cast<size_t>(q) * m_pad + j0) * 4;
    const __m512i b0 = _mm512_loadu_si512(bq);
    const __m512i b1 = _mm512_loadu_si512(bq + 64);
    for (int r = 0; r < 8; ++r) {
      int32_t quad;
      std::memcpy(&quad, arow + static_cast<size_t>(r) * block_k + 4 * q, 4);
      const __m512i av = _mm512_set1_epi32(quad);
      c[r][0] = _mm512_dpbusd_epi32(c[r][0], av, b0);
      c[r][1] = _mm512_dpbusd_epi32(c[r][1], av, b1);
    }
  }
  for (int r = 0; r < 8; ++r) {
    int32_t* row = acc + static_cast<size_t>(i0 + r) * m_pad + j0;
    _mm512_storeu_si512(row, c[r][0]);
    _mm512_storeu_si512(row + 16, c[r][1]);
  }
}

MLR_AVX512 void vnni_accumulate(const void* packed, int m_pad, int block_k, const int* rows,
                                int n, int32_t* acc) {
  const auto* a = static_cast<const uint8_t*>(packed);
  const auto* b = reinterpret_cast<const int8_t*>(a + static_cast<size_t>(m_pad) * block_k);
  for (int t = 0; t < n; ++t) {
    const int i0 = rows[t] * kGramTile;
    for (int j0 = i0; j0 < m_pad; j0 += kGramTile) {
      for (int i = i0; i < i0 + kGramTile; i += 8) {
        vnni_micro_8x32(a, b, m_pad, block_k, i, j0, acc);
      }
    }
  }
}

// gram rows i0..i0+7, columns j0..j0+31 += the block's float products
MLR_AVX512 inline void f32_micro_8x32(const float* p, int m_pad, int block_k, int i0, int j0,
                                      double* gram) {
  __m512 c[8][2];
  for (int r = 0; r < 8; ++r) c[r][0] = c[r][1] = _mm512_setzero_ps();
  for (int k = 0; k < block_k; ++k) {
    const float* row = p + static_cast<size_t>(k) * m_pad;
    const __m512 b0 = _mm512_loadu_ps(row + j0);
    const __m512 b1 = _mm512_loadu_ps(row + j0 + 16);
    for (int r = 0; r < 8; ++r) {
      const __m512 av = _mm512_set1_ps(row[i0 + r]);
      c[r][0] = _mm512_fmadd_ps(av, b0, c[r][0]);
      c[r][1] = _mm512_fmadd_ps(av, b1, c[r][1]);
    }
  }
  for (int r = 0; r < 8; ++r) {
    double* out = gram + static_cast<size_t>(i0 + r) * m_pad + j0;
    for (int h = 0; h < 2; ++h) {
      const __m512d lo = _mm512_cvtps_pd(_mm512_castps512_ps256(c[r][h]));
      const __m512d hi = _mm512_cvtps_pd(_mm512_extractf32x8_ps(c[r][h], 1));
      _mm512_storeu_pd(out + 16 * h, _mm512_add_pd(_mm512_loadu_pd(out + 16 * h), lo));
      _mm512_storeu_pd(out + 16 * h + 8, _mm512_add_pd(_mm512_loadu_pd(out + 16 * h + 8), hi));
    }
  }
}

MLR_AVX512 void f32_accumulate(const float* packed, int m_pad, int block_k, const int* rows, int n,
                               double* gram) {
  for (int t = 0; t < n; ++t) {
    const int i0 = rows[t] * kGramTile;
    for (int j0 = i0; j0 < m_pad; j0 += kGramTile) {
      for (int i = i0; i < i0 + kGramTile; i += 8) f32_micro_8x32(packed, m_pad, block_k, i, j0, gram);
    }
  }
}

}  // namespace

const GramU8Kernel kGramU8Avx512 = {Isa::kAvx512, 1024, 64, 128, vnni_packed_bytes, vnni_pack,
                                    vnni_accumulate};
const GramF32Kernel kGramF32Avx512 = {Isa::kAvx512, 256, f32_accumulate};

}  // namespace mlr::detail

#endif  // __x86_64__
