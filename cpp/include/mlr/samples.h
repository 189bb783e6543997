// Views of sample matrices as the paper lays them out: one sample per column
// (d x t, column-major). A C-order numpy array of shape (t, d) is these bytes.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace mlr {

/// d x t samples of type T, column-major, any distance between columns.
template <typename T>
using SamplesRef =
    Eigen::Ref<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>, 0, Eigen::OuterStride<>>;

using MatrixU8 = Eigen::Matrix<uint8_t, Eigen::Dynamic, Eigen::Dynamic>;

/// A raw view of samples: sample j starts at data + j * stride (elements), and has
/// `features` contiguous values. This is what the kernels take.
template <typename T>
struct SampleView {
  const T* data = nullptr;
  int64_t samples = 0;
  int64_t features = 0;
  int64_t stride = 0;  ///< elements between consecutive samples (>= features)

  const T* sample(int64_t j) const { return data + j * stride; }
  static SampleView from(const SamplesRef<T>& x) {
    return {x.data(), x.cols(), x.rows(), x.outerStride()};
  }
};

}  // namespace mlr
