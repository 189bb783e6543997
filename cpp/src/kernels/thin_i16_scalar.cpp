// Portable exact thin products: the reference for the vector ones.
#include "kernels/thin_i16_kernels.h"

namespace mlr::detail {
namespace {

void pack_pairs(const uint8_t* x, int64_t stride, int64_t t, int64_t n, int16_t* pairs) {
  for (int64_t j = 0; j < (t + 1) / 2 * 2; ++j) {
    const int64_t i = j / 2, h = j % 2;
    for (int64_t p = 0; p < n; ++p) pairs[(i * n + p) * 2 + h] = j < t ? x[j * stride + p] : 0;
  }
}

void times(const int16_t* pairs, int64_t t, int64_t n, int g, const int16_t* w, int64_t* acc) {
  for (int64_t i = 0; i < (t + 1) / 2; ++i) {
    const int16_t* pair = pairs + i * n * 2;
    for (int c = 0; c < g; ++c) {
      const int64_t w0 = w[(i * g + c) * 2], w1 = w[(i * g + c) * 2 + 1];
      int64_t* out = acc + c * n;
      for (int64_t p = 0; p < n; ++p) out[p] += w0 * pair[2 * p] + w1 * pair[2 * p + 1];
    }
  }
}

void transpose_times(const uint8_t* x, int64_t stride, int64_t t, int64_t n, int g, const int16_t* q,
                     int64_t* z) {
  for (int64_t j = 0; j < t; ++j) {
    const uint8_t* row = x + j * stride;
    for (int c = 0; c < g; ++c) {
      const int16_t* column = q + c * n;
      int64_t s = 0;
      for (int64_t p = 0; p < n; ++p) s += int64_t{row[p]} * column[p];
      z[j * g + c] += s;
    }
  }
}

}  // namespace

const ThinI16Kernels kThinI16Scalar = {Isa::kScalar, pack_pairs, times, transpose_times};

}  // namespace mlr::detail
