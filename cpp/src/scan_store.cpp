// The scan copy of a Recognizer's stored samples (see scan_store.h).
#include "scan_store.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>

#include "half.h"
#include "parallel_for.h"

namespace mlr::detail {
namespace {

constexpr int64_t kParallelBlocks = 4096;  // scans of more blocks than this use all threads
// kAuto stores halves once the float store would outgrow the caches by far: from here
// on a scan streams from memory, and halves read (4n + 12) / (2n + 12) times fewer bytes
// a sample, 1.5 to 1.9 for n = 5 to 64 (bench/large_memory_bench.py: 1.4 times faster at
// 10^6 samples of 32, 1.8 at 10^7)
constexpr int64_t kAutoHalfFrom = int64_t{64} * 1000 * 1000;
constexpr double kHalfRounding = 0x1p-11;    // a half's relative rounding (round to nearest)
constexpr double kHalfSubnormal = 0x1p-25;   // its absolute rounding below the normal range, in scaled units
constexpr double kFloatTiny = 0x1p-149;      // twice a float's absolute rounding below its normal range
constexpr double kWellInFloat = 0x1p100;     // magnitudes the keys and the query's units must stay below

}  // namespace

ScanPrecision ScanStore::resolve(ScanPrecision wanted, int64_t count, int64_t n) {
  if (wanted != ScanPrecision::kAuto) return wanted;
  const int64_t float_bytes = count * (n + kScanNormRows) * static_cast<int64_t>(sizeof(float));
  return float_bytes >= kAutoHalfFrom ? ScanPrecision::kFloat16 : ScanPrecision::kFloat32;
}

ScanStore::ScanStore(const Eigen::MatrixXf& projections, const Eigen::VectorXd& inverse_lambda2,
                     ScanPrecision precision)
    : precision_(resolve(precision, projections.cols(), projections.rows())),
      n_(static_cast<int>(projections.rows())),
      count_(projections.cols()) {
  const int n = n_;
  const int64_t blocks = this->blocks();
  // each dimension's scale for the half store: a power of two with max |w_j| / s_j < 2^15
  if (precision_ == ScanPrecision::kFloat16) {
    scales_.assign(n, 1.0);
    const Eigen::VectorXf largest = projections.cwiseAbs().rowwise().maxCoeff();
    for (int j = 0; j < n; ++j) {
      if (largest[j] > 0) {
        int exponent = 0;
        std::frexp(static_cast<double>(largest[j]), &exponent);  // largest < 2^exponent
        scales_[j] = std::ldexp(1.0, exponent - 15);
      }
    }
    for (int j = 0; j < n; ++j) {
      scale_norm_ += scales_[j] * scales_[j];
      scaled_scale_norm_ += scales_[j] * scales_[j] * inverse_lambda2[j];
    }
    scale_norm_ = std::sqrt(scale_norm_);
    scaled_scale_norm_ = std::sqrt(scaled_scale_norm_);
    max_scale_ = *std::max_element(scales_.begin(), scales_.end());
    halves_ = AlignedBuffer<uint16_t>(static_cast<size_t>(blocks * HalfScanIndex{nullptr, n, count_}.block_halves()));
    std::fill(halves_.data(), halves_.data() + halves_.size(), uint16_t{0});
  } else {
    floats_ = AlignedBuffer<float>(static_cast<size_t>(blocks * (n + kScanNormRows) * kScanBlock));
    std::fill(floats_.data(), floats_.data() + floats_.size(), 0.0f);
  }
  const HalfScanIndex half_index{halves_.data(), n, count_};
  min_norm_ = std::numeric_limits<double>::infinity();
  for (int64_t i = 0; i < count_; ++i) {
    const int64_t b = i / kScanBlock, lane = i % kScanBlock;
    double n2 = 0, s2 = 0;
    for (int j = 0; j < n; ++j) {
      const double w = projections(j, i);
      n2 += w * w;
      s2 += w * w * inverse_lambda2[j];
    }
    max_norm_ = std::max(max_norm_, std::sqrt(n2));
    max_scaled_norm_ = std::max(max_scaled_norm_, std::sqrt(s2));
    if (n2 > 0) min_norm_ = std::min(min_norm_, std::sqrt(n2));
    const float norm_rows[kScanNormRows] = {static_cast<float>(n2), static_cast<float>(s2),
                                            n2 > 0 ? static_cast<float>(1.0 / std::sqrt(n2)) : 0.0f};
    if (precision_ == ScanPrecision::kFloat16) {
      uint16_t* block = halves_.data() + b * half_index.block_halves();
      for (int j = 0; j < n; ++j) {
        block[j * kScanBlock + lane] = float_to_half(static_cast<float>(projections(j, i) / scales_[j]));
      }
      // the float rows inside the halves' buffer: written as bytes
      auto* norms = reinterpret_cast<unsigned char*>(block + static_cast<int64_t>(n) * kScanBlock);
      for (int r = 0; r < kScanNormRows; ++r) {
        std::memcpy(norms + (r * kScanBlock + lane) * sizeof(float), &norm_rows[r], sizeof(float));
      }
    } else {
      float* block = floats_.data() + b * (n + kScanNormRows) * kScanBlock;
      for (int j = 0; j < n; ++j) block[j * kScanBlock + lane] = projections(j, i);
      for (int r = 0; r < kScanNormRows; ++r) block[(n + r) * kScanBlock + lane] = norm_rows[r];
    }
  }
  if (!std::isfinite(min_norm_)) min_norm_ = 0;
}

int64_t ScanStore::bytes() const noexcept {
  return static_cast<int64_t>(floats_.size() * sizeof(float) + halves_.size() * sizeof(uint16_t));
}

void ScanStore::to_store_units(const double* v, float* out) const {
  for (int j = 0; j < n_; ++j) out[j] = static_cast<float>(scales_.empty() ? v[j] : v[j] * scales_[j]);
}

template <typename Kernel>
void ScanStore::over_blocks(TopK* lists, int n_lists, const Kernel& kernel) const {
  const int64_t blocks = this->blocks();
  if (blocks <= kParallelBlocks || team_size() <= 1) {
    kernel(0, blocks, lists);
    return;
  }
  std::mutex merge_mutex;
  parallel_for(blocks, std::max<int64_t>(1024, blocks / (8 * team_size())), [&](int64_t begin, int64_t end, int) {
    std::vector<TopK> local;
    local.reserve(n_lists);
    for (int l = 0; l < n_lists; ++l) local.emplace_back(lists[l].capacity(), lists[l].ceiling());
    kernel(begin, end, local.data());
    std::lock_guard lock(merge_mutex);
    for (int l = 0; l < n_lists; ++l) lists[l].merge(local[l]);
  });
}

void ScanStore::scan_query(const double* q, const double* q2, unsigned metrics, TopK* lists) const {
  std::vector<float> qf(n_), q2f(n_);
  to_store_units(q, qf.data());
  to_store_units(q2, q2f.data());
  if (precision_ == ScanPrecision::kFloat32) {
    const ScanIndex index{floats_.data(), n_, count_};
    const ScanQuery query{qf.data(), q2f.data()};
    const ScanFunction scan = select_kernels<ScanKernel>().scan;
    over_blocks(lists, kMetrics, [&](int64_t begin, int64_t end, TopK* into) {
      scan(index, query, begin, end, metrics, into);
    });
    return;
  }
  // the half store: the batch scan with the two vectors
  const float* vectors[2] = {qf.data(), q2f.data()};
  const HalfScanIndex index{halves_.data(), n_, count_};
  const BatchScanF16 scan = select_kernels<BatchScanKernels>().f16;
  over_blocks(lists, kMetrics, [&](int64_t begin, int64_t end, TopK* into) {
    ScanTarget targets[kMetrics];
    int n_targets = 0;
    for (int m = 0; m < kMetrics; ++m) {
      if (metrics & (1u << m)) targets[n_targets++] = ScanTarget{m % 2, m, into + m};  // msd, mncs: q; smsd, smcs: q2
    }
    scan(index, vectors, 2, begin, end, targets, n_targets);
  });
}

void ScanStore::scan_vectors(const double* const* vectors, int n_vectors, const ScanTarget* targets, int n_targets,
                             TopK* lists, int n_lists) const {
  std::vector<float> units(static_cast<size_t>(n_vectors) * n_);
  const float* pointers[kMaxScanVectors];
  for (int v = 0; v < n_vectors; ++v) {
    to_store_units(vectors[v], units.data() + v * n_);
    pointers[v] = units.data() + v * n_;
  }
  const BatchScanKernels& kernels = select_kernels<BatchScanKernels>();
  over_blocks(lists, n_lists, [&](int64_t begin, int64_t end, TopK* into) {
    std::vector<ScanTarget> local(targets, targets + n_targets);
    for (ScanTarget& t : local) t.list = into + (t.list - lists);
    if (precision_ == ScanPrecision::kFloat16) {
      kernels.f16(HalfScanIndex{halves_.data(), n_, count_}, pointers, n_vectors, begin, end, local.data(), n_targets);
    } else {
      kernels.f32(ScanIndex{floats_.data(), n_, count_}, pointers, n_vectors, begin, end, local.data(), n_targets);
    }
  });
}

bool ScanStore::in_range(const double* q, const double* q2, double norm, double scaled_norm) const {
  // the keys (|w|^2, 2 q.w and their scaled forms, 1 / |w|) and the query's vectors in
  // the store's units (q_j s_j) far from overflowing float; anything else, a NaN
  // included, is out of range
  const double plain = norm + max_norm_, scaled = scaled_norm + max_scaled_norm_;
  if (!(plain * plain < kWellInFloat && scaled * scaled < kWellInFloat)) return false;
  if (min_norm_ > 0 && !(1.0 / min_norm_ < kWellInFloat)) return false;
  for (int j = 0; j < n_; ++j) {
    const double s = scales_.empty() ? 1.0 : scales_[j];
    if (!(std::abs(q[j] * s) < kWellInFloat && std::abs(q2[j] * s) < kWellInFloat)) return false;
  }
  return true;
}

double ScanStore::key_bound(int metric, double norm, double scaled_norm) const {
  // float rounding of the products and sums (either store), relative...
  const double gamma = (n_ + 8) * 0x1p-22;
  const double plain = norm + max_norm_, scaled = scaled_norm + max_scaled_norm_;
  // ...and absolute, below float's normal range: each operation's own, and the query's
  // units rounded there times the stored values they multiply (|w| in float, at most
  // 2^15 a coordinate in half)
  const double tiny = kFloatTiny * ((n_ + 4) + (scales_.empty() ? std::sqrt(static_cast<double>(n_)) * max_norm_
                                                                 : n_ * 0x1p15));
  double bound = 0;
  switch (metric) {
    case 0: bound = gamma * plain * plain + 2 * tiny + 2 * kFloatTiny; break;
    case 1: bound = gamma * scaled * scaled + 2 * tiny + 2 * kFloatTiny; break;
    case 2: bound = gamma * norm + (min_norm_ > 0 ? tiny / min_norm_ : 0.0) + kFloatTiny; break;
    default: bound = gamma * scaled_norm * max_scaled_norm_ + tiny; break;
  }
  if (precision_ == ScanPrecision::kFloat32) return bound;
  // the halves' own rounding: |w_j - s_j h_j| <= 2^-11 |w_j| + 2^-25 s_j, so by
  // Cauchy-Schwarz |q.(w - s h)| <= 2^-11 |q| |w| + 2^-25 |q| |s| (and so with q / Lambda)
  const double dot = kHalfRounding * norm * max_norm_ + kHalfSubnormal * norm * scale_norm_;
  const double scaled_dot =
      kHalfRounding * scaled_norm * max_scaled_norm_ + kHalfSubnormal * scaled_norm * scaled_scale_norm_;
  switch (metric) {
    case 0: return bound + 2 * dot;
    case 1: return bound + 2 * scaled_dot;
    case 2:  // divided by |w|: the second term is largest for the shortest non-zero sample
      return bound + kHalfRounding * norm + (min_norm_ > 0 ? kHalfSubnormal * norm * scale_norm_ / min_norm_ : 0.0);
    default: return bound + scaled_dot;
  }
}

}  // namespace mlr::detail
