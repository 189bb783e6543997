// A cv::PCA FileStorage XML file, imported as an eigenspace.
#include "fuzz_common.h"
#include "mlr/opencv_pca.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::fresh_scratch();
  const auto path = mlr::fuzz::scratch() / "pca.xml";
  mlr::fuzz::write_file(path, data, size);
  mlr::fuzz::expect_clean([&] { (void)mlr::import_opencv_pca(path.string(), 0); });
  mlr::fuzz::expect_clean([&] { (void)mlr::import_opencv_pca(path.string(), 10); });
  return 0;
}
