// Tests the instruction-set levels (cpu.h) that every kernel test loops over: names,
// the list of supported levels, and the cap that set_max_isa() puts on them.
#include "mlr/cpu.h"

#include <gtest/gtest.h>

#include <stdexcept>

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

}  // namespace
}  // namespace mlr
