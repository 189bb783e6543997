// An image file's bytes (the PNG a recording stores; any format OpenCV decodes).
#include "fuzz_common.h"
#include "mlr/images.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::expect_clean([&] { (void)mlr::decode_image(std::string(reinterpret_cast<const char*>(data), size), "fuzz"); });
  return 0;
}
