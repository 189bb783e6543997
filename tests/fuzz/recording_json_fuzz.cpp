// A recording's recording.json, beside an empty journal: opened.
#include "fuzz_common.h"
#include "mlr/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  mlr::fuzz::fresh_scratch();
  const auto dir = mlr::fuzz::scratch() / "r";
  mlr::fuzz::write_file(dir / "recording.json", data, size);
  mlr::fuzz::expect_clean([&] {
    const mlr::RecordingReader r = mlr::RecordingReader::open(dir.string());
    (void)r.check();
  });
  return 0;
}
