// AVX-512 four-metric scan: 16 samples a vector, two blocks at a time to hide the
// FMA latency; only lanes that beat a list's current worst key leave the registers.
#if defined(__x86_64__)

// GCC 12 warns inside its own AVX-512 headers (_mm512_undefined_*, bug 105593)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>

#include <algorithm>

#include "kernels/scan_kernels.h"

#define MLR_AVX512 __attribute__((target("avx512f,avx512dq,avx512vl,fma")))

namespace mlr::detail {
namespace {

MLR_AVX512 inline void offer_block(const ScanIndex& index, int64_t b, __m512 a, __m512 s, unsigned metrics,
                                   TopK* lists) {
  const int64_t first = b * kScanBlock;
  const float* norms = index.block(b) + index.n * kScanBlock;
  const int lanes = static_cast<int>(std::min<int64_t>(kScanBlock, index.count - first));
  const __mmask16 valid = lanes == kScanBlock ? 0xFFFF : static_cast<__mmask16>((1u << lanes) - 1);
  const __m512 two = _mm512_set1_ps(2.0f);
  const __m512 keys[4] = {
      _mm512_fnmadd_ps(two, a, _mm512_loadu_ps(norms)),
      _mm512_fnmadd_ps(two, s, _mm512_loadu_ps(norms + kScanBlock)),
      _mm512_sub_ps(_mm512_setzero_ps(), _mm512_mul_ps(a, _mm512_loadu_ps(norms + 2 * kScanBlock))),
      _mm512_sub_ps(_mm512_setzero_ps(), s)};
  for (int m = 0; m < 4; ++m) {
    if (!(metrics & (1u << m))) continue;
    // until a list is full (or has a ceiling) it takes every sample, whatever the key
    unsigned better = lists[m].limited()
                          ? _mm512_mask_cmp_ps_mask(valid, keys[m], _mm512_set1_ps(lists[m].worst()), _CMP_LT_OQ)
                          : valid;
    if (better == 0) continue;
    alignas(64) float k[kScanBlock];
    _mm512_store_ps(k, keys[m]);
    while (better != 0) {
      const int lane = __builtin_ctz(better);
      better &= better - 1;
      lists[m].offer(k[lane], first + lane);
    }
  }
}

MLR_AVX512 void scan_avx512(const ScanIndex& index, const ScanQuery& query, int64_t begin, int64_t end,
                            unsigned metrics, TopK* lists) {
  const int n = index.n;
  int64_t b = begin;
  for (; b + 1 < end; b += 2) {
    const float* b0 = index.block(b);
    const float* b1 = index.block(b + 1);
    __m512 a0 = _mm512_setzero_ps(), s0 = a0, a1 = a0, s1 = a0;
    for (int j = 0; j < n; ++j) {
      const __m512 qj = _mm512_set1_ps(query.q[j]), q2j = _mm512_set1_ps(query.q2[j]);
      const __m512 w0 = _mm512_loadu_ps(b0 + j * kScanBlock), w1 = _mm512_loadu_ps(b1 + j * kScanBlock);
      a0 = _mm512_fmadd_ps(qj, w0, a0);
      s0 = _mm512_fmadd_ps(q2j, w0, s0);
      a1 = _mm512_fmadd_ps(qj, w1, a1);
      s1 = _mm512_fmadd_ps(q2j, w1, s1);
    }
    offer_block(index, b, a0, s0, metrics, lists);
    offer_block(index, b + 1, a1, s1, metrics, lists);
  }
  for (; b < end; ++b) {
    const float* b0 = index.block(b);
    __m512 a0 = _mm512_setzero_ps(), s0 = a0;
    for (int j = 0; j < n; ++j) {
      const __m512 w0 = _mm512_loadu_ps(b0 + j * kScanBlock);
      a0 = _mm512_fmadd_ps(_mm512_set1_ps(query.q[j]), w0, a0);
      s0 = _mm512_fmadd_ps(_mm512_set1_ps(query.q2[j]), w0, s0);
    }
    offer_block(index, b, a0, s0, metrics, lists);
  }
}

}  // namespace

const ScanKernel kScanAvx512 = {Isa::kAvx512, scan_avx512};

}  // namespace mlr::detail

#endif  // __x86_64__
