// Streaming products with the centred data matrix (see block_products.h). The
// inner loops are the thin and chunk kernels of the active level.
#include "block_products.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <type_traits>
#include <vector>

#include "kernels/chunk_kernels.h"
#include "kernels/thin_kernels.h"
#include "mlr/cpu.h"
#include "parallel_for.h"

namespace mlr::detail {

namespace {

constexpr int64_t kFeatureBlock = 512;
constexpr int kGroup = kThinGroup;

// the thin kernel for the sample type
auto times_of(const ThinKernels& k, const uint8_t*) { return k.times_u8; }
auto times_of(const ThinKernels& k, const float*) { return k.times_f32; }
auto transpose_times_of(const ThinKernels& k, const uint8_t*) { return k.transpose_times_u8; }
auto transpose_times_of(const ThinKernels& k, const float*) { return k.transpose_times_f32; }

// Features [begin, end) of every sample, as the kernels want them: n (the length
// rounded up to 8) values a sample. Read in place, except the last, ragged block,
// which is copied into zero-padded rows.
template <typename T>
struct FeatureBlock {
  FeatureBlock(SampleView<T> x, int64_t begin, int64_t end)
      : len(end - begin), n((len + 7) / 8 * 8), base(x.data + begin), stride(x.stride) {
    if (n == len) return;
    padded.assign(x.samples * n, T{});
    for (int64_t j = 0; j < x.samples; ++j) std::memcpy(padded.data() + j * n, x.sample(j) + begin, len * sizeof(T));
    base = padded.data();
    stride = n;
  }
  int64_t len, n;
  const T* base;
  int64_t stride;
  std::vector<T> padded;
};

}  // namespace

template <typename T>
Eigen::MatrixXd centred_times(SampleView<T> x, const Eigen::MatrixXd& w, Eigen::VectorXd& mean,
                              const Progress& progress) {
  const int64_t t = x.samples, d = x.features, l = w.cols();
  const bool mean_known = mean.size() == d;
  const auto times = times_of(select_kernels<ThinKernels>(), x.data);
  if (!mean_known) mean.resize(d);
  const Eigen::VectorXd w_sum = w.colwise().sum().transpose();
  // weights in groups of kGroup columns, row-major, zero padded
  const int64_t groups = (l + kGroup - 1) / kGroup;
  std::vector<double> wg(groups * t * kGroup, 0.0);
  for (int64_t g = 0; g < groups; ++g) {
    for (int64_t j = 0; j < t; ++j) {
      for (int c = 0; c < kGroup && g * kGroup + c < l; ++c) wg[(g * t + j) * kGroup + c] = w(j, g * kGroup + c);
    }
  }
  Eigen::MatrixXd y(d, l);
  std::atomic<int64_t> done{0};
  parallel_for(d, kFeatureBlock, [&](int64_t begin, int64_t end, int thread) {
    const FeatureBlock<T> block(x, begin, end);
    const int64_t len = block.len, n = block.n;
    // centre by the mean when it is known, else by a constant: the exact mean's
    // share is added afterwards from sum_j w_jc
    std::vector<double> offset(n, 0.0), sums;
    if (mean_known) {
      for (int64_t p = 0; p < len; ++p) offset[p] = mean[begin + p];
    } else {
      sums.resize(n);
      std::fill(offset.begin(), offset.end(), std::is_same_v<T, uint8_t> ? 128.0 : 0.0);
    }
    std::vector<double> acc(kGroup * n);
    for (int64_t g = 0; g < groups; ++g) {
      std::fill(acc.begin(), acc.end(), 0.0);
      times(block.base, block.stride, t, n, offset.data(), wg.data() + g * t * kGroup, acc.data(),
            g == 0 && !mean_known ? sums.data() : nullptr);
      if (g == 0 && !mean_known) {
        for (int64_t p = 0; p < len; ++p) mean[begin + p] = sums[p] / static_cast<double>(t);
      }
      for (int c = 0; c < kGroup && g * kGroup + c < l; ++c) {
        const int64_t col = g * kGroup + c;
        for (int64_t p = 0; p < len; ++p) {
          y(begin + p, col) = acc[c * n + p] + (offset[p] - mean[begin + p]) * w_sum[col];
        }
      }
    }
    const int64_t finished = done.fetch_add(len) + len;
    if (thread == 0) progress.report(static_cast<double>(finished) / static_cast<double>(d));
  });
  return y;
}

template <typename T>
Eigen::MatrixXd centred_transpose_times(SampleView<T> x, const Eigen::VectorXd& mean,
                                        const Eigen::MatrixXd& q, const Progress& progress) {
  const int64_t t = x.samples, d = x.features, l = q.cols();
  const int64_t groups = (l + kGroup - 1) / kGroup;
  const auto transpose_times = transpose_times_of(select_kernels<ThinKernels>(), x.data);
  // Partial sums per fixed segment of feature blocks, each summed in block order and
  // the segments in segment order: the same bits whatever the thread count.
  const int64_t blocks = (d + kFeatureBlock - 1) / kFeatureBlock;
  const int64_t per_segment_bytes = groups * t * kGroup * static_cast<int64_t>(sizeof(double));
  const int64_t segments = std::clamp<int64_t>((int64_t{256} << 20) / std::max<int64_t>(per_segment_bytes, 1), 1,
                                               std::min<int64_t>(blocks, 64));
  const int64_t blocks_per_segment = (blocks + segments - 1) / segments;
  std::vector<std::vector<double>> partial(segments);
  std::atomic<int64_t> done{0};
  parallel_for(segments, 1, [&](int64_t segment, int64_t, int thread) {
    std::vector<double>& z = partial[segment];
    z.assign(groups * t * kGroup, 0.0);
    for (int64_t block = segment * blocks_per_segment;
         block < std::min(blocks, (segment + 1) * blocks_per_segment); ++block) {
      const int64_t begin = block * kFeatureBlock, end = std::min(d, begin + kFeatureBlock);
      const FeatureBlock<T> features(x, begin, end);
      const int64_t len = features.len, n = features.n;
      std::vector<double> mu(n, 0.0), qg(kGroup * n, 0.0);
      for (int64_t p = 0; p < len; ++p) mu[p] = mean[begin + p];
      for (int64_t g = 0; g < groups; ++g) {
        std::fill(qg.begin(), qg.end(), 0.0);
        for (int c = 0; c < kGroup && g * kGroup + c < l; ++c) {
          for (int64_t p = 0; p < len; ++p) qg[c * n + p] = q(begin + p, g * kGroup + c);
        }
        transpose_times(features.base, features.stride, t, n, mu.data(), qg.data(), z.data() + g * t * kGroup);
      }
      const int64_t finished = done.fetch_add(len) + len;
      if (thread == 0) progress.report(static_cast<double>(finished) / static_cast<double>(d));
    }
  });
  Eigen::MatrixXd z = Eigen::MatrixXd::Zero(t, l);
  for (const auto& part : partial) {
    for (int64_t g = 0; g < groups; ++g) {
      for (int64_t j = 0; j < t; ++j) {
        for (int c = 0; c < kGroup && g * kGroup + c < l; ++c) z(j, g * kGroup + c) += part[(g * t + j) * kGroup + c];
      }
    }
  }
  return z;
}

template Eigen::MatrixXd centred_times(SampleView<uint8_t>, const Eigen::MatrixXd&, Eigen::VectorXd&,
                                       const Progress&);
template Eigen::MatrixXd centred_times(SampleView<float>, const Eigen::MatrixXd&, Eigen::VectorXd&,
                                       const Progress&);
template Eigen::MatrixXd centred_transpose_times(SampleView<uint8_t>, const Eigen::VectorXd&,
                                                 const Eigen::MatrixXd&, const Progress&);
template Eigen::MatrixXd centred_transpose_times(SampleView<float>, const Eigen::VectorXd&,
                                                 const Eigen::MatrixXd&, const Progress&);

}  // namespace mlr::detail

