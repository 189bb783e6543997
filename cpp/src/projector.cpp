// Projector: the blocked copy of the eigenspace and the segmented, deterministic sum.
#include "projector.h"

#include <algorithm>
#include <cmath>

#include "block_products.h"
#include "kernels/project_kernels.h"
#include "parallel_for.h"

namespace mlr::detail {
namespace {

// features per segment: each segment's partial sums are added in segment order, so
// the result does not depend on which thread computed what
constexpr int64_t kSegmentBlocks = 2048;
// below this many row-features a query runs on its caller's thread alone
constexpr int64_t kParallelWork = int64_t{1} << 19;

}  // namespace

Projector::Projector(const Eigenspace& e) : eigenspace_(&e), d_(e.n_features()), n_(e.n_components()) {
  blocks_ = (d_ + kProjectBlock - 1) / kProjectBlock;
  segments_ = (blocks_ + kSegmentBlocks - 1) / kSegmentBlocks;
  // pass 0 holds the mean and up to kProjectRows - 1 components, later passes the rest
  int first = 0;
  int64_t offset = 0;
  while (passes_.empty() || first < n_) {
    const int mean_row = passes_.empty() ? 1 : 0;
    const int rows = static_cast<int>(std::min<int64_t>(kProjectRows, n_ - first + mean_row));
    passes_.push_back(Pass{rows, offset, first});
    first += rows - mean_row;
    offset += blocks_ * rows * kProjectBlock;
  }
  blocked_.assign(offset, 0.0f);
  const Eigen::MatrixXf& nu = e.components();
  const Eigen::VectorXf& mu = e.mean();
  for (size_t p = 0; p < passes_.size(); ++p) {
    const Pass& pass = passes_[p];
    for (int r = 0; r < pass.rows; ++r) {
      const bool mean_row = p == 0 && r == 0;
      const int component = pass.first_component + r - (p == 0 ? 1 : 0);
      for (int64_t i = 0; i < d_; ++i) {
        const int64_t b = i / kProjectBlock, lane = i % kProjectBlock;
        blocked_[pass.offset + (b * pass.rows + r) * kProjectBlock + lane] = mean_row ? mu[i] : nu(i, component);
      }
    }
  }
  components_dot_mean_.assign(n_, 0.0);
  for (int64_t k = 0; k < n_; ++k) {
    double s = 0;
    for (int64_t i = 0; i < d_; ++i) s += static_cast<double>(nu(i, k)) * mu[i];
    components_dot_mean_[k] = s;
  }
}

template <typename T>
void Projector::project_one(const T* x, float* omega, float* residual, bool parallel) const {
  const ProjectKernels& kernels = select_kernels<ProjectKernels>();
  int stride = 0;  // sums of one segment: one per row of each pass
  for (const Pass& pass : passes_) stride += pass.rows;
  std::vector<double> partial(segments_ * stride, 0.0);
  auto segment = [&](int64_t s) {
    const int64_t b0 = s * kSegmentBlocks, b1 = std::min(blocks_, b0 + kSegmentBlocks);
    double* sums = partial.data() + s * stride;
    for (size_t p = 0; p < passes_.size(); ++p) {
      const Pass& pass = passes_[p];
      const float* blocked = blocked_.data() + pass.offset;
      if constexpr (std::is_same_v<T, uint8_t>) {
        kernels.u8(x, d_, blocked, pass.rows, p == 0, b0, b1, sums);
      } else {
        kernels.f32(x, d_, blocked, pass.rows, p == 0, b0, b1, sums);
      }
      sums += pass.rows;
    }
  };
  if (parallel && segments_ > 1 && d_ * static_cast<int64_t>(stride) >= kParallelWork) {
    parallel_for(segments_, 1, [&](int64_t begin, int64_t end, int) {
      for (int64_t s = begin; s < end; ++s) segment(s);
    });
  } else {
    for (int64_t s = 0; s < segments_; ++s) segment(s);
  }
  std::vector<double> total(stride, 0.0);
  for (int64_t s = 0; s < segments_; ++s) {
    for (int i = 0; i < stride; ++i) total[i] += partial[s * stride + i];
  }
  // pass 0: [|x - mu|^2, x . nu_0, ...], then [x . nu_k, ...] for the others
  double omega2 = 0, cross = 0;  // cross: sum |omega_k| |x . nu_k|, for the rounding bound
  std::vector<double> w(n_);
  int at = 0;
  for (size_t p = 0; p < passes_.size(); ++p) {
    const Pass& pass = passes_[p];
    for (int r = (p == 0 ? 1 : 0); r < pass.rows; ++r) {
      const int component = pass.first_component + r - (p == 0 ? 1 : 0);
      w[component] = total[at + r] - components_dot_mean_[component];
      omega[component] = static_cast<float>(w[component]);
      omega2 += w[component] * w[component];
      cross += std::abs(w[component]) * std::abs(total[at + r]);
    }
    at += pass.rows;
  }
  if (residual == nullptr) return;
  // |x - mu|^2 and each x . nu_k carry float rounding of about 1e-6 of their size
  // (sums of 64 products a lane, then double); when that bound is not well below
  // the difference, a second pass computes the residual exactly
  const double centred2 = total[0], residual2 = centred2 - omega2;
  const double rounding = 1e-6 * (centred2 + 2 * cross);
  if (residual2 >= 100 * rounding) {
    *residual = static_cast<float>(std::sqrt(residual2));
    return;
  }
  std::vector<double> part(segments_, 0.0);
  const int64_t features = kSegmentBlocks * kProjectBlock;
  auto exact = [&](int64_t s) {
    part[s] = residual_squared(x, eigenspace_->mean().data(), eigenspace_->components().data(), d_, n_, w.data(),
                               s * features, std::min(d_, (s + 1) * features));
  };
  if (parallel && segments_ > 1 && d_ * n_ >= kParallelWork) {
    parallel_for(segments_, 1, [&](int64_t begin, int64_t end, int) {
      for (int64_t s = begin; s < end; ++s) exact(s);
    });
  } else {
    for (int64_t s = 0; s < segments_; ++s) exact(s);
  }
  double sum = 0;
  for (double v : part) sum += v;
  *residual = static_cast<float>(std::sqrt(sum));
}

void Projector::project(const uint8_t* x, float* omega, float* residual) const {
  project_one(x, omega, residual, true);
}

void Projector::project(const float* x, float* omega, float* residual) const {
  project_one(x, omega, residual, true);
}

template <typename T>
void Projector::project(SampleView<T> x, float* omega, float* residuals) const {
  parallel_for(x.samples, 1, [&](int64_t begin, int64_t end, int) {
    for (int64_t j = begin; j < end; ++j) {
      project_one(x.sample(j), omega + j * n_, residuals ? residuals + j : nullptr, false);
    }
  });
}

template void Projector::project(SampleView<uint8_t>, float*, float*) const;
template void Projector::project(SampleView<float>, float*, float*) const;

}  // namespace mlr::detail
