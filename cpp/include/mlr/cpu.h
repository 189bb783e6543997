// Which instruction sets mlr's kernels use on this CPU. Kernels are chosen at run
// time, so one build runs everywhere and uses AMX or AVX-512 where they exist.
#pragma once

#include <string>
#include <vector>

namespace mlr {

/// Kernel levels, slowest to fastest. Each level implies the ones before it.
enum class Isa { kScalar = 0, kAvx2 = 1, kAvx512 = 2, kAmx = 3 };

/// Name of a level: "scalar", "avx2", "avx512" (F, BW, VNNI), "amx" (AMX-INT8).
const char* isa_name(Isa isa);

/// Parses a level name; throws std::invalid_argument naming the valid ones.
Isa parse_isa(const std::string& name);

/// The best level this CPU (and OS) supports.
Isa detected_isa();

/// The level kernels use now: min(detected_isa(), the cap set by set_max_isa()).
Isa active_isa();

/// Caps the level every kernel may use (for tests and benchmarks); the environment
/// variable MLR_MAX_ISA sets the initial cap.
void set_max_isa(Isa isa);

/// All levels this machine can run, slowest first.
std::vector<Isa> supported_isas();

}  // namespace mlr
