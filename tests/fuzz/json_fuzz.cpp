// The JSON texts mlr reads: a recording's schema and a model's preprocessing.
#include "fuzz_common.h"
#include "mlr/schema.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  mlr::fuzz::expect_clean([&] { (void)mlr::Schema::from_json(text).to_json(); });
  mlr::fuzz::expect_clean([&] { (void)mlr::Preprocess::from_json(text).to_json(); });
  return 0;
}
