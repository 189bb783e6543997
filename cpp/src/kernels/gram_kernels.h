// Gram-matrix kernels, one set per instruction-set level (select_kernels() in
// kernels/dispatch.h picks). The driver (gram.cpp) cuts the data into blocks of
// block_k values, packs each block once into the layout its kernel wants, and lets
// threads accumulate disjoint 32 x 32 tiles.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/dispatch.h"
#include "mlr/cpu.h"

namespace mlr::detail {

/// Edge of a Gram tile; the vector count m is padded to a multiple of it.
inline constexpr int kGramTile = 32;

/// Where the vectors of a Gram matrix live: element k of vector i is at
/// data[i * vec_stride + k * elem_stride]. Samples-side Grams have elem_stride 1;
/// features-side ones (vectors are pixels) have vec_stride 1.
struct GramSource {
  const void* data;
  int64_t vec_stride;
  int64_t elem_stride;
};

/// uint8 kernels: exact integer dot products accumulated in int32 tiles.
struct GramU8Kernel {
  Isa isa;
  int block_k;       ///< values per block, a multiple of 64
  int flush_blocks;  ///< blocks an int32 accumulator takes before it could overflow
  int offset;        ///< acc_ij accumulates dot(v_i, v_j) - offset * sum(v_i)
  /// Bytes of one packed block of m_pad vectors.
  size_t (*packed_bytes)(int m_pad, int block_k);
  /// Packs values [k0, k0 + k_len) of vectors [v0, v1) (v0, v1 multiples of 16) into
  /// the block; vectors >= m and values >= k_len are zero. Adds each vector's sum of
  /// values to sums[i].
  void (*pack)(const GramSource& src, int64_t k0, int k_len, int m, int m_pad, int block_k,
               int v0, int v1, void* packed, int64_t* sums);
  /// For each super-row I in rows[0..n), adds the block's products to tiles (I, J),
  /// J >= I, of acc (m_pad x m_pad, row-major).
  void (*accumulate)(const void* packed, int m_pad, int block_k, const int* rows, int n,
                     int32_t* acc);
};

/// float kernels: products of a centred block in float, added to a double Gram.
struct GramF32Kernel {
  Isa isa;
  int block_k;  ///< values per block
  /// packed is block_k x m_pad floats (value k of vector i at packed[k * m_pad + i]).
  /// For each super-row I in rows[0..n), adds the block's products to tiles (I, J),
  /// J >= I, of gram (m_pad x m_pad, row-major).
  void (*accumulate)(const float* packed, int m_pad, int block_k, const int* rows, int n,
                     double* gram);
};

/// The VNNI packing shared by the AVX-512 and AMX kernels: a is m_pad x block_k
/// uint8 (vector-major), b is block_k/4 x m_pad x 4 int8 holding value - 128.
size_t vnni_packed_bytes(int m_pad, int block_k);
void vnni_pack(const GramSource& src, int64_t k0, int k_len, int m, int m_pad, int block_k,
               int v0, int v1, void* packed, int64_t* sums);

}  // namespace mlr::detail

namespace mlr::detail {

/// Copies values [k0, k0 + k_len) of vectors [v0, v1) into a (vector-major,
/// block_k per vector, zero padded) and adds each vector's sum to sums[i].
void pack_vectors_u8(const GramSource& src, int64_t k0, int k_len, int m, int block_k, int v0,
                     int v1, uint8_t* a, int64_t* sums);

}  // namespace mlr::detail
