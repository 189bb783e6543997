// The one way kernels are chosen: every family lists its kernels per level once,
// here, and select_kernels<Family>() hands out those of the active level, so that
// MLR_MAX_ISA and set_max_isa() govern every kernel alike.
#pragma once

#include <algorithm>
#include <iterator>
#include <tuple>

#include "mlr/cpu.h"

namespace mlr::detail {

// the families (each defined in kernels/<family>_kernels.h; each starts with `Isa isa`)
struct GramU8Kernel;
struct GramF32Kernel;
struct ProjectKernels;
struct ScanKernel;
struct BatchScanKernels;
struct ThinKernels;
struct ThinI16Kernels;
struct ChunkKernels;

// their kernels, each defined in kernels/<family>_<level>.cpp
extern const GramU8Kernel kGramU8Scalar, kGramU8Avx2, kGramU8Avx512, kGramU8Amx;
extern const GramF32Kernel kGramF32Scalar, kGramF32Avx2, kGramF32Avx512;
extern const ProjectKernels kProjectScalar, kProjectAvx2, kProjectAvx512;
extern const ScanKernel kScanScalar, kScanAvx2, kScanAvx512;
extern const BatchScanKernels kBatchScanScalar, kBatchScanAvx2;
extern const ThinKernels kThinScalar, kThinAvx2, kThinAvx512;
extern const ThinI16Kernels kThinI16Scalar, kThinI16Avx2;
extern const ChunkKernels kChunkScalar, kChunkAvx2, kChunkAvx512;

/// One level's kernel of every family.
using KernelLevel = std::tuple<const GramU8Kernel*, const GramF32Kernel*, const ProjectKernels*,
                               const ScanKernel*, const ThinKernels*, const ChunkKernels*,
                               const ThinI16Kernels*, const BatchScanKernels*>;

/// The kernels of each level, indexed by Isa. A family without kernels of its own at
/// a level uses those of the level below. Builds for other CPUs than x86-64 have the
/// scalar level alone.
inline constexpr KernelLevel kKernelLevels[] = {
    {&kGramU8Scalar, &kGramF32Scalar, &kProjectScalar, &kScanScalar, &kThinScalar, &kChunkScalar, &kThinI16Scalar,
     &kBatchScanScalar},
#if defined(__x86_64__)
    {&kGramU8Avx2, &kGramF32Avx2, &kProjectAvx2, &kScanAvx2, &kThinAvx2, &kChunkAvx2, &kThinI16Avx2, &kBatchScanAvx2},
    {&kGramU8Avx512, &kGramF32Avx512, &kProjectAvx512, &kScanAvx512, &kThinAvx512, &kChunkAvx512, &kThinI16Avx2,
     &kBatchScanAvx2},
    // AMX: the uint8 Gram kernel is its own, everything else is AVX-512's. The exact
    // int16 thin products and the batch scan are AVX2's on every level above it
    {&kGramU8Amx, &kGramF32Avx512, &kProjectAvx512, &kScanAvx512, &kThinAvx512, &kChunkAvx512, &kThinI16Avx2,
     &kBatchScanAvx2},
#endif
};

/// The kernels of Family at a level (one this CPU runs: see supported_isas()).
template <typename Family>
const Family& select_kernels(Isa isa) {
  constexpr int kTop = static_cast<int>(std::size(kKernelLevels)) - 1;
  return *std::get<const Family*>(kKernelLevels[std::min(static_cast<int>(isa), kTop)]);
}

/// The kernels of Family at the active level: detected_isa() capped by MLR_MAX_ISA
/// and set_max_isa(). Drivers select once per call and keep the kernels for its
/// length, so that a cap set meanwhile does not mix two levels in one loop.
template <typename Family>
const Family& select_kernels() {
  return select_kernels<Family>(active_isa());
}

}  // namespace mlr::detail
