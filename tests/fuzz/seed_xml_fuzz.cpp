// A seed-layout sample file (data_0000.xml, cv::FileStorage XML) beside a valid image,
// imported into a memory.
#include "fuzz_common.h"
#include "mlr/images.h"
#include "mlr/seed_layout.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string png = [] {
    const uint8_t pixels[4 * 6 * 3] = {};
    return mlr::encode_png(pixels, 4, 6, 3);
  }();
  mlr::fuzz::fresh_scratch();
  const auto seed = mlr::fuzz::scratch() / "2026-12-20_10-00-00";
  mlr::fuzz::write_file(seed / "data_0000.xml", data, size);
  mlr::fuzz::write_file(seed / "camera_images" / "camera_image_0000.png", reinterpret_cast<const uint8_t*>(png.data()),
                        png.size());
  mlr::fuzz::expect_clean([&] { (void)mlr::import_seed(seed.string(), (mlr::fuzz::scratch() / "memory").string()); });
  return 0;
}
