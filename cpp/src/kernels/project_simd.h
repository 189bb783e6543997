// What the vector projection kernels (project_<level>.cpp) share, written once: the
// switch that turns a row count into a template argument. A level's .cpp defines
// MLR_TARGET (its target attribute) and a type Impl with
//   template <int kRows, bool kCentred, typename T> static void rows(x, d, blocked, b0, b1, sums)
// (ProjectKernels' contract for exactly kRows rows), includes this header once, and
// takes its kernels from project_kernels_of<Impl>(level).
#pragma once

#include <cstdint>

#include "kernels/project_kernels.h"

#ifndef MLR_TARGET
#error "define MLR_TARGET, the level's target attribute, before including kernels/project_simd.h"
#endif

namespace mlr::detail {
namespace {  // each level's copy is its own: MLR_TARGET differs between them

static_assert(kProjectRows == 8, "project_fixed_rows lists the row counts 1 to 8");

// one accumulator a row, in registers: the row count must be known at compile time
template <typename Impl, bool kCentred, typename T>
MLR_TARGET void project_fixed_rows(const T* x, int64_t d, const float* blocked, int rows, int64_t b0,
                                   int64_t b1, double* sums) {
  switch (rows) {
    case 1: return Impl::template rows<1, kCentred>(x, d, blocked, b0, b1, sums);
    case 2: return Impl::template rows<2, kCentred>(x, d, blocked, b0, b1, sums);
    case 3: return Impl::template rows<3, kCentred>(x, d, blocked, b0, b1, sums);
    case 4: return Impl::template rows<4, kCentred>(x, d, blocked, b0, b1, sums);
    case 5: return Impl::template rows<5, kCentred>(x, d, blocked, b0, b1, sums);
    case 6: return Impl::template rows<6, kCentred>(x, d, blocked, b0, b1, sums);
    case 7: return Impl::template rows<7, kCentred>(x, d, blocked, b0, b1, sums);
    default: return Impl::template rows<8, kCentred>(x, d, blocked, b0, b1, sums);
  }
}

template <typename Impl, typename T>
MLR_TARGET void project_any_rows(const T* x, int64_t d, const float* blocked, int rows, bool centred,
                                 int64_t b0, int64_t b1, double* sums) {
  if (centred) return project_fixed_rows<Impl, true>(x, d, blocked, rows, b0, b1, sums);
  project_fixed_rows<Impl, false>(x, d, blocked, rows, b0, b1, sums);
}

template <typename Impl>
constexpr ProjectKernels project_kernels_of(Isa isa) {
  return {isa, project_any_rows<Impl, uint8_t>, project_any_rows<Impl, float>};
}

}  // namespace
}  // namespace mlr::detail
