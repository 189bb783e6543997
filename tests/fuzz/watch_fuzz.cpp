// A watch (MLRWATCH), from bytes.
#include "fuzz_common.h"
#include "mlr/watch.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::expect_clean([&] {
    const mlr::Watch w = mlr::Watch::deserialize(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
    (void)w.value_name(w.values_per_sample() - 1);
  });
  return 0;
}
