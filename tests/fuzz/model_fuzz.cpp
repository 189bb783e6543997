// A model file (MLRMODEL: card, eigenspace, memory index, watch), from bytes; a model
// that loads is asked to recognise, so that an inconsistent one would show.
#include <vector>

#include "fuzz_common.h"
#include "mlr/model.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::expect_clean([&] {
    const mlr::Model model = mlr::Model::deserialize(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
    const auto& r = model.recognizer();
    std::vector<float> x(static_cast<size_t>(r.eigenspace().n_features()), 0.5f);
    (void)r.recognize(x.data(), static_cast<int64_t>(x.size()));
  });
  return 0;
}
