// Portable four-metric scan (the reference for the vector versions) and TopK.
#include <algorithm>
#include <cmath>

#include "kernels/scan_kernels.h"

namespace mlr::detail {

void TopK::merge(const TopK& other) {
  std::vector<Entry> all = entries_;
  all.insert(all.end(), other.entries_.begin(), other.entries_.end());
  std::sort(all.begin(), all.end(), [](const Entry& a, const Entry& b) {
    return a.key < b.key || (a.key == b.key && a.index < b.index);
  });
  if (static_cast<int>(all.size()) > capacity_) all.resize(capacity_);
  entries_ = std::move(all);
}

namespace {

void scan_scalar(const ScanIndex& index, const ScanQuery& query, int64_t begin, int64_t end, unsigned metrics,
                 TopK* lists) {
  const int n = index.n;
  for (int64_t b = begin; b < end; ++b) {
    const float* block = index.block(b);
    const float* norms = block + n * kScanBlock;
    float a[kScanBlock] = {}, s[kScanBlock] = {};
    for (int j = 0; j < n; ++j) {
      for (int lane = 0; lane < kScanBlock; ++lane) {
        a[lane] += query.q[j] * block[j * kScanBlock + lane];
        s[lane] += query.q2[j] * block[j * kScanBlock + lane];
      }
    }
    const int lanes = static_cast<int>(std::min<int64_t>(kScanBlock, index.count - b * kScanBlock));
    for (int lane = 0; lane < lanes; ++lane) {
      const int64_t i = b * kScanBlock + lane;
      const float keys[4] = {norms[lane] - 2 * a[lane], norms[kScanBlock + lane] - 2 * s[lane],
                             -a[lane] * norms[2 * kScanBlock + lane], -s[lane]};
      for (int m = 0; m < 4; ++m) {
        if (metrics & (1u << m)) lists[m].offer(keys[m], i);
      }
    }
  }
}

}  // namespace

const ScanKernel kScanScalar = {Isa::kScalar, scan_scalar};

}  // namespace mlr::detail
