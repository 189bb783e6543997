// Exact products of uint8 samples with thin int16 matrices (at most kThinI16Group
// columns a call), one set per instruction-set level (select_kernels() in
// kernels/dispatch.h picks); quantized_products.cpp drives them over blocks. Every
// level returns the same integers: the products are exact, whatever the order.
#pragma once

#include <cstdint>

#include "kernels/dispatch.h"
#include "mlr/cpu.h"

namespace mlr::detail {

/// Columns handled per call, at most: with AVX2's 16 registers, 2 x 4 accumulators,
/// 2 samples' (or features') vectors and 4 weights stay in registers (6 spill).
inline constexpr int kThinI16Group = 4;
/// Samples per `times` call and features per `transpose_times` call, at most: with
/// weights in [-32768, 32767], 32-bit lanes then hold any partial sum exactly.
inline constexpr int64_t kThinI16MaxSamples = 256;
inline constexpr int64_t kThinI16MaxFeatures = 2048;

/// Over features p < n (a multiple of 16) of a block whose sample j starts at
/// x + j * stride, for g <= kThinI16Group columns:
///   pack_pairs:      samples 2i and 2i + 1 interleaved and widened, as times reads them:
///                    pairs[(i * n + p) * 2 + h] = x_(2i + h)[p] (an odd t's last pair has a
///                    zero second sample)
///   times:           acc[c * n + p] += sum_{j < t} x_j[p] * w(j, c) over the packed pairs of
///                    t <= kThinI16MaxSamples samples, with w in pairs too:
///                    w(2i + h, c) = w[(i * g + c) * 2 + h]
///   transpose_times: z[j * g + c] += sum_{p < n} x_j[p] * q[c * n + p], n <= kThinI16MaxFeatures
struct ThinI16Kernels {
  Isa isa;
  void (*pack_pairs)(const uint8_t* x, int64_t stride, int64_t t, int64_t n, int16_t* pairs);
  void (*times)(const int16_t* pairs, int64_t t, int64_t n, int g, const int16_t* w, int64_t* acc);
  void (*transpose_times)(const uint8_t* x, int64_t stride, int64_t t, int64_t n, int g, const int16_t* q,
                          int64_t* z);
};

}  // namespace mlr::detail
