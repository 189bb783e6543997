// Portable projection kernels: the reference for the vector versions.
#include <algorithm>

#include "kernels/project_kernels.h"

namespace mlr::detail {
namespace {

template <typename T>
void project(const T* x, int64_t d, const float* blocked, int rows, bool centred, int64_t b0, int64_t b1,
             double* sums) {
  for (int64_t b = b0; b < b1; ++b) {
    const int64_t first = b * kProjectBlock;
    const int lanes = static_cast<int>(std::min<int64_t>(kProjectBlock, d - first));
    for (int lane = 0; lane < lanes; ++lane) {
      const double v = x[first + lane];
      for (int r = 0; r < rows; ++r) {
        const double w = blocked[(b * rows + r) * kProjectBlock + lane];
        sums[r] += (centred && r == 0) ? (v - w) * (v - w) : v * w;
      }
    }
  }
}

}  // namespace

const ProjectKernels kProjectScalar = {Isa::kScalar, project<uint8_t>, project<float>};

}  // namespace mlr::detail
