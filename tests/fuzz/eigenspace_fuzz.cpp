// An eigenspace file (EIGSPACE), from bytes; one that loads projects a query.
#include <vector>

#include "fuzz_common.h"
#include "mlr/samples.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::expect_clean([&] {
    const mlr::Eigenspace e = mlr::Eigenspace::deserialize(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
    std::vector<float> x(static_cast<size_t>(e.n_features()), 1.0f), omega(static_cast<size_t>(e.n_components()));
    e.project(mlr::SampleView<float>{x.data(), 1, e.n_features(), e.n_features()}, omega.data());
  });
  return 0;
}
