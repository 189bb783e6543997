// The one-pass four-metric scan over stored samples, one version per
// instruction-set level (select_kernels() in kernels/dispatch.h picks). Samples are
// stored in blocks of 16, dimension-major within a block, so that one vector load
// brings one coordinate of 16 samples; two dot products per sample give all four
// metrics.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "kernels/dispatch.h"
#include "mlr/cpu.h"

namespace mlr::detail {

inline constexpr int kScanBlock = 16;

/// The k' smallest keys offered so far, sorted by (key, index). Offers come in
/// increasing index order, so an equal key never displaces an earlier sample. Until
/// the list is full every offer is taken, whatever its key (an overflowed, infinite
/// or NaN key included: NaN counts as +infinity), so the list always holds
/// min(k', offered) samples and the exact re-rank decides.
///
/// A list with a ceiling takes only keys below it: then every sample left out had a
/// key at or above worst() (the ceiling, or the worst key once full), which is what
/// the re-rank's proof needs; one scan collects every sample of a band that way.
class TopK {
 public:
  explicit TopK(int capacity = 1, float ceiling = std::numeric_limits<float>::infinity())
      : capacity_(capacity), ceiling_(ceiling) {
    entries_.reserve(capacity);
  }
  bool full() const noexcept { return static_cast<int>(entries_.size()) >= capacity_; }
  /// Whether an offer must beat worst() (false: every offer is taken).
  bool limited() const noexcept { return full() || ceiling_ < std::numeric_limits<float>::infinity(); }
  /// The key an offer must beat, once limited(); every sample offered and left out had
  /// a key at or above it (infinity: none was left out). Entries stay below the
  /// ceiling, so a full list's worst entry is below it too.
  float worst() const noexcept { return full() ? entries_.back().key : ceiling_; }
  float ceiling() const noexcept { return ceiling_; }
  /// Inline: the scans' inner loops make every insertion (a few hundred a query).
  void offer(float key, int64_t index) {
    if (std::isnan(key)) key = std::numeric_limits<float>::infinity();
    if (!(key < ceiling_) && ceiling_ < std::numeric_limits<float>::infinity()) return;
    size_t kept = entries_.size();
    if (full()) {
      if (!(key < entries_.back().key)) return;
      --kept;  // the worst leaves: its slot is the first one shifted into
    } else {
      entries_.emplace_back();
    }
    while (kept > 0 && key < entries_[kept - 1].key) {  // after every equal key: the earlier sample first
      entries_[kept] = entries_[kept - 1];
      --kept;
    }
    entries_[kept] = Entry{key, index};
  }
  int capacity() const noexcept { return capacity_; }
  int size() const noexcept { return static_cast<int>(entries_.size()); }
  struct Entry {
    float key;
    int64_t index;
  };
  const std::vector<Entry>& entries() const noexcept { return entries_; }
  /// Adds another list's entries (for merging per-thread lists).
  void merge(const TopK& other);

 private:
  int capacity_;
  float ceiling_;
  std::vector<Entry> entries_;
};

/// One query in the scan's terms: q = omega, q2 = omega / Lambda^2 (0 where Lambda = 0).
struct ScanQuery {
  const float* q;
  const float* q2;
};

/// Rows of a block beyond the n coordinates: |omega|^2, |omega / Lambda|^2 and
/// 1 / |omega| (0 for a zero vector) of its 16 samples.
inline constexpr int kScanNormRows = 3;

/// The stored side, one stream for the scan to read: blocks of kScanBlock samples,
/// each n coordinate rows then the kScanNormRows norm rows, 16 values a row (value
/// of row r, lane l of block b at blocked[(b * (n + 3) + r) * 16 + l]). `count`
/// samples are real; the rest of the last block is padding.
struct ScanIndex {
  const float* blocked;
  int n;
  int64_t count;
  const float* block(int64_t b) const { return blocked + b * (n + kScanNormRows) * kScanBlock; }
  const float* coordinates(int64_t b) const { return block(b); }
  const float* norms(int64_t b) const { return block(b) + static_cast<int64_t>(n) * kScanBlock; }
};

/// Offers each sample of blocks [begin, end) to lists[metric] for the metrics whose
/// bit is set in `metrics`, under the keys (smaller is better; the query's own
/// constant terms left out):
///   msd  |w|^2 - 2 q.w          smsd |w / Lambda|^2 - 2 q2.w
///   mncs -(q.w) / |w|           smcs -(q2.w)
using ScanFunction = void (*)(const ScanIndex& index, const ScanQuery& query, int64_t begin, int64_t end,
                              unsigned metrics, TopK* lists);

/// The scan of one level.
struct ScanKernel {
  Isa isa;
  ScanFunction scan;
};

}  // namespace mlr::detail
