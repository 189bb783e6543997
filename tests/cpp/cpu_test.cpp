// Tests the instruction-set levels (cpu.h) that every kernel test loops over: names,
// the list of supported levels, and the cap that set_max_isa() puts on them and,
// through select_kernels() (kernels/dispatch.h), on every kernel family.
#include "mlr/cpu.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>
#include <tuple>
#include <type_traits>

#include "kernels/batch_scan_kernels.h"
#include "kernels/chunk_kernels.h"
#include "kernels/dispatch.h"
#include "kernels/gram_kernels.h"
#include "kernels/project_kernels.h"
#include "kernels/scan_kernels.h"
#include "kernels/thin_i16_kernels.h"
#include "kernels/thin_kernels.h"
#include "mlr/version.h"
#include "test_data.h"

namespace mlr {
namespace {

// names and parse_isa are inverses; an unknown name lists the valid ones
TEST(Cpu, NamesRoundTrip) {
  for (Isa isa : {Isa::kScalar, Isa::kAvx2, Isa::kAvx512, Isa::kAmx})
    EXPECT_EQ(parse_isa(isa_name(isa)), isa);
  EXPECT_STREQ(isa_name(Isa::kAvx512), "avx512");
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>(
      [] { parse_isa("sse9"); },
      "unknown instruction-set level 'sse9': expected one of scalar, avx2, avx512, amx"));
}

// the supported levels run from scalar up to the detected one, without gaps
TEST(Cpu, SupportedLevelsAreContiguous) {
  const std::vector<Isa> levels = supported_isas();
  ASSERT_FALSE(levels.empty());
  for (size_t i = 0; i < levels.size(); ++i) EXPECT_EQ(static_cast<int>(levels[i]), static_cast<int>(i));
  EXPECT_EQ(levels.back(), detected_isa());
  std::string names;
  for (Isa isa : levels) names += std::string(isa_name(isa)) + " ";
  RecordProperty("supported_isas", names);
}

// the cap lowers the active level and lifts again; it never raises it above the CPU's
TEST(Cpu, CapLimitsTheActiveLevel) {
  const Isa before = active_isa();
  for (Isa isa : supported_isas()) {
    testing::ScopedIsa cap(isa);
    EXPECT_EQ(active_isa(), isa);
  }
  EXPECT_EQ(active_isa(), before);
  {
    testing::ScopedIsa cap(Isa::kAmx);
    EXPECT_EQ(active_isa(), detected_isa());
  }
  EXPECT_STREQ(version(), MLR_VERSION);
}

// the level of the kernels each family hands out now, one entry a family of the table
std::vector<Isa> selected_levels() {
  std::vector<Isa> levels;
  std::apply(
      [&](auto*... family) {
        (levels.push_back(detail::select_kernels<std::remove_cvref_t<decltype(*family)>>().isa), ...);
      },
      detail::KernelLevel{});
  return levels;
}

// the cap (MLR_MAX_ISA, set_max_isa) governs every kernel family: capped at scalar,
// each hands out its scalar kernels; capped at a level, none hands out a higher one,
// and each one its own kernels of that level where it has them (AMX: the Gram alone;
// the exact int16 thin products and the batch scan stop at AVX2)
TEST(Cpu, CapGovernsEveryKernelFamily) {
  {
    testing::ScopedIsa cap(Isa::kScalar);
    EXPECT_EQ(&detail::select_kernels<detail::GramU8Kernel>(), &detail::kGramU8Scalar);
    EXPECT_EQ(&detail::select_kernels<detail::GramF32Kernel>(), &detail::kGramF32Scalar);
    EXPECT_EQ(&detail::select_kernels<detail::ProjectKernels>(), &detail::kProjectScalar);
    EXPECT_EQ(&detail::select_kernels<detail::ScanKernel>(), &detail::kScanScalar);
    EXPECT_EQ(&detail::select_kernels<detail::ThinKernels>(), &detail::kThinScalar);
    EXPECT_EQ(&detail::select_kernels<detail::ChunkKernels>(), &detail::kChunkScalar);
    EXPECT_EQ(&detail::select_kernels<detail::ThinI16Kernels>(), &detail::kThinI16Scalar);
    EXPECT_EQ(&detail::select_kernels<detail::BatchScanKernels>(), &detail::kBatchScanScalar);
    const std::vector<Isa> levels = selected_levels();
    EXPECT_EQ(levels.size(), std::tuple_size_v<detail::KernelLevel>);
    for (size_t f = 0; f < levels.size(); ++f) EXPECT_EQ(levels[f], Isa::kScalar) << "family " << f;
  }
  for (Isa isa : supported_isas()) {
    testing::ScopedIsa cap(isa);
    const std::vector<Isa> levels = selected_levels();
    constexpr size_t kThinI16 = 6, kBatchScan = 7;  // their places in detail::KernelLevel: both stop at AVX2
    static_assert(std::is_same_v<std::tuple_element_t<kThinI16, detail::KernelLevel>, const detail::ThinI16Kernels*>);
    static_assert(std::is_same_v<std::tuple_element_t<kBatchScan, detail::KernelLevel>, const detail::BatchScanKernels*>);
    for (size_t f = 0; f < levels.size(); ++f) {
      const Isa expected = (f == kThinI16 || f == kBatchScan) ? std::min(isa, Isa::kAvx2)
                                                              : (isa == Isa::kAmx && f != 0 ? Isa::kAvx512 : isa);
      EXPECT_EQ(levels[f], expected)
          << "family " << f << " capped at " << isa_name(isa);
    }
  }
}

}  // namespace
}  // namespace mlr
