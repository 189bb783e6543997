// Tests the four-metric scan kernels (kernels/scan_kernels.h) on every level this
// machine runs, against a naive loop over the samples, and TopK's capacity, ties and merge.
#include "kernels/scan_kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "mlr/cpu.h"
#include "test_data.h"
#include "top_k_text.h"

namespace mlr::detail {
namespace {

using testing::isa_label;
using testing::Rng;

constexpr int kAllMetrics = 0xF;

// samples stored as the Recognizer stores them (blocks of 16: n coordinate rows, then
// the norm rows), with the padding of the last block poisoned so that a kernel
// offering it is caught
struct Stored {
  int n = 0;
  int64_t count = 0, blocks = 0;
  std::vector<float> w;  // sample i's coordinates at w[i * n]
  std::vector<float> blocked;
  std::vector<float> norm2, scaled_norm2, inverse_norm;  // per sample, for the naive keys
  std::vector<float> inverse_lambda2;

  ScanIndex index() const { return ScanIndex{blocked.data(), n, count}; }
};

Stored make_stored(std::vector<float> w, int n, std::vector<float> inverse_lambda2) {
  Stored s;
  s.n = n;
  s.count = static_cast<int64_t>(w.size()) / n;
  s.blocks = (s.count + kScanBlock - 1) / kScanBlock;
  s.w = std::move(w);
  s.inverse_lambda2 = std::move(inverse_lambda2);
  const int64_t padded = s.blocks * kScanBlock;
  const int rows = n + kScanNormRows;
  // a padding lane that leaked into a list would have the best key of all
  s.blocked.assign(static_cast<size_t>(s.blocks * rows * kScanBlock), 1e6f);
  for (int64_t b = 0; b < s.blocks; ++b) {
    for (int lane = 0; lane < kScanBlock; ++lane) {
      s.blocked[(b * rows + n) * kScanBlock + lane] = -1e30f;
      s.blocked[(b * rows + n + 1) * kScanBlock + lane] = -1e30f;
      s.blocked[(b * rows + n + 2) * kScanBlock + lane] = 1e30f;
    }
  }
  s.norm2.assign(padded, -1e30f);
  s.scaled_norm2.assign(padded, -1e30f);
  s.inverse_norm.assign(padded, 1e30f);
  for (int64_t i = 0; i < s.count; ++i) {
    const int64_t b = i / kScanBlock, lane = i % kScanBlock;
    double n2 = 0, s2 = 0;
    for (int j = 0; j < n; ++j) {
      const double v = s.w[i * n + j];
      s.blocked[(b * rows + j) * kScanBlock + lane] = static_cast<float>(v);
      n2 += v * v;
      s2 += v * v * s.inverse_lambda2[j];
    }
    s.norm2[i] = static_cast<float>(n2);
    s.scaled_norm2[i] = static_cast<float>(s2);
    s.inverse_norm[i] = n2 > 0 ? static_cast<float>(1.0 / std::sqrt(n2)) : 0.0f;
    s.blocked[(b * rows + n) * kScanBlock + lane] = s.norm2[i];
    s.blocked[(b * rows + n + 1) * kScanBlock + lane] = s.scaled_norm2[i];
    s.blocked[(b * rows + n + 2) * kScanBlock + lane] = s.inverse_norm[i];
  }
  return s;
}

// one query and its scaled copy q2 = q / Lambda^2
struct Query {
  std::vector<float> q, q2;
  ScanQuery view() const { return ScanQuery{q.data(), q2.data()}; }
};

Query make_query(std::vector<float> q, const Stored& s) {
  Query query{std::move(q), {}};
  for (int j = 0; j < s.n; ++j) query.q2.push_back(query.q[j] * s.inverse_lambda2[j]);
  return query;
}

// the four keys of sample i, computed one sample at a time in float
std::array<float, 4> naive_keys(const Stored& s, const Query& query, int64_t i) {
  float a = 0, b = 0;
  for (int j = 0; j < s.n; ++j) {
    a += query.q[j] * s.w[i * s.n + j];
    b += query.q2[j] * s.w[i * s.n + j];
  }
  return {s.norm2[i] - 2 * a, s.scaled_norm2[i] - 2 * b, -(a * s.inverse_norm[i]), -b};
}

// the best `capacity` (key, index) pairs of samples [first, last) by key, then index
std::vector<TopK::Entry> naive_best(const Stored& s, const Query& query, int metric, int64_t first,
                                    int64_t last, int capacity) {
  std::vector<TopK::Entry> all;
  for (int64_t i = first; i < last; ++i) all.push_back({naive_keys(s, query, i)[metric], i});
  std::sort(all.begin(), all.end(), [](const TopK::Entry& x, const TopK::Entry& y) {
    return x.key < y.key || (x.key == y.key && x.index < y.index);
  });
  if (static_cast<int>(all.size()) > capacity) all.resize(capacity);
  return all;
}

using testing::describe;

void expect_entries(const TopK& list, const std::vector<TopK::Entry>& expected, const std::string& what) {
  bool same = list.size() == static_cast<int>(expected.size());
  for (size_t i = 0; same && i < expected.size(); ++i) {
    same = list.entries()[i].index == expected[i].index && list.entries()[i].key == expected[i].key;
  }
  EXPECT_TRUE(same) << what << ": got " << describe(list.entries()) << ", expected " << describe(expected);
}

using Lists = std::array<TopK, 4>;

Lists make_lists(int capacity) { return {TopK(capacity), TopK(capacity), TopK(capacity), TopK(capacity)}; }

// integer coordinates and powers of two for 1 / Lambda^2 (one of them 0, a Lambda = 0
// component): every dot product is exact in float in any order, so each level must
// produce the naive loop's lists exactly, ties included
Stored integer_samples(int n, int64_t count, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> w(static_cast<size_t>(count * n));
  for (float& v : w) v = static_cast<float>(rng.integer(-6, 6));
  const float scales[] = {1.0f, 0.25f, 4.0f, 0.0f, 0.0625f};
  std::vector<float> inverse_lambda2(n);
  for (int j = 0; j < n; ++j) inverse_lambda2[j] = scales[j % 5];
  return make_stored(std::move(w), n, std::move(inverse_lambda2));
}

Query integer_query(const Stored& s, Rng& rng) {
  std::vector<float> q(s.n);
  for (float& v : q) v = static_cast<float>(rng.integer(-6, 6));
  return make_query(std::move(q), s);
}

// select_kernels hands out each level's scan (AMX has none of its own)
TEST(ScanKernels, SelectGivesTheScanOfEachLevel) {
  EXPECT_EQ(&select_kernels<ScanKernel>(Isa::kScalar), &kScanScalar);
#if defined(__x86_64__)
  EXPECT_EQ(&select_kernels<ScanKernel>(Isa::kAvx2), &kScanAvx2);
  EXPECT_EQ(&select_kernels<ScanKernel>(Isa::kAvx512), &kScanAvx512);
  EXPECT_EQ(&select_kernels<ScanKernel>(Isa::kAmx), &kScanAvx512);
#endif
  for (Isa isa : supported_isas()) {
    EXPECT_EQ(select_kernels<ScanKernel>(isa).isa, isa == Isa::kAmx ? Isa::kAvx512 : isa) << isa_label(isa);
  }
}

// every level keeps the naive loop's best (key, index) pairs, for counts that are and
// are not multiples of 16, dimensions around the vector widths, every metric alone
// and all four at once, and capacities below and above the count
TEST(ScanKernels, MatchNaiveLoopExactly) {
  const int dims[] = {1, 5, 7, 32, 33};
  const int64_t counts[] = {1, 15, 16, 17, 100};
  const unsigned masks[] = {1, 2, 4, 8, kAllMetrics};
  uint64_t seed = 1;
  for (int n : dims) {
    for (int64_t count : counts) {
      const Stored s = integer_samples(n, count, seed++);
      Rng rng(seed++);
      const Query query = integer_query(s, rng);
      for (int capacity : {1, 5, 200}) {
        std::array<std::vector<TopK::Entry>, 4> expected;
        for (int m = 0; m < 4; ++m) expected[m] = naive_best(s, query, m, 0, count, capacity);
        for (Isa isa : supported_isas()) {
          for (unsigned mask : masks) {
            const std::string what = isa_label(isa) + ", n " + std::to_string(n) + ", count " +
                                     std::to_string(count) + ", capacity " + std::to_string(capacity) +
                                     ", mask " + std::to_string(mask);
            Lists lists = make_lists(capacity);
            select_kernels<ScanKernel>(isa).scan(s.index(), query.view(), 0, s.blocks, mask, lists.data());
            for (int m = 0; m < 4; ++m) {
              // metrics not asked for are left alone
              expect_entries(lists[m], (mask & (1u << m)) ? expected[m] : std::vector<TopK::Entry>{},
                             what + ", metric " + std::to_string(m));
            }
          }
        }
      }
    }
  }
}

// a scan split into block ranges [begin, end) sees exactly the samples of those
// blocks: two ranges merged, or scanned one after the other into the same lists,
// equal one scan of everything, and a middle range equals the naive loop over it
TEST(ScanKernels, BlockRangesSplitTheScan) {
  uint64_t seed = 50;
  for (int n : {1, 7, 33}) {
    for (int64_t count : {17, 100}) {
      const Stored s = integer_samples(n, count, seed++);
      Rng rng(seed++);
      const Query query = integer_query(s, rng);
      for (int capacity : {1, 5, 40}) {
        std::array<std::vector<TopK::Entry>, 4> whole;
        for (int m = 0; m < 4; ++m) whole[m] = naive_best(s, query, m, 0, count, capacity);
        for (Isa isa : supported_isas()) {
          const ScanFunction scan = select_kernels<ScanKernel>(isa).scan;
          for (int64_t split = 0; split <= s.blocks; ++split) {
            const std::string what = isa_label(isa) + ", n " + std::to_string(n) + ", count " +
                                     std::to_string(count) + ", capacity " + std::to_string(capacity) +
                                     ", split at block " + std::to_string(split);
            Lists first = make_lists(capacity), second = make_lists(capacity), chained = make_lists(capacity);
            scan(s.index(), query.view(), 0, split, kAllMetrics, first.data());
            scan(s.index(), query.view(), split, s.blocks, kAllMetrics, second.data());
            scan(s.index(), query.view(), 0, split, kAllMetrics, chained.data());
            scan(s.index(), query.view(), split, s.blocks, kAllMetrics, chained.data());
            for (int m = 0; m < 4; ++m) {
              // the part before the split alone
              expect_entries(first[m],
                             naive_best(s, query, m, 0, std::min(count, split * kScanBlock), capacity),
                             what + ", first part, metric " + std::to_string(m));
              first[m].merge(second[m]);
              expect_entries(first[m], whole[m], what + ", merged, metric " + std::to_string(m));
              expect_entries(chained[m], whole[m], what + ", chained, metric " + std::to_string(m));
            }
          }
          // a range inside the data, and an empty one
          for (const auto& [begin, end] : {std::pair<int64_t, int64_t>{1, s.blocks - 1}, {1, 2}, {2, 2}}) {
            if (end > s.blocks || begin > end) continue;
            Lists lists = make_lists(capacity);
            scan(s.index(), query.view(), begin, end, kAllMetrics, lists.data());
            for (int m = 0; m < 4; ++m) {
              expect_entries(
                  lists[m],
                  naive_best(s, query, m, begin * kScanBlock, std::min(count, end * kScanBlock), capacity),
                  isa_label(isa) + ", blocks [" + std::to_string(begin) + ", " + std::to_string(end) +
                      "), count " + std::to_string(count) + ", metric " + std::to_string(m));
            }
          }
        }
      }
    }
  }
}

// with values that round, each level's list is still a right one: its keys are the
// samples' keys up to float rounding, and no sample left out is better than the
// worst kept by more than that rounding (checked against keys recomputed in double)
TEST(ScanKernels, RoundedKeysKeepAValidBestList) {
  uint64_t seed = 100;
  for (int n : {1, 5, 7, 32, 33}) {
    for (int64_t count : {1, 15, 16, 17, 100}) {
      Rng rng(seed++);
      std::vector<float> w(static_cast<size_t>(count * n)), lambda2(n), q(n);
      for (float& v : w) v = static_cast<float>(rng.normal() * 30);
      for (float& v : q) v = static_cast<float>(rng.normal() * 30);
      for (int j = 0; j < n; ++j) lambda2[j] = static_cast<float>(1.0 / rng.uniform(0.5, 400.0));
      const Stored s = make_stored(std::move(w), n, std::move(lambda2));
      const Query query = make_query(std::move(q), s);
      // the exact keys and a bound on their rounding, per sample and metric
      std::vector<std::array<double, 4>> exact(count), tolerance(count);
      for (int64_t i = 0; i < count; ++i) {
        double a = 0, b = 0, abs_a = 0, abs_b = 0;
        for (int j = 0; j < n; ++j) {
          const double wj = s.w[i * n + j];
          a += double{query.q[j]} * wj;
          b += double{query.q2[j]} * wj;
          abs_a += std::abs(double{query.q[j]} * wj);
          abs_b += std::abs(double{query.q2[j]} * wj);
        }
        exact[i] = {s.norm2[i] - 2 * a, s.scaled_norm2[i] - 2 * b, -a * s.inverse_norm[i], -b};
        const double u = (n + 4) * 0x1p-24 * 4;
        tolerance[i] = {u * (std::abs(s.norm2[i]) + 2 * abs_a), u * (std::abs(s.scaled_norm2[i]) + 2 * abs_b),
                        u * abs_a * s.inverse_norm[i], u * abs_b};
      }
      for (int capacity : {1, 5}) {
        for (Isa isa : supported_isas()) {
          SCOPED_TRACE(isa_label(isa) + ", n " + std::to_string(n) + ", count " + std::to_string(count) +
                       ", capacity " + std::to_string(capacity));
          Lists lists = make_lists(capacity);
          const ScanFunction scan = select_kernels<ScanKernel>(isa).scan;
          scan(s.index(), query.view(), 0, s.blocks, kAllMetrics, lists.data());
          for (int m = 0; m < 4; ++m) {
            const TopK& list = lists[m];
            ASSERT_EQ(list.size(), std::min<int64_t>(capacity, count)) << "metric " << m;
            std::vector<bool> kept(count, false);
            double worst_kept = -std::numeric_limits<double>::infinity(), worst_tolerance = 0;
            for (int e = 0; e < list.size(); ++e) {
              const auto& entry = list.entries()[e];
              ASSERT_GE(entry.index, 0);
              ASSERT_LT(entry.index, count);
              EXPECT_FALSE(kept[entry.index]) << "sample " << entry.index << " kept twice";
              kept[entry.index] = true;
              EXPECT_NEAR(entry.key, exact[entry.index][m], tolerance[entry.index][m])
                  << "metric " << m << ", sample " << entry.index;
              if (e > 0) {
                EXPECT_LE(list.entries()[e - 1].key, entry.key) << "metric " << m << ": not sorted";
              }
              worst_kept = std::max(worst_kept, exact[entry.index][m]);
              worst_tolerance = std::max(worst_tolerance, tolerance[entry.index][m]);
            }
            for (int64_t i = 0; i < count; ++i) {
              if (kept[i]) continue;
              EXPECT_GE(exact[i][m], worst_kept - tolerance[i][m] - worst_tolerance)
                  << "metric " << m << ": sample " << i << " was left out but is better than one kept";
            }
          }
        }
      }
    }
  }
}

// a zero vector scores 0 under mncs (not NaN), so it competes like any other
TEST(ScanKernels, ZeroVectorScoresZeroCosine) {
  const int n = 3;
  // sample 1 is zero; sample 0 points away from the query, sample 2 towards it
  const Stored s = make_stored({-1, 0, 0, 0, 0, 0, 1, 0, 0}, n, {1, 1, 1});
  const Query query = make_query({1, 0, 0}, s);
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(isa_label(isa));
    Lists lists = make_lists(3);
    select_kernels<ScanKernel>(isa).scan(s.index(), query.view(), 0, s.blocks, 1u << 2, lists.data());
    ASSERT_EQ(lists[2].size(), 3);
    EXPECT_EQ(lists[2].entries()[0].index, 2);
    EXPECT_EQ(lists[2].entries()[1].index, 1);
    EXPECT_EQ(lists[2].entries()[1].key, 0.0f);
    EXPECT_EQ(lists[2].entries()[2].index, 0);
  }
}

// a list holds at most its capacity, the smallest keys, sorted; worst() is infinite
// until it is full
TEST(TopK, KeepsTheSmallestUpToCapacity) {
  TopK list(3);
  EXPECT_EQ(list.capacity(), 3);
  EXPECT_EQ(list.size(), 0);
  EXPECT_EQ(list.worst(), std::numeric_limits<float>::infinity());
  const float keys[] = {5, 1, 4, 2, 3, 0.5f, 9};
  for (int i = 0; i < 7; ++i) {
    list.offer(keys[i], i);
    if (i < 2) {
      EXPECT_EQ(list.worst(), std::numeric_limits<float>::infinity()) << "after " << i + 1 << " offers";
    }
  }
  ASSERT_EQ(list.size(), 3);
  EXPECT_EQ(list.entries()[0].index, 5);
  EXPECT_EQ(list.entries()[1].index, 1);
  EXPECT_EQ(list.entries()[2].index, 3);
  EXPECT_EQ(list.worst(), 2.0f);
  // capacity 1 keeps the single best
  TopK one(1);
  for (int i = 0; i < 7; ++i) one.offer(keys[i], i);
  ASSERT_EQ(one.size(), 1);
  EXPECT_EQ(one.entries()[0].index, 5);
  EXPECT_EQ(one.worst(), 0.5f);
}

// offers come in increasing index order: an equal key goes behind the earlier
// samples and never displaces one from a full list
TEST(TopK, EqualKeysKeepTheEarlierIndex) {
  TopK list(3);
  list.offer(2, 0);
  list.offer(1, 1);
  list.offer(2, 2);
  list.offer(1, 3);
  ASSERT_EQ(list.size(), 3);
  EXPECT_EQ(list.entries()[0].index, 1);
  EXPECT_EQ(list.entries()[1].index, 3);
  EXPECT_EQ(list.entries()[2].index, 0);
  // full, and the offered key equals the worst: sample 0 stays
  list.offer(2, 4);
  EXPECT_EQ(list.entries()[2].index, 0);
  TopK same(2);
  for (int i = 0; i < 10; ++i) same.offer(7, i);
  ASSERT_EQ(same.size(), 2);
  EXPECT_EQ(same.entries()[0].index, 0);
  EXPECT_EQ(same.entries()[1].index, 1);
}

// against a stable sort of every offer: random keys with many ties, infinities and NaNs
// (which count as +infinity), for capacities from 1 to more than the offers
TEST(TopK, EqualsAStableSortOfItsOffers) {
  Rng rng(11);
  for (int capacity : {1, 2, 5, 17, 64, 700}) {
    std::vector<TopK::Entry> offered;
    TopK list(capacity);
    for (int i = 0; i < 600; ++i) {
      const int draw = static_cast<int>(rng.integer(0, 99));
      float key = static_cast<float>(rng.integer(0, 30)) - 10.5f;
      if (draw == 0) key = std::numeric_limits<float>::quiet_NaN();
      if (draw == 1) key = std::numeric_limits<float>::infinity();
      list.offer(key, i);
      offered.push_back(TopK::Entry{std::isnan(key) ? std::numeric_limits<float>::infinity() : key, i});
    }
    std::stable_sort(offered.begin(), offered.end(),
                     [](const TopK::Entry& a, const TopK::Entry& b) { return a.key < b.key; });
    offered.resize(std::min<size_t>(offered.size(), static_cast<size_t>(capacity)));
    expect_entries(list, offered, "capacity " + std::to_string(capacity));
  }
}

// a ceiling: only keys below it are taken, however empty the list; worst() is the
// ceiling until the list is full, then its worst key (every sample left out had at
// least that key)
TEST(TopK, ACeilingTakesOnlyKeysBelowIt) {
  TopK band(4, 3.0f);
  EXPECT_TRUE(band.limited());
  EXPECT_EQ(band.worst(), 3.0f);
  const float keys[] = {5, 2, 3, std::numeric_limits<float>::quiet_NaN(), 1, 2.5f};
  for (int i = 0; i < 6; ++i) band.offer(keys[i], i);
  ASSERT_EQ(band.size(), 3) << "5, 3 (at the ceiling) and NaN are left out";
  EXPECT_EQ(band.entries()[0].index, 4);
  EXPECT_EQ(band.entries()[1].index, 1);
  EXPECT_EQ(band.entries()[2].index, 5);
  EXPECT_EQ(band.worst(), 3.0f) << "not full: the ceiling";
  band.offer(0.5f, 6);
  band.offer(0.25f, 7);
  ASSERT_TRUE(band.full());
  EXPECT_EQ(band.worst(), 2.0f) << "full: 2.5 was pushed out";
  TopK open(4);
  EXPECT_FALSE(open.limited());
  EXPECT_EQ(open.worst(), std::numeric_limits<float>::infinity());
}

// merging per-thread lists gives the list of all their offers: by key, then index,
// cut to the receiving list's capacity, whatever the order of the merges
TEST(TopK, MergeEqualsOneListOfEverything) {
  Rng rng(7);
  for (int capacity : {1, 3, 7, 64}) {
    // integer keys, so there are many ties
    std::vector<float> keys(500);
    for (float& k : keys) k = static_cast<float>(rng.integer(0, 40));
    TopK all(capacity);
    for (int i = 0; i < 500; ++i) all.offer(keys[i], i);
    // four contiguous chunks, as parallel_for hands them out
    std::array<TopK, 4> parts = {TopK(capacity), TopK(capacity), TopK(capacity), TopK(capacity)};
    for (int i = 0; i < 500; ++i) parts[i * 4 / 500].offer(keys[i], i);
    for (const std::array<int, 4>& order : {std::array<int, 4>{0, 1, 2, 3}, {3, 2, 1, 0}, {2, 0, 3, 1}}) {
      TopK merged(capacity);
      for (int p : order) merged.merge(parts[p]);
      ASSERT_EQ(merged.size(), all.size()) << "capacity " << capacity;
      for (int e = 0; e < all.size(); ++e) {
        EXPECT_EQ(merged.entries()[e].index, all.entries()[e].index)
            << "capacity " << capacity << ", entry " << e;
        EXPECT_EQ(merged.entries()[e].key, all.entries()[e].key);
      }
    }
  }
  // equal keys from two lists: the lower index first, whichever list held it
  TopK a(3), b(3);
  a.offer(1, 5);
  a.offer(2, 6);
  b.offer(1, 2);
  b.offer(3, 3);
  a.merge(b);
  ASSERT_EQ(a.size(), 3);
  EXPECT_EQ(a.entries()[0].index, 2);
  EXPECT_EQ(a.entries()[1].index, 5);
  EXPECT_EQ(a.entries()[2].index, 6);
  // an empty list changes nothing, and a smaller list cuts to its own capacity
  a.merge(TopK(3));
  EXPECT_EQ(a.size(), 3);
  TopK small(1);
  small.merge(a);
  ASSERT_EQ(small.size(), 1);
  EXPECT_EQ(small.entries()[0].index, 2);
  EXPECT_EQ(small.worst(), 1.0f);
}

}  // namespace
}  // namespace mlr::detail
