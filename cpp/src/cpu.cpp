// CPU feature detection (cpuid + xgetbv) and the kernel-level cap.
#include "mlr/cpu.h"
#include "mlr/version.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <stdexcept>

#if defined(__x86_64__)
#include <cpuid.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace mlr {
namespace {

#if defined(__x86_64__)
uint64_t xgetbv0() {
  uint32_t lo, hi;
  __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  return (uint64_t{hi} << 32) | lo;
}

// Linux hands out AMX tile state only to processes that ask for it.
bool request_amx_permission() {
  constexpr long kArchReqXcompPerm = 0x1023;
  constexpr long kXfeatureXtiledata = 18;
  return syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) == 0;
}

Isa detect() {
  unsigned a, b, c, d;
  if (!__get_cpuid(1, &a, &b, &c, &d)) return Isa::kScalar;
  const bool fma = c & (1u << 12), osxsave = c & (1u << 27), f16c = c & (1u << 29);
  if (!osxsave) return Isa::kScalar;
  const uint64_t xcr0 = xgetbv0();
  if ((xcr0 & 0x6) != 0x6) return Isa::kScalar;  // the OS saves SSE and AVX state
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return Isa::kScalar;
  const bool avx2 = b & (1u << 5);
  if (!(avx2 && fma && f16c)) return Isa::kScalar;  // every AVX2 CPU has F16C; the half scan needs it
  const bool avx512 = (b & (1u << 16)) && (b & (1u << 17)) && (b & (1u << 30)) &&
                      (b & (1u << 31)) && (c & (1u << 11)) && (xcr0 & 0xE0) == 0xE0;
  if (!avx512) return Isa::kAvx2;
  const bool amx = (d & (1u << 24)) && (d & (1u << 25)) && (xcr0 & 0x60000) == 0x60000;
  if (!amx || !request_amx_permission()) return Isa::kAvx512;
  return Isa::kAmx;
}
#else
Isa detect() { return Isa::kScalar; }
#endif

Isa initial_cap() {
  const char* env = std::getenv("MLR_MAX_ISA");
  if (env == nullptr || *env == '\0') return Isa::kAmx;
  try {
    return parse_isa(env);
  } catch (const std::invalid_argument&) {
    return Isa::kAmx;  // an unknown name in the environment caps nothing
  }
}

std::atomic<int>& cap() {
  static std::atomic<int> value{static_cast<int>(initial_cap())};
  return value;
}

}  // namespace

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return "scalar";
    case Isa::kAvx2: return "avx2";
    case Isa::kAvx512: return "avx512";
    case Isa::kAmx: return "amx";
  }
  return "unknown";
}

Isa parse_isa(const std::string& name) {
  for (Isa isa : {Isa::kScalar, Isa::kAvx2, Isa::kAvx512, Isa::kAmx}) {
    if (name == isa_name(isa)) return isa;
  }
  throw std::invalid_argument("unknown instruction-set level '" + name +
                              "': expected one of scalar, avx2, avx512, amx");
}

Isa detected_isa() {
  static const Isa isa = detect();
  return isa;
}

Isa active_isa() {
  const int capped = cap().load(std::memory_order_relaxed);
  return static_cast<Isa>(std::min(static_cast<int>(detected_isa()), capped));
}

void set_max_isa(Isa isa) { cap().store(static_cast<int>(isa), std::memory_order_relaxed); }

std::vector<Isa> supported_isas() {
  std::vector<Isa> out;
  for (int i = 0; i <= static_cast<int>(detected_isa()); ++i) out.push_back(static_cast<Isa>(i));
  return out;
}

}  // namespace mlr

namespace mlr {
const char* version() noexcept { return MLR_VERSION; }
}  // namespace mlr
