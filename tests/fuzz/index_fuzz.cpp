// A memory index file (RECOGIDX) for the fixed eigenspace, from bytes; one that loads
// recognises a query.
#include "fuzz_common.h"
#include "mlr/recognizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::expect_clean([&] {
    const mlr::Recognizer r = mlr::Recognizer::deserialize(std::string(reinterpret_cast<const char*>(data), size),
                                                           "fuzz", mlr::fuzz::fixed_eigenspace());
    const float x[4] = {1, 2, 3, 4};
    (void)r.recognize(x, 4);
  });
  return 0;
}
