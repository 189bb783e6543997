// Portable Gram kernels: the reference the vector kernels are tested against, and
// the fallback on CPUs without AVX2.
#include <algorithm>
#include <cstring>

#include "kernels/gram_kernels.h"

namespace mlr::detail {

void pack_vectors_u8(const GramSource& src, int64_t k0, int k_len, int m, int block_k, int v0,
                     int v1, uint8_t* a, int64_t* sums) {
  const auto* data = static_cast<const uint8_t*>(src.data);
  for (int i = v0; i < v1; ++i) {
    uint8_t* row = a + static_cast<size_t>(i) * block_k;
    if (i >= m) {
      std::memset(row, 0, block_k);
      continue;
    }
    const uint8_t* in = data + i * src.vec_stride + k0 * src.elem_stride;
    if (src.elem_stride == 1) {
      std::memcpy(row, in, k_len);
    } else {
      for (int k = 0; k < k_len; ++k) row[k] = in[k * src.elem_stride];
    }
    std::memset(row + k_len, 0, block_k - k_len);
    int64_t sum = 0;
    for (int k = 0; k < k_len; ++k) sum += row[k];
    sums[i] += sum;
  }
}

namespace {

size_t scalar_packed_bytes(int m_pad, int block_k) {
  return static_cast<size_t>(m_pad) * block_k;
}

void scalar_pack(const GramSource& src, int64_t k0, int k_len, int m, int /*m_pad*/,
                 int block_k, int v0, int v1, void* packed, int64_t* sums) {
  pack_vectors_u8(src, k0, k_len, m, block_k, v0, v1, static_cast<uint8_t*>(packed), sums);
}

void scalar_accumulate_u8(const void* packed, int m_pad, int block_k, const int* rows, int n,
                          int32_t* acc) {
  const auto* a = static_cast<const uint8_t*>(packed);
  for (int r = 0; r < n; ++r) {
    const int i0 = rows[r] * kGramTile;
    for (int i = i0; i < i0 + kGramTile; ++i) {
      const uint8_t* ai = a + static_cast<size_t>(i) * block_k;
      for (int j = i0; j < m_pad; ++j) {
        const uint8_t* aj = a + static_cast<size_t>(j) * block_k;
        int32_t dot = 0;
#pragma omp simd reduction(+ : dot)
        for (int k = 0; k < block_k; ++k) dot += int32_t{ai[k]} * int32_t{aj[k]};
        acc[static_cast<size_t>(i) * m_pad + j] += dot;
      }
    }
  }
}

void scalar_accumulate_f32(const float* packed, int m_pad, int block_k, const int* rows, int n,
                           double* gram) {
  float tile[kGramTile][kGramTile];
  for (int r = 0; r < n; ++r) {
    const int i0 = rows[r] * kGramTile;
    for (int j0 = i0; j0 < m_pad; j0 += kGramTile) {
      std::memset(tile, 0, sizeof tile);
      for (int k = 0; k < block_k; ++k) {
        const float* row = packed + static_cast<size_t>(k) * m_pad;
        for (int i = 0; i < kGramTile; ++i) {
          const float ai = row[i0 + i];
#pragma omp simd
          for (int j = 0; j < kGramTile; ++j) tile[i][j] += ai * row[j0 + j];
        }
      }
      for (int i = 0; i < kGramTile; ++i) {
        double* out = gram + static_cast<size_t>(i0 + i) * m_pad + j0;
        for (int j = 0; j < kGramTile; ++j) out[j] += tile[i][j];
      }
    }
  }
}

}  // namespace

const GramU8Kernel kGramU8Scalar = {Isa::kScalar, 1024, 32, 0, scalar_packed_bytes, scalar_pack,
                                    scalar_accumulate_u8};
const GramF32Kernel kGramF32Scalar = {Isa::kScalar, 256, scalar_accumulate_f32};

}  // namespace mlr::detail
