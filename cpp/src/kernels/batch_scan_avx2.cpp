// AVX2 batch scan: V query vectors against 8 or 16 samples at a time (16 while the
// accumulators fit the registers, V <= 4), half-precision rows widened by F16C.
#if defined(__x86_64__)

#include <immintrin.h>

#include <algorithm>

#include "kernels/batch_scan_kernels.h"

#define MLR_AVX2 __attribute__((target("avx2,fma,f16c")))

namespace mlr::detail {
namespace {

MLR_AVX2 inline __m256 load8(const float* p) { return _mm256_loadu_ps(p); }
MLR_AVX2 inline __m256 load8(const uint16_t* p) {
  return _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

// offers lanes [first, first + 8) to every target; norms points at the lanes' first
// norm, dots[v] at vector v's 8 dot products (in memory: a target picks its vector at
// run time, and indexing the accumulators so would keep them in memory through the loop)
MLR_AVX2 inline void offer8(int64_t count, int64_t first, const float* norms, const float (*dots)[8],
                            const ScanTarget* targets, int n_targets) {
  const int lanes = static_cast<int>(std::clamp<int64_t>(count - first, 0, 8));
  if (lanes == 0) return;
  const unsigned valid = (1u << lanes) - 1;
  const __m256 two = _mm256_set1_ps(2.0f);
  for (int t = 0; t < n_targets; ++t) {
    const __m256 a = _mm256_load_ps(dots[targets[t].vector]);
    __m256 key;
    switch (targets[t].metric) {
      case 0: key = _mm256_fnmadd_ps(two, a, _mm256_loadu_ps(norms)); break;
      case 1: key = _mm256_fnmadd_ps(two, a, _mm256_loadu_ps(norms + kScanBlock)); break;
      case 2: key = _mm256_sub_ps(_mm256_setzero_ps(), _mm256_mul_ps(a, _mm256_loadu_ps(norms + 2 * kScanBlock))); break;
      default: key = _mm256_sub_ps(_mm256_setzero_ps(), a); break;
    }
    TopK& list = *targets[t].list;
    // until a list is full (or has a ceiling) it takes every sample, whatever the key
    unsigned better =
        list.limited() ? static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(key, _mm256_set1_ps(list.worst()), _CMP_LT_OQ))) & valid
                    : valid;
    if (better == 0) continue;
    alignas(32) float k[8];
    _mm256_store_ps(k, key);
    while (better != 0) {
      const int lane = __builtin_ctz(better);
      better &= better - 1;
      list.offer(k[lane], first + lane);
    }
  }
}

// V vectors, H 8-lane halves of a block at a time
template <int V, int H, typename Index>
MLR_AVX2 void scan_blocks(const Index& index, const float* const* vectors, int64_t begin, int64_t end,
                          const ScanTarget* targets, int n_targets) {
  const int n = index.n;
  for (int64_t b = begin; b < end; ++b) {
    const auto* coordinates = index.coordinates(b);
    const float* norms = index.norms(b);
    for (int h0 = 0; h0 < 2; h0 += H) {
      __m256 dots[H][V];
      for (int h = 0; h < H; ++h) {
        for (int v = 0; v < V; ++v) dots[h][v] = _mm256_setzero_ps();
      }
      for (int j = 0; j < n; ++j) {
        __m256 w[H];
        for (int h = 0; h < H; ++h) w[h] = load8(coordinates + j * kScanBlock + (h0 + h) * 8);
        for (int v = 0; v < V; ++v) {
          const __m256 q = _mm256_broadcast_ss(vectors[v] + j);
          for (int h = 0; h < H; ++h) dots[h][v] = _mm256_fmadd_ps(q, w[h], dots[h][v]);
        }
      }
      alignas(32) float sums[H][V][8];
      for (int h = 0; h < H; ++h) {
        for (int v = 0; v < V; ++v) _mm256_store_ps(sums[h][v], dots[h][v]);
      }
      for (int h = 0; h < H; ++h) {
        offer8(index.count, b * kScanBlock + (h0 + h) * 8, norms + (h0 + h) * 8, sums[h], targets, n_targets);
      }
    }
  }
}

template <typename Index>
void scan_any(const Index& index, const float* const* vectors, int n_vectors, int64_t begin, int64_t end,
              const ScanTarget* targets, int n_targets) {
  switch (n_vectors) {
    case 1: return scan_blocks<1, 2>(index, vectors, begin, end, targets, n_targets);
    case 2: return scan_blocks<2, 2>(index, vectors, begin, end, targets, n_targets);
    case 3: return scan_blocks<3, 2>(index, vectors, begin, end, targets, n_targets);
    case 4: return scan_blocks<4, 2>(index, vectors, begin, end, targets, n_targets);
    case 5: return scan_blocks<5, 1>(index, vectors, begin, end, targets, n_targets);
    case 6: return scan_blocks<6, 1>(index, vectors, begin, end, targets, n_targets);
    case 7: return scan_blocks<7, 1>(index, vectors, begin, end, targets, n_targets);
    default: return scan_blocks<8, 1>(index, vectors, begin, end, targets, n_targets);
  }
}

void batch_scan_f32(const ScanIndex& index, const float* const* vectors, int n_vectors, int64_t begin, int64_t end,
                    const ScanTarget* targets, int n_targets) {
  scan_any(index, vectors, n_vectors, begin, end, targets, n_targets);
}

void batch_scan_f16(const HalfScanIndex& index, const float* const* vectors, int n_vectors, int64_t begin,
                    int64_t end, const ScanTarget* targets, int n_targets) {
  scan_any(index, vectors, n_vectors, begin, end, targets, n_targets);
}

}  // namespace

const BatchScanKernels kBatchScanAvx2 = {Isa::kAvx2, batch_scan_f32, batch_scan_f16};

}  // namespace mlr::detail

#endif  // __x86_64__
