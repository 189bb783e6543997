// Internal: uint8 samples seen as consecutive chunks of rows, so that a pass over them
// needs only one chunk in memory: the samples read in place (one chunk), or a file
// larger than memory read a chunk at a time into one buffer (out-of-core learning).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "mlr/samples.h"

namespace mlr::detail {

/// Every chunk but the last holds a multiple of this many rows (the products pair
/// samples, and take them this many at a time).
inline constexpr int64_t kChunkAlign = 256;

class SampleSource {
 public:
  virtual ~SampleSource() = default;
  int64_t samples() const noexcept { return samples_; }
  int64_t features() const noexcept { return features_; }
  /// Rows of a chunk (all of them for samples in memory).
  int64_t chunk_rows() const noexcept { return chunk_rows_; }
  int64_t chunks() const noexcept { return (samples_ + chunk_rows_ - 1) / chunk_rows_; }
  /// Calls fn(chunk, first row) for the chunks in order, on the calling thread; the
  /// chunk's rows are valid until fn returns. Throws what reading throws.
  virtual void for_each_chunk(const std::function<void(SampleView<uint8_t> chunk, int64_t first)>& fn) const = 0;

 protected:
  int64_t samples_ = 0, features_ = 0, chunk_rows_ = 1;
};

/// The samples themselves, one chunk (they must outlive the source).
std::unique_ptr<SampleSource> samples_in_memory(SampleView<uint8_t> x);

/// t samples of d bytes, row after row, from byte `offset` of the file at `path`, read
/// `rows` at a time (rounded down to a multiple of kChunkAlign, at least that) into
/// one buffer. Throws IoError if the file cannot be read, FormatError if it is shorter
/// than offset + t d bytes (now, or when a pass reads it).
std::unique_ptr<SampleSource> samples_in_file(const std::string& path, int64_t offset, int64_t t, int64_t d,
                                              int64_t rows);

}  // namespace mlr::detail
