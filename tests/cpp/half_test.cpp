// Tests the half-precision conversions (half.h): every half converts to its float and
// back, and float -> half rounds to nearest, ties to even, against exact arithmetic in
// double and, where the CPU has it, the F16C instruction.
#include "half.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "test_data.h"

#if defined(__x86_64__)
#include <cpuid.h>
#include <immintrin.h>
#endif

namespace mlr::detail {
namespace {

// the value of a half by its definition
double half_value(uint16_t h) {
  const int sign = h >> 15, exponent = (h >> 10) & 0x1F, mantissa = h & 0x3FF;
  double v = exponent == 0 ? std::ldexp(mantissa, -24) : std::ldexp(1024 + mantissa, exponent - 25);
  if (exponent == 0x1F) v = mantissa == 0 ? std::numeric_limits<double>::infinity() : std::nan("");
  return sign ? -v : v;
}

// the half nearest to x, ties to the even mantissa, by search over all finite halves
// of x's sign (x finite, |x| within the range)
uint16_t nearest_half(double x) {
  const uint16_t sign = std::signbit(x) ? 0x8000 : 0;
  uint16_t best = sign;
  for (uint32_t m = 0; m < 0x7C00; ++m) {
    const uint16_t h = static_cast<uint16_t>(sign | m);
    const double d = std::abs(half_value(h) - x), db = std::abs(half_value(best) - x);
    if (d < db || (d == db && (h & 1) == 0 && (best & 1) == 1)) best = h;
  }
  // past the largest half by half a step or more: infinity
  if (std::abs(x) >= 65520.0) return static_cast<uint16_t>(sign | 0x7C00);
  return best;
}

TEST(Half, EveryHalfConvertsToItsValueAndBack) {
  for (uint32_t h = 0; h < 0x10000; ++h) {
    const uint16_t half = static_cast<uint16_t>(h);
    const float f = half_to_float(half);
    const double want = half_value(half);
    if (std::isnan(want)) {
      EXPECT_TRUE(std::isnan(f)) << std::hex << h;
      EXPECT_TRUE(std::isnan(half_to_float(float_to_half(f)))) << std::hex << h;
      continue;
    }
    ASSERT_EQ(static_cast<double>(f), want) << std::hex << h;
    ASSERT_EQ(float_to_half(f), half) << std::hex << h;
  }
}

TEST(Half, RoundsToNearestTiesToEven) {
  // halfway points between neighbouring halves, and just either side of them
  for (uint32_t m = 0; m < 0x7BFF; m += 7) {
    const double low = half_value(static_cast<uint16_t>(m)), high = half_value(static_cast<uint16_t>(m + 1));
    const float middle = static_cast<float>((low + high) / 2);  // exact in float
    ASSERT_EQ(static_cast<double>(middle), (low + high) / 2);
    const uint16_t even = (m & 1) ? static_cast<uint16_t>(m + 1) : static_cast<uint16_t>(m);
    EXPECT_EQ(float_to_half(middle), even) << "between " << low << " and " << high;
    EXPECT_EQ(float_to_half(-middle), static_cast<uint16_t>(even | 0x8000));
    EXPECT_EQ(float_to_half(std::nextafter(middle, 0.0f)), m) << "just below " << middle;
    EXPECT_EQ(float_to_half(std::nextafter(middle, 1e9f)), m + 1) << "just above " << middle;
  }
  // overflow, the largest half, underflow to zero and to the smallest subnormal
  EXPECT_EQ(float_to_half(65504.0f), 0x7BFF);
  EXPECT_EQ(float_to_half(65519.0f), 0x7BFF);
  EXPECT_EQ(float_to_half(65520.0f), 0x7C00);
  EXPECT_EQ(float_to_half(1e30f), 0x7C00);
  EXPECT_EQ(float_to_half(-std::numeric_limits<float>::infinity()), 0xFC00);
  EXPECT_EQ(float_to_half(0x1p-25f), 0x0000) << "a tie with zero goes to zero (even)";
  EXPECT_EQ(float_to_half(std::nextafter(0x1p-25f, 1.0f)), 0x0001);
  EXPECT_EQ(float_to_half(0x1p-26f), 0x0000);
  EXPECT_EQ(float_to_half(std::numeric_limits<float>::denorm_min()), 0x0000);
  EXPECT_EQ(float_to_half(-0.0f), 0x8000);
  EXPECT_TRUE(std::isnan(half_to_float(float_to_half(std::nanf("")))));
  // random floats against the search over all halves
  testing::Rng rng(1);
  for (int i = 0; i < 300; ++i) {
    const float f = static_cast<float>(std::ldexp(rng.uniform(-1, 1), static_cast<int>(rng.integer(-26, 16))));
    ASSERT_EQ(float_to_half(f), nearest_half(f)) << f;
  }
}

#if defined(__x86_64__)
// the F16C conversion (what the AVX2 scan widens with) agrees on every bit
__attribute__((target("f16c"))) uint16_t hardware_half(float f) {
  return static_cast<uint16_t>(_cvtss_sh(f, _MM_FROUND_TO_NEAREST_INT));
}

TEST(Half, AgreesWithF16C) {
  unsigned a, b, c, d;
  if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & (1u << 29))) GTEST_SKIP() << "this CPU has no F16C";
  testing::Rng rng(2);
  for (int i = 0; i < 200000; ++i) {
    // exponents from below the subnormals to beyond the range, every mantissa
    const uint32_t exponent = static_cast<uint32_t>(rng.integer(90, 145)), mantissa = static_cast<uint32_t>(rng.integer(0, 0x7FFFFF));
    const float f = bits_float((i & 1 ? 0x80000000u : 0u) | (exponent << 23) | mantissa);
    ASSERT_EQ(float_to_half(f), hardware_half(f)) << std::hexfloat << f;
  }
}
#endif

}  // namespace
}  // namespace mlr::detail
