// AMX Gram kernel (Sapphire Rapids and later): tdpbusd multiplies 16 x 64 uint8 by
// 64 x 16 int8 tiles, 16,384 products an instruction. Packing is the VNNI one.
#if defined(__x86_64__)

// GCC 12 warns inside its own AVX-512 headers (_mm512_undefined_*, bug 105593)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#include <cstdint>

#include "kernels/gram_kernels.h"

#define MLR_AMX __attribute__((target("amx-tile,amx-int8,avx512f")))

namespace mlr::detail {
namespace {

struct alignas(64) TileConfig {
  uint8_t palette;
  uint8_t start_row;
  uint8_t reserved[14];
  uint16_t bytes_per_row[16];
  uint8_t rows[16];
};

MLR_AMX void amx_accumulate(const void* packed, int m_pad, int block_k, const int* rows, int n,
                            int32_t* acc) {
  // tiles 0-3: 16 x 16 int32 results; 4-5: 16 vectors x 64 values; 6-7: 16 quads x 16 vectors
  TileConfig config{};
  config.palette = 1;
  for (int t = 0; t < 8; ++t) {
    config.rows[t] = 16;
    config.bytes_per_row[t] = 64;
  }
  _tile_loadconfig(&config);

  const auto* a = static_cast<const uint8_t*>(packed);
  const auto* b = reinterpret_cast<const int8_t*>(a + static_cast<size_t>(m_pad) * block_k);
  const size_t a_stride = block_k;
  const size_t b_stride = static_cast<size_t>(m_pad) * 4;
  const size_t c_stride = static_cast<size_t>(m_pad) * 4;
  for (int t = 0; t < n; ++t) {
    const int i0 = rows[t] * kGramTile;
    for (int j0 = i0; j0 < m_pad; j0 += kGramTile) {
      int32_t* c = acc + static_cast<size_t>(i0) * m_pad + j0;
      _tile_loadd(0, c, c_stride);
      _tile_loadd(1, c + 16, c_stride);
      _tile_loadd(2, c + 16 * static_cast<size_t>(m_pad), c_stride);
      _tile_loadd(3, c + 16 * static_cast<size_t>(m_pad) + 16, c_stride);
      const uint8_t* a0 = a + static_cast<size_t>(i0) * a_stride;
      const uint8_t* a1 = a0 + 16 * a_stride;
      for (int k = 0; k < block_k; k += 64) {
        const int8_t* b0 = b + (static_cast<size_t>(k / 4) * m_pad + j0) * 4;
        _tile_loadd(4, a0 + k, a_stride);
        _tile_loadd(5, a1 + k, a_stride);
        _tile_loadd(6, b0, b_stride);
        _tile_loadd(7, b0 + 64, b_stride);
        _tile_dpbusd(0, 4, 6);
        _tile_dpbusd(1, 4, 7);
        _tile_dpbusd(2, 5, 6);
        _tile_dpbusd(3, 5, 7);
      }
      _tile_stored(0, c, c_stride);
      _tile_stored(1, c + 16, c_stride);
      _tile_stored(2, c + 16 * static_cast<size_t>(m_pad), c_stride);
      _tile_stored(3, c + 16 * static_cast<size_t>(m_pad) + 16, c_stride);
    }
  }
  _tile_release();
}

}  // namespace

const GramU8Kernel kGramU8Amx = {Isa::kAmx, 1024, 64, 128, vnni_packed_bytes, vnni_pack,
                                 amx_accumulate};

}  // namespace mlr::detail

#endif  // __x86_64__
