// Internal: IEEE 754 binary16 ("half"), the scan's compact storage of coordinates.
// float -> half rounds to nearest, ties to even (as the F16C instruction VCVTPS2PH
// with rounding mode 0); half -> float is exact. Portable, so that a store built on
// any machine holds the same bits.
#pragma once

#include <cstdint>
#include <cstring>

namespace mlr::detail {

/// The largest finite half, 65504.
inline constexpr float kHalfMax = 65504.0f;

inline uint32_t float_bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

inline float bits_float(uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

/// The half nearest to f (ties to even); beyond the range, infinity; NaN stays NaN.
inline uint16_t float_to_half(float f) {
  const uint32_t u = float_bits(f);
  const uint16_t sign = static_cast<uint16_t>((u >> 16) & 0x8000u);
  const uint32_t magnitude = u & 0x7FFFFFFFu;
  if (magnitude >= 0x7F800000u) {  // infinity or NaN (a NaN keeps a mantissa bit)
    return static_cast<uint16_t>(sign | 0x7C00u | (magnitude > 0x7F800000u ? 0x0200u | ((magnitude >> 13) & 0x3FFu) : 0u));
  }
  const int exponent = static_cast<int>(magnitude >> 23) - 127;
  if (exponent >= 16) return static_cast<uint16_t>(sign | 0x7C00u);  // overflows even before rounding
  uint32_t mantissa = (magnitude & 0x7FFFFFu) | (exponent > -127 ? 0x800000u : 0u);  // with its implicit bit
  // the shift that leaves the half's 10 (normal) or fewer (subnormal) mantissa bits
  int shift = exponent >= -14 ? 13 : 13 + (-14 - exponent);
  if (shift > 24) return sign;  // below half the smallest subnormal: rounds to zero
  const uint32_t kept = mantissa >> shift, rest = mantissa & ((1u << shift) - 1), half_way = 1u << (shift - 1);
  uint32_t rounded = kept + ((rest > half_way || (rest == half_way && (kept & 1u))) ? 1u : 0u);
  if (exponent >= -14) {
    // normal: the exponent field above the 10 mantissa bits; a carry out of the
    // mantissa raises the exponent, and past 30 it is infinity
    const uint32_t bits = (static_cast<uint32_t>(exponent + 15) << 10) + (rounded - 0x400u);
    return static_cast<uint16_t>(sign | (bits >= 0x7C00u ? 0x7C00u : bits));
  }
  return static_cast<uint16_t>(sign | rounded);  // subnormal (a carry makes the smallest normal)
}

/// The float equal to half h.
inline float half_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exponent = (h >> 10) & 0x1Fu, mantissa = h & 0x3FFu;
  if (exponent == 0x1F) return bits_float(sign | 0x7F800000u | (mantissa << 13));
  if (exponent != 0) return bits_float(sign | ((exponent + 112) << 23) | (mantissa << 13));
  if (mantissa == 0) return bits_float(sign);
  // subnormal: mantissa * 2^-24, exact in float
  const float value = static_cast<float>(mantissa) * 0x1p-24f;
  return sign ? -value : value;
}

}  // namespace mlr::detail
