// A recording's journal (journal.bin) beside the recording.json of a valid recording
// (fuzz_common.h: two numeric channels and an image, whose PNGs are there too): opened,
// checked and read sample by sample.
#include "fuzz_common.h"
#include "mlr/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = [] {
    mlr::fuzz::fresh_scratch();
    return mlr::fuzz::valid_recording(mlr::fuzz::scratch());
  }();
  mlr::fuzz::write_file(dir / "journal.bin", data, size);
  mlr::fuzz::expect_clean([&] {
    const mlr::RecordingReader r = mlr::RecordingReader::open(dir.string());
    (void)r.check();
    (void)r.numeric("ir");
    (void)r.numeric_bytes("step");
    for (int64_t i = 0; i < r.size(); ++i) {
      (void)r.time_stamp(i);
      mlr::fuzz::expect_clean([&] { (void)r.image("camera", i); });
    }
  });
  return 0;
}