namespace mlr::detail {
namespace {

constexpr int64_t kChunk = 2048;

// the centring loop for the sample type
auto centre_of(const ChunkKernels& k, const uint8_t*) { return k.centre_u8; }
auto centre_of(const ChunkKernels& k, const float*) { return k.centre_f32; }

template <typename T>
void project_chunked(const T* x, const float* mean, const float* components, int64_t d, int64_t n,
                     double* out) {
  const ChunkKernels& kernels = select_kernels<ChunkKernels>();
  const auto centre = centre_of(kernels, x);
  double buffer[kChunk];
  for (int64_t k = 0; k < n; ++k) out[k] = 0;
  for (int64_t p0 = 0; p0 < d; p0 += kChunk) {
    const int64_t len = std::min(kChunk, d - p0);
    centre(x + p0, mean + p0, len, buffer);
    for (int64_t k = 0; k < n; ++k) out[k] += kernels.dot_mixed(buffer, components + k * d + p0, len);
  }
}

template <typename T>
double residual_squared_range(const T* x, const float* mean, const float* components, int64_t d, int64_t n,
                              const double* omega, int64_t p0, int64_t p1) {
  const ChunkKernels& kernels = select_kernels<ChunkKernels>();
  const auto centre = centre_of(kernels, x);
  double buffer[kChunk];
  double sum = 0;
  for (int64_t c0 = p0; c0 < p1; c0 += kChunk) {
    const int64_t len = std::min(kChunk, p1 - c0);
    centre(x + c0, mean + c0, len, buffer);
    for (int64_t k = 0; k < n; ++k) kernels.axpy_mixed(-omega[k], components + k * d + c0, buffer, len);
    sum += kernels.dot(buffer, buffer, len);
  }
  return sum;
}

}  // namespace

void project_one(const uint8_t* x, const float* mean, const float* components, int64_t d,
                 int64_t n, double* out) {
  project_chunked(x, mean, components, d, n, out);
}
void project_one(const float* x, const float* mean, const float* components, int64_t d,
                 int64_t n, double* out) {
  project_chunked(x, mean, components, d, n, out);
}
double residual_one(const uint8_t* x, const float* mean, const float* components, int64_t d,
                    int64_t n, const double* omega) {
  return std::sqrt(residual_squared_range(x, mean, components, d, n, omega, 0, d));
}
double residual_one(const float* x, const float* mean, const float* components, int64_t d,
                    int64_t n, const double* omega) {
  return std::sqrt(residual_squared_range(x, mean, components, d, n, omega, 0, d));
}
double residual_squared(const uint8_t* x, const float* mean, const float* components, int64_t d, int64_t n,
                        const double* omega, int64_t p0, int64_t p1) {
  return residual_squared_range(x, mean, components, d, n, omega, p0, p1);
}
double residual_squared(const float* x, const float* mean, const float* components, int64_t d, int64_t n,
                        const double* omega, int64_t p0, int64_t p1) {
  return residual_squared_range(x, mean, components, d, n, omega, p0, p1);
}

}  // namespace mlr::detail
