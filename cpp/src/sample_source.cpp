// The two sample sources: in memory (one chunk) and in a file (read into one buffer).
#include "sample_source.h"

#include <algorithm>
#include <mutex>
#include <vector>

#include "input_file.h"
#include "mlr/error.h"

namespace mlr::detail {
namespace {

class InMemory final : public SampleSource {
 public:
  explicit InMemory(SampleView<uint8_t> x) : x_(x) {
    samples_ = x.samples;
    features_ = x.features;
    chunk_rows_ = std::max<int64_t>(x.samples, 1);
  }
  void for_each_chunk(const std::function<void(SampleView<uint8_t>, int64_t)>& fn) const override { fn(x_, 0); }

 private:
  SampleView<uint8_t> x_;
};

class InFile final : public SampleSource {
 public:
  InFile(const std::string& path, int64_t offset, int64_t t, int64_t d, int64_t rows)
      : file_(path), path_(path), offset_(offset) {
    samples_ = t;
    features_ = d;
    chunk_rows_ = std::min(std::max(kChunkAlign, rows / kChunkAlign * kChunkAlign), std::max<int64_t>(t, 1));
    const auto need = static_cast<uint64_t>(offset) + static_cast<uint64_t>(t) * static_cast<uint64_t>(d);
    if (file_.size() < need) {
      throw FormatError(path, std::to_string(file_.size()) + " bytes, expected at least " + std::to_string(need) +
                                  " (" + std::to_string(t) + " samples of " + std::to_string(d) +
                                  " bytes from byte " + std::to_string(offset) + ")");
    }
    file_.advise_sequential();
  }
  void for_each_chunk(const std::function<void(SampleView<uint8_t>, int64_t)>& fn) const override {
    std::lock_guard<std::mutex> lock(mutex_);  // one buffer: one pass at a time
    buffer_.resize(static_cast<size_t>(chunk_rows_ * features_));
    for (int64_t first = 0; first < samples_; first += chunk_rows_) {
      const int64_t rows = std::min(chunk_rows_, samples_ - first);
      file_.read_at(static_cast<uint64_t>(offset_) + static_cast<uint64_t>(first) * static_cast<uint64_t>(features_),
                    reinterpret_cast<char*>(buffer_.data()), static_cast<size_t>(rows * features_));
      fn(SampleView<uint8_t>{buffer_.data(), rows, features_, features_}, first);
    }
  }

 private:
  InputFile file_;
  std::string path_;
  int64_t offset_;
  mutable std::mutex mutex_;
  mutable std::vector<uint8_t> buffer_;
};

}  // namespace

std::unique_ptr<SampleSource> samples_in_memory(SampleView<uint8_t> x) { return std::make_unique<InMemory>(x); }

std::unique_ptr<SampleSource> samples_in_file(const std::string& path, int64_t offset, int64_t t, int64_t d,
                                              int64_t rows) {
  return std::make_unique<InFile>(path, offset, t, d, rows);
}

}  // namespace mlr::detail
