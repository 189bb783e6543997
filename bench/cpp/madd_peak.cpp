// This machine's peak for mlr's integer products on AVX2: vpmaddwd (16 int16 products
// summed in pairs into eight 32-bit lanes) followed by vpaddd, the two instructions
// the exact Gram and the thin int16 kernels spend their time in, from registers alone.
//
// usage: mlr_madd_peak [--threads 1,2] [--repeats 5]
// stdout: one JSON line {"kernel": "avx2 vpmaddwd+vpaddd", "results": [{"threads": ...,
//   "best_macs_per_s": ..., "runs_macs_per_s": [...]}, ...]} (a multiply-add is one int16
//   product; a vpmaddwd does 16)

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <exception>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "thread_list.h"

namespace {

using Clock = std::chrono::steady_clock;
constexpr int64_t kSteps = 50'000'000;  // per thread and run: 12 vpmaddwd a step

// 12 independent accumulators in registers, enough to hide the latency of both
// instructions; `a` is made opaque before every product (an empty asm: no work) so that
// none can be hoisted or shared
__attribute__((target("avx2"))) int32_t Madd(int64_t steps, int16_t seed) {
  __m256i a = _mm256_set1_epi16(seed);
  const __m256i b = _mm256_set1_epi16(static_cast<int16_t>(seed + 1));
  __m256i c0 = _mm256_setzero_si256(), c1 = c0, c2 = c0, c3 = c0, c4 = c0, c5 = c0;
  __m256i c6 = c0, c7 = c0, c8 = c0, c9 = c0, c10 = c0, c11 = c0;
  for (int64_t i = 0; i < steps; ++i) {
#define MLR_STEP(c)            \
  asm volatile("" : "+x"(a)); \
  c = _mm256_add_epi32(c, _mm256_madd_epi16(a, b))
    MLR_STEP(c0); MLR_STEP(c1); MLR_STEP(c2); MLR_STEP(c3); MLR_STEP(c4); MLR_STEP(c5);
    MLR_STEP(c6); MLR_STEP(c7); MLR_STEP(c8); MLR_STEP(c9); MLR_STEP(c10); MLR_STEP(c11);
#undef MLR_STEP
  }
  __m256i sum = _mm256_add_epi32(_mm256_add_epi32(_mm256_add_epi32(c0, c1), _mm256_add_epi32(c2, c3)),
                                 _mm256_add_epi32(_mm256_add_epi32(c4, c5), _mm256_add_epi32(c6, c7)));
  sum = _mm256_add_epi32(sum, _mm256_add_epi32(_mm256_add_epi32(c8, c9), _mm256_add_epi32(c10, c11)));
  return _mm256_extract_epi32(sum, 0);
}

double RunSeconds(int threads, int32_t* sink) {
  std::atomic<int> ready{0};
  std::atomic<bool> go{false};
  std::vector<int32_t> out(static_cast<size_t>(threads));
  std::vector<std::thread> workers;
  for (int w = 0; w < threads; ++w) {
    workers.emplace_back([&, w] {
      ready.fetch_add(1);
      while (!go.load(std::memory_order_acquire)) {
      }
      out[static_cast<size_t>(w)] = Madd(kSteps, static_cast<int16_t>(w + 1));
    });
  }
  while (ready.load() < threads) {
  }
  const auto start = Clock::now();
  go.store(true, std::memory_order_release);
  for (auto& worker : workers) worker.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (int32_t v : out) *sink += v;
  return seconds;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (!__builtin_cpu_supports("avx2")) throw std::runtime_error("this CPU has no AVX2");
    std::vector<int> thread_counts = {1, 2};
    int repeats = 5;
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == "--threads" && i + 1 < argc) {
        thread_counts = ParseThreads(argv[++i]);
      } else if (arg == "--repeats" && i + 1 < argc) {
        repeats = std::stoi(argv[++i]);
        if (repeats < 1) throw std::invalid_argument("--repeats: expected >= 1, got " + std::to_string(repeats));
      } else {
        std::cerr << "usage: " << argv[0] << " [--threads 1,2] [--repeats 5]\n";
        return 2;
      }
    }
    int32_t sink = 0;
    nlohmann::json results = nlohmann::json::array();
    const double macs = 12.0 * 16.0 * static_cast<double>(kSteps);
    for (const int threads : thread_counts) {
      RunSeconds(threads, &sink);  // warm: frequency
      std::vector<double> rates;
      for (int r = 0; r < repeats; ++r) rates.push_back(macs * threads / RunSeconds(threads, &sink));
      results.push_back({{"threads", threads},
                         {"best_macs_per_s", *std::max_element(rates.begin(), rates.end())},
                         {"runs_macs_per_s", rates}});
    }
    nlohmann::json out;
    out["kernel"] = "avx2 vpmaddwd+vpaddd";
    out["repeats"] = repeats;
    out["results"] = results;
    out["checksum"] = sink;
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "mlr_madd_peak: " << error.what() << "\n";
    return 1;
  }
}
