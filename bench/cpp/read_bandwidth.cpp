// This machine's memory read bandwidth, the ceiling for a scan over stored projections:
// sums a float array with the widest SIMD the compiler targets, on 1..T threads, best of R.
//
// usage: mlr_read_bandwidth [--threads 1,2] [--repeats 5] BYTES [BYTES...]
//   each BYTES is a working set (1073741824 = 1 GiB measures main memory); a small one is
//   summed several times a run (at least 256 MiB read), so it measures the cache it fits in
// stdout: one JSON line {"kernel": "avx512", "results": [{"bytes": ..., "threads": ...,
//   "best_bytes_per_s": ..., "runs_bytes_per_s": [...]}, ...]}

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "thread_list.h"

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kAlignFloats = 128;  // one unrolled step of the widest kernel
constexpr std::size_t kMinBytesPerRun = std::size_t{256} << 20;

#if defined(__AVX512F__)
constexpr const char* kKernel = "avx512";
// 8 independent accumulators keep enough loads in flight to saturate memory
float Sum(const float* p, std::size_t count) {
  __m512 acc[8];
  for (auto& a : acc) a = _mm512_setzero_ps();
  for (std::size_t i = 0; i < count; i += 128) {
    for (int k = 0; k < 8; ++k) acc[k] = _mm512_add_ps(acc[k], _mm512_load_ps(p + i + 16 * k));
  }
  for (int k = 1; k < 8; ++k) acc[0] = _mm512_add_ps(acc[0], acc[k]);
  // lane by lane: GCC 12's _mm512_reduce_add_ps trips -Wuninitialized in its own header
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, acc[0]);
  float total = 0.0f;
  for (float v : lanes) total += v;
  return total;
}
#elif defined(__AVX2__)
constexpr const char* kKernel = "avx2";
float Sum(const float* p, std::size_t count) {
  __m256 acc[8];
  for (auto& a : acc) a = _mm256_setzero_ps();
  for (std::size_t i = 0; i < count; i += 64) {
    for (int k = 0; k < 8; ++k) acc[k] = _mm256_add_ps(acc[k], _mm256_load_ps(p + i + 8 * k));
  }
  for (int k = 1; k < 8; ++k) acc[0] = _mm256_add_ps(acc[0], acc[k]);
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, acc[0]);
  float total = 0.0f;
  for (float v : lanes) total += v;
  return total;
}
#else
constexpr const char* kKernel = "scalar";
float Sum(const float* p, std::size_t count) {
  float acc[8] = {};
  for (std::size_t i = 0; i < count; i += 8) {
    for (int k = 0; k < 8; ++k) acc[k] += p[i + k];
  }
  float total = 0.0f;
  for (float v : acc) total += v;
  return total;
}
#endif

struct AlignedFree {
  void operator()(float* p) const { std::free(p); }
};

// one timed run: `threads` workers each sum their slice `passes` times; the clock starts
// when all of them are waiting at the start line and stops when the last one is done
double RunSeconds(const float* data, std::size_t count, int threads, int passes, float* sink) {
  std::atomic<int> ready{0};
  std::atomic<bool> go{false};
  std::vector<float> partial(static_cast<std::size_t>(threads), 0.0f);
  std::vector<std::thread> workers;
  const std::size_t slice = count / kAlignFloats / static_cast<std::size_t>(threads) * kAlignFloats;
  for (int w = 0; w < threads; ++w) {
    workers.emplace_back([&, w] {
      const float* begin = data + slice * static_cast<std::size_t>(w);
      const std::size_t len = w + 1 == threads ? count - slice * static_cast<std::size_t>(w) : slice;
      ready.fetch_add(1);
      while (!go.load(std::memory_order_acquire)) {
      }
      float total = 0.0f;
      for (int pass = 0; pass < passes; ++pass) {
        // Sum is pure: without this barrier the compiler sums once and reuses the result
        asm volatile("" : : "r"(begin) : "memory");
        total += Sum(begin, len);
      }
      partial[static_cast<std::size_t>(w)] = total;
    });
  }
  while (ready.load() < threads) {
  }
  const auto start = Clock::now();
  go.store(true, std::memory_order_release);
  for (auto& worker : workers) worker.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (float v : partial) *sink += v;  // keeps the sums from being optimised away
  return seconds;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<int> thread_counts = {1, 2};
    int repeats = 5;
    std::vector<std::size_t> sizes;
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == "--threads" && i + 1 < argc) {
        thread_counts = ParseThreads(argv[++i]);
      } else if (arg == "--repeats" && i + 1 < argc) {
        repeats = std::stoi(argv[++i]);
        if (repeats < 1)
          throw std::invalid_argument("--repeats: expected >= 1, got " + std::to_string(repeats));
      } else if (!arg.empty() && arg[0] != '-') {
        const auto bytes = static_cast<std::size_t>(std::stoull(arg));
        const std::size_t min_bytes = kAlignFloats * sizeof(float) * 256;
        if (bytes < min_bytes || bytes > (std::size_t{64} << 30)) {
          throw std::invalid_argument("BYTES: expected " + std::to_string(min_bytes) + " to 64 GiB, got " +
                                      arg);
        }
        sizes.push_back(bytes);
      } else {
        std::cerr << "usage: " << argv[0] << " [--threads 1,2] [--repeats 5] BYTES [BYTES...]\n";
        return 2;
      }
    }
    if (sizes.empty()) sizes.push_back(std::size_t{1} << 30);

    // one buffer for every size, its pages touched by all thread counts' slices up front
    const std::size_t max_floats = *std::max_element(sizes.begin(), sizes.end()) / sizeof(float);
    const std::size_t alloc_floats = (max_floats + kAlignFloats - 1) / kAlignFloats * kAlignFloats;
    std::unique_ptr<float, AlignedFree> buffer(
        static_cast<float*>(std::aligned_alloc(64, alloc_floats * sizeof(float))));
    if (!buffer)
      throw std::runtime_error("could not allocate " + std::to_string(alloc_floats * 4) + " bytes");
    std::fill(buffer.get(), buffer.get() + alloc_floats, 1.0f);

    float sink = 0.0f;
    nlohmann::json results = nlohmann::json::array();
    for (const std::size_t bytes : sizes) {
      const std::size_t count = bytes / sizeof(float) / kAlignFloats * kAlignFloats;
      const std::size_t read_bytes = count * sizeof(float);
      const int passes =
          static_cast<int>(std::max<std::size_t>(1, (kMinBytesPerRun + read_bytes - 1) / read_bytes));
      for (const int threads : thread_counts) {
        RunSeconds(buffer.get(), count, threads, 1, &sink);  // warm: caches, pages, frequency
        std::vector<double> rates;
        for (int r = 0; r < repeats; ++r) {
          const double seconds = RunSeconds(buffer.get(), count, threads, passes, &sink);
          rates.push_back(static_cast<double>(read_bytes) * passes / seconds);
        }
        results.push_back({{"bytes", read_bytes},
                           {"threads", threads},
                           {"passes_per_run", passes},
                           {"best_bytes_per_s", *std::max_element(rates.begin(), rates.end())},
                           {"runs_bytes_per_s", rates}});
      }
    }
    nlohmann::json out;
    out["kernel"] = kKernel;
    out["repeats"] = repeats;
    out["results"] = results;
    out["checksum"] = sink;
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "mlr_read_bandwidth: " << error.what() << "\n";
    return 1;
  }
}
