// AVX2 four-metric scan: a block of 16 samples as two 8-lane halves.
#if defined(__x86_64__)

#include <immintrin.h>

#include <algorithm>

#include "kernels/scan_kernels.h"

#define MLR_AVX2 __attribute__((target("avx2,fma")))

namespace mlr::detail {
namespace {

// lanes [first, first + 8) of a block whose norm rows start at norms
MLR_AVX2 inline void offer_half(const ScanIndex& index, int64_t first, const float* norms, __m256 a, __m256 s,
                                unsigned metrics, TopK* lists) {
  const int lanes = static_cast<int>(std::clamp<int64_t>(index.count - first, 0, 8));
  if (lanes == 0) return;
  const __m256 two = _mm256_set1_ps(2.0f);
  const __m256 keys[4] = {_mm256_fnmadd_ps(two, a, _mm256_loadu_ps(norms)),
                          _mm256_fnmadd_ps(two, s, _mm256_loadu_ps(norms + kScanBlock)),
                          _mm256_sub_ps(_mm256_setzero_ps(), _mm256_mul_ps(a, _mm256_loadu_ps(norms + 2 * kScanBlock))),
                          _mm256_sub_ps(_mm256_setzero_ps(), s)};
  const unsigned valid = (1u << lanes) - 1;
  for (int m = 0; m < 4; ++m) {
    if (!(metrics & (1u << m))) continue;
    // until a list is full (or has a ceiling) it takes every sample, whatever the key
    unsigned better =
        lists[m].limited()
            ? static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(keys[m], _mm256_set1_ps(lists[m].worst()), _CMP_LT_OQ))) &
                  valid
            : valid;
    if (better == 0) continue;
    alignas(32) float k[8];
    _mm256_store_ps(k, keys[m]);
    while (better != 0) {
      const int lane = __builtin_ctz(better);
      better &= better - 1;
      lists[m].offer(k[lane], first + lane);
    }
  }
}

MLR_AVX2 void scan_avx2(const ScanIndex& index, const ScanQuery& query, int64_t begin, int64_t end,
                        unsigned metrics, TopK* lists) {
  const int n = index.n;
  for (int64_t b = begin; b < end; ++b) {
    const float* block = index.block(b);
    const float* norms = block + n * kScanBlock;
    __m256 a0 = _mm256_setzero_ps(), s0 = a0, a1 = a0, s1 = a0;
    for (int j = 0; j < n; ++j) {
      const __m256 qj = _mm256_set1_ps(query.q[j]), q2j = _mm256_set1_ps(query.q2[j]);
      const __m256 w0 = _mm256_loadu_ps(block + j * kScanBlock), w1 = _mm256_loadu_ps(block + j * kScanBlock + 8);
      a0 = _mm256_fmadd_ps(qj, w0, a0);
      s0 = _mm256_fmadd_ps(q2j, w0, s0);
      a1 = _mm256_fmadd_ps(qj, w1, a1);
      s1 = _mm256_fmadd_ps(q2j, w1, s1);
    }
    offer_half(index, b * kScanBlock, norms, a0, s0, metrics, lists);
    offer_half(index, b * kScanBlock + 8, norms + 8, a1, s1, metrics, lists);
  }
}

}  // namespace

const ScanKernel kScanAvx2 = {Isa::kAvx2, scan_avx2};

}  // namespace mlr::detail

#endif  // __x86_64__
