// Tests the batch scan kernels (kernels/batch_scan_kernels.h) on every level this
// machine runs: float and half stores, 1 to 8 vectors, any set of targets, against
// a naive loop over the samples.
#include "kernels/batch_scan_kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include "half.h"
#include "mlr/cpu.h"
#include "test_data.h"
#include "top_k_text.h"

namespace mlr::detail {
namespace {

using testing::isa_label;
using testing::Rng;

// count samples of n small-integer coordinates (exact in float and in half, and every
// dot product exact in any order), in both stores, padding lanes poisoned
struct Stores {
  int n = 0;
  int64_t count = 0, blocks = 0;
  std::vector<float> w;                    // sample i at w[i * n]
  std::vector<float> norms;                // 3 per sample
  std::vector<float> floats;               // ScanIndex's layout
  std::vector<uint16_t> halves;            // HalfScanIndex's layout (scale 1)
  ScanIndex float_index() const { return ScanIndex{floats.data(), n, count}; }
  HalfScanIndex half_index() const { return HalfScanIndex{halves.data(), n, count}; }
};

Stores make_stores(int n, int64_t count, uint64_t seed) {
  Rng rng(seed);
  Stores s;
  s.n = n;
  s.count = count;
  s.blocks = (count + kScanBlock - 1) / kScanBlock;
  s.w.resize(count * n);
  for (float& v : s.w) v = static_cast<float>(rng.integer(-6, 6));
  const int64_t rows = n + kScanNormRows;
  s.floats.assign(s.blocks * rows * kScanBlock, 1e6f);
  const HalfScanIndex shape{nullptr, n, count};
  s.halves.assign(s.blocks * shape.block_halves(), float_to_half(1000.0f));
  s.norms.resize(count * 3);
  for (int64_t b = 0; b < s.blocks; ++b) {
    for (int lane = 0; lane < kScanBlock; ++lane) {
      const int64_t i = b * kScanBlock + lane;
      float norm[3] = {-1e30f, -1e30f, 1e30f};  // a padding lane offered would win everything
      if (i < count) {
        float n2 = 0;
        for (int j = 0; j < n; ++j) n2 += s.w[i * n + j] * s.w[i * n + j];
        norm[0] = n2;
        norm[1] = static_cast<float>(rng.integer(0, 50));  // any values: the kernel only reads them
        norm[2] = n2 > 0 ? 1.0f / static_cast<float>(rng.integer(1, 8)) : 0.0f;
        for (int r = 0; r < 3; ++r) s.norms[i * 3 + r] = norm[r];
        for (int j = 0; j < n; ++j) {
          s.floats[(b * rows + j) * kScanBlock + lane] = s.w[i * n + j];
          s.halves[b * shape.block_halves() + j * kScanBlock + lane] = float_to_half(s.w[i * n + j]);
        }
      }
      for (int r = 0; r < 3; ++r) {
        s.floats[(b * rows + n + r) * kScanBlock + lane] = norm[r];
        float* half_norms = reinterpret_cast<float*>(s.halves.data() + b * shape.block_halves() + n * kScanBlock);
        half_norms[r * kScanBlock + lane] = norm[r];
      }
    }
  }
  return s;
}

float naive_key(const Stores& s, const std::vector<float>& vector, int metric, int64_t i) {
  float a = 0;
  for (int j = 0; j < s.n; ++j) a += vector[j] * s.w[i * s.n + j];
  switch (metric) {
    case 0: return s.norms[i * 3] - 2 * a;
    case 1: return s.norms[i * 3 + 1] - 2 * a;
    case 2: return -(a * s.norms[i * 3 + 2]);
    default: return -a;
  }
}

std::vector<TopK::Entry> naive_best(const Stores& s, const std::vector<float>& vector, int metric, int64_t first,
                                    int64_t last, int capacity) {
  std::vector<TopK::Entry> all;
  for (int64_t i = first; i < last; ++i) all.push_back({naive_key(s, vector, metric, i), i});
  std::sort(all.begin(), all.end(), [](const TopK::Entry& x, const TopK::Entry& y) {
    return x.key < y.key || (x.key == y.key && x.index < y.index);
  });
  if (static_cast<int>(all.size()) > capacity) all.resize(capacity);
  return all;
}

using testing::describe;

// select_kernels hands out the scalar and AVX2 batch scans, AVX2's above it
TEST(BatchScanKernels, SelectGivesTheScanOfEachLevel) {
  EXPECT_EQ(&select_kernels<BatchScanKernels>(Isa::kScalar), &kBatchScanScalar);
#if defined(__x86_64__)
  EXPECT_EQ(&select_kernels<BatchScanKernels>(Isa::kAvx2), &kBatchScanAvx2);
  EXPECT_EQ(&select_kernels<BatchScanKernels>(Isa::kAvx512), &kBatchScanAvx2);
  EXPECT_EQ(&select_kernels<BatchScanKernels>(Isa::kAmx), &kBatchScanAvx2);
#endif
}

// every level, both stores, 1 to 8 vectors, each vector feeding one or two metrics,
// counts around the block size, whole and split block ranges: the naive loop's lists
TEST(BatchScanKernels, MatchNaiveLoopExactly) {
  uint64_t seed = 1;
  for (int n : {1, 5, 16, 33}) {
    for (int64_t count : {1, 15, 16, 17, 100}) {
      const Stores s = make_stores(n, count, seed++);
      Rng rng(seed++);
      for (int n_vectors = 1; n_vectors <= kMaxScanVectors; ++n_vectors) {
        std::vector<std::vector<float>> vectors(n_vectors, std::vector<float>(n));
        std::vector<const float*> pointers;
        for (auto& v : vectors) {
          for (float& x : v) x = static_cast<float>(rng.integer(-6, 6));
          pointers.push_back(v.data());
        }
        // targets: every vector under a metric of its own, and vector 0 under all four
        std::vector<std::pair<int, int>> wanted;
        for (int v = 0; v < n_vectors; ++v) wanted.emplace_back(v, (v * 3 + n) % 4);
        for (int m = 0; m < 4; ++m) wanted.emplace_back(0, m);
        for (int capacity : {1, 5, 200}) {
          for (Isa isa : supported_isas()) {
            const BatchScanKernels& kernels = select_kernels<BatchScanKernels>(isa);
            for (bool half : {false, true}) {
              for (int64_t split : {int64_t{0}, s.blocks / 2, s.blocks}) {
                std::vector<TopK> lists(wanted.size(), TopK(capacity));
                std::vector<ScanTarget> targets;
                for (size_t t = 0; t < wanted.size(); ++t) {
                  targets.push_back({wanted[t].first, wanted[t].second, &lists[t]});
                }
                const int nt = static_cast<int>(targets.size());
                // two ranges into the same lists: the same as one
                if (half) {
                  kernels.f16(s.half_index(), pointers.data(), n_vectors, 0, split, targets.data(), nt);
                  kernels.f16(s.half_index(), pointers.data(), n_vectors, split, s.blocks, targets.data(), nt);
                } else {
                  kernels.f32(s.float_index(), pointers.data(), n_vectors, 0, split, targets.data(), nt);
                  kernels.f32(s.float_index(), pointers.data(), n_vectors, split, s.blocks, targets.data(), nt);
                }
                for (size_t t = 0; t < wanted.size(); ++t) {
                  const auto expected = naive_best(s, vectors[wanted[t].first], wanted[t].second, 0, count, capacity);
                  bool same = lists[t].size() == static_cast<int>(expected.size());
                  for (size_t e = 0; same && e < expected.size(); ++e) {
                    same = lists[t].entries()[e].index == expected[e].index &&
                           lists[t].entries()[e].key == expected[e].key;
                  }
                  ASSERT_TRUE(same) << isa_label(isa) << (half ? ", half" : ", float") << ", n " << n << ", count "
                                    << count << ", " << n_vectors << " vectors, target " << t << ", capacity "
                                    << capacity << ", split " << split << ": got " << describe(lists[t].entries())
                                    << ", expected " << describe(expected);
                }
              }
            }
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace mlr::detail
