// Memory: all recordings under one root, as rows with provenance, and the matrices
// learning and recognition take: inputs (through a Preprocess) and outputs.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "mlr/preprocess.h"
#include "mlr/recognizer.h"
#include "mlr/recording.h"

namespace mlr {

class Memory {
 public:
  /// Opens every recording folder directly under root (sorted by name; hidden
  /// folders such as the cache are left alone). A folder that is not a readable
  /// recording is listed in skipped(), not an error. With verify_images, every
  /// image is checked now and samples whose image is missing or damaged are left
  /// out (and listed in issues()); otherwise inputs() reports such a sample when it
  /// meets it. Throws IoError if root cannot be read.
  static Memory open(const std::string& root, bool verify_images = false);
  /// The given recording folders, in the order given, as open() takes its folders (one
  /// that is not a readable recording is listed in skipped()). Its root() is empty, and
  /// nothing is cached for it: a cluster's worker reads its own share this way.
  static Memory of(const std::vector<std::string>& recordings, bool verify_images = false);

  const std::string& root() const noexcept { return root_; }
  const std::vector<RecordingReader>& recordings() const noexcept { return recordings_; }
  /// Folders that are not recordings, each "path: reason".
  const std::vector<std::string>& skipped() const noexcept { return skipped_; }
  /// Every recording's issues (and, with verify_images, the samples left out).
  const std::vector<RecordingIssue>& issues() const noexcept { return issues_; }
  /// Rows: the samples of all recordings, in order.
  int64_t size() const noexcept { return static_cast<int64_t>(rows_.size()); }
  /// Where each row came from: recording label, sample index, time stamp.
  std::vector<Provenance> provenance() const;
  /// A checksum of the rows' records (which covers their images' checksums): what a
  /// cache of inputs is keyed by.
  uint32_t checksum() const;

  /// Whether inputs() of this transform are float32 (fused transforms, and numeric
  /// channels that are not uint8) or uint8.
  bool inputs_are_float(const Preprocess& preprocess) const;
  /// Each row's feature vector: size() x preprocess.output_size() values into out,
  /// images decoded on all threads. A part with no channel name reads the recordings'
  /// only image channel (image parts) or only numeric one. Throws
  /// std::invalid_argument if a channel is missing or does not fit the transform,
  /// FormatError naming the first row whose image is missing or damaged.
  void inputs(const Preprocess& preprocess, uint8_t* out,
              const std::function<void(double)>& progress = {}) const;
  void inputs(const Preprocess& preprocess, float* out, const std::function<void(double)>& progress = {}) const;
  /// Rows [first, first + count) only, into count x preprocess.output_size() values (a
  /// cache written a chunk at a time); std::out_of_range where they are not all rows.
  void inputs(const Preprocess& preprocess, int64_t first, int64_t count, uint8_t* out,
              const std::function<void(double)>& progress = {}) const;
  void inputs(const Preprocess& preprocess, int64_t first, int64_t count, float* out,
              const std::function<void(double)>& progress = {}) const;
  /// The named numeric channels of each row, concatenated: size() x (sum of their
  /// sizes) float32 values.
  std::vector<float> outputs(const std::vector<std::string>& channels) const;
  /// Values per row of outputs(channels).
  int64_t output_size(const std::vector<std::string>& channels) const;

 private:
  struct Row {
    int recording;
    int64_t sample;  // the reader's readable-sample position
  };
  template <typename T>
  void fill(const Preprocess& preprocess, int64_t first, int64_t count, T* out,
            const std::function<void(double)>& progress) const;
  std::string resolve(const PreprocessPart& part, bool image) const;
  void add(const std::vector<std::string>& folders, bool verify_images);
  std::string where() const;  // the root, for messages

  std::string root_;
  std::vector<RecordingReader> recordings_;
  std::vector<std::string> skipped_;
  std::vector<RecordingIssue> issues_;
  std::vector<Row> rows_;
};

}  // namespace mlr
