// A recording's recording.json and its journal together: the input up to its first NUL
// byte is recording.json (JSON text holds none), the rest journal.bin (empty when there
// is no NUL). Opened, checked, and every channel read: a schema and a journal that
// disagree, or a schema whose sizes overflow, must be errors, not reads past the end.
#include <algorithm>

#include "fuzz_common.h"
#include "mlr/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const uint8_t* end = data + size;
  const uint8_t* nul = std::find(data, end, uint8_t{0});
  mlr::fuzz::fresh_scratch();
  const auto dir = mlr::fuzz::scratch() / "r";
  mlr::fuzz::write_file(dir / "recording.json", data, static_cast<size_t>(nul - data));
  const uint8_t* journal = nul == end ? end : nul + 1;
  mlr::fuzz::write_file(dir / "journal.bin", journal, static_cast<size_t>(end - journal));
  mlr::fuzz::expect_clean([&] {
    const mlr::RecordingReader r = mlr::RecordingReader::open(dir.string());
    (void)r.check();
    for (int64_t i = 0; i < r.size(); ++i) (void)r.time_stamp(i);
    for (const mlr::Channel& c : r.schema().channels()) {
      if (c.is_image()) {
        for (int64_t i = 0; i < std::min<int64_t>(r.size(), 4); ++i) {
          mlr::fuzz::expect_clean([&] { (void)r.image(c.name, i); });
        }
      } else {
        (void)r.numeric(c.name);
        (void)r.numeric_bytes(c.name);
      }
    }
  });
  return 0;
}
