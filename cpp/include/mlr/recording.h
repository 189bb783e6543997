// Recordings: the paper's Memory on disk. A recording is a folder named by its
// time-stamp label holding recording.json (the schema and what recorded it), an
// append-only journal with one checksummed record per sample, and PNG images. A
// writer that is killed at any moment loses no sample whose append() returned.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "mlr/images.h"
#include "mlr/provenance.h"
#include "mlr/sample.h"
#include "mlr/schema.h"

namespace mlr {

/// When a recording forces its data to disk (fsync). Against a crash of the writing
/// process (kill -9, an exception) every policy keeps every acknowledged sample: the
/// data is in the operating system before append() returns. Against power loss or an
/// operating-system crash:
///   kEvery    keeps every acknowledged sample (append waits for the disk);
///   kEveryN   keeps all but at most the last n - 1 acknowledged samples;
///   kOnClose  keeps what was recorded before the last flush() or close().
/// What is kept is always a prefix of the recording: a torn last record is detected by
/// its checksum and removed by repair().
struct Durability {
  enum class Kind { kEvery, kEveryN, kOnClose };
  Kind kind = Kind::kEvery;
  int n = 1;  ///< for kEveryN
  /// "every", "close" or "every:N"; throws std::invalid_argument.
  static Durability parse(const std::string& text);
  std::string to_string() const;
};

/// A recording's metadata (recording.json).
struct RecordingInfo {
  std::string label;    ///< the folder's name: a time-stamp label such as 2026-12-13_10-00-00
  std::string created;  ///< ISO 8601 time of creation
  double rate_hz = 0;   ///< the nominal sample rate, 0 if none
  std::string source;   ///< what recorded it (UTF-8 text, at most 64 KiB)
  Schema schema;
};

/// One sample's values for append(): per channel of the schema, in order, a pointer to
/// its values (numeric: size() values of the dtype, C order; images: height x width x
/// channels uint8 RGB, row-major).
using SampleValues = std::vector<const void*>;

/// Writes one recording. Only one writer may have a recording open (a lock on the
/// journal); readers may open it at the same time and see the samples appended so far.
class RecordingWriter {
 public:
  /// Creates ROOT/label (label empty: the current local time, 2026-12-13_10-00-00;
  /// a suffix _2, _3 ... if taken) with its metadata written and flushed before
  /// anything else. Throws std::invalid_argument (a rate, label or source it cannot
  /// keep: a source is UTF-8 of at most 64 KiB, and recording.json at most the 1 MiB a
  /// reader reads back) or IoError.
  static RecordingWriter create(const std::string& root, const Schema& schema, std::string label = "",
                                double rate_hz = 0, std::string source = "", Durability durability = {});
  RecordingWriter(RecordingWriter&&) noexcept;
  RecordingWriter& operator=(RecordingWriter&&) noexcept;
  ~RecordingWriter();  ///< closes (and flushes) the recording; errors are swallowed here

  /// Appends a sample and returns its index once it is as durable as the policy says.
  /// The time stamp is seconds (NaN: now, since the Unix epoch). Throws
  /// std::invalid_argument (wrong number of channels, NaN or Inf in a float channel)
  /// before anything is written, IoError if the disk fails.
  int64_t append(const SampleValues& values, double time_stamp = std::numeric_limits<double>::quiet_NaN());
  /// Appends a sample given by name: every channel of the schema and nothing else;
  /// images uint8 of the channel's shape (or height x width for one channel); numbers
  /// of any type and shape of the channel's size, converted to its dtype (floats must be
  /// finite, integers whole and in the dtype's range). Throws std::invalid_argument
  /// naming the channel, what it expected and what came, before anything is written.
  int64_t append(const Sample& sample, double time_stamp = std::numeric_limits<double>::quiet_NaN());
  /// append() with each image channel given as the bytes of a PNG file, stored as
  /// they are (one per image channel, in schema order; their values entries are
  /// ignored). Only the PNG header is checked here (size, 8-bit gray or RGB, not
  /// interlaced): the caller vouches that the rest decodes.
  int64_t append_png(const SampleValues& values, const std::vector<std::string_view>& png,
                     double time_stamp = std::numeric_limits<double>::quiet_NaN());
  /// Forces everything appended so far to disk.
  void flush();
  /// Flushes and closes; further appends throw std::logic_error. Idempotent.
  void close();

  /// path() and info() throw std::logic_error on a writer that was moved from.
  const std::string& path() const;
  const RecordingInfo& info() const;
  int64_t size() const noexcept;  ///< samples appended (0 once moved from)
  bool is_open() const noexcept;

 private:
  struct State;
  explicit RecordingWriter(std::unique_ptr<State> state);
  State& state() const;  // throws std::logic_error once moved from
  int64_t append_sample(const SampleValues& values, const std::vector<std::string_view>* png, double time_stamp);
  std::unique_ptr<State> state_;
};

/// Something wrong found in a recording's journal or images.
struct RecordingIssue {
  enum class Kind {
    kTornTail,       ///< bytes after the last complete record (an interrupted append): repair removes them
    kCorruptRecord,  ///< a record that fails its checksum, inside the journal: reported, skipped
    kMissingImage,   ///< a sample's image file is missing
    kDamagedImage,   ///< a sample's image file differs from what was recorded (size or checksum)
    kOrphanFile,     ///< an image or temporary file no acknowledged sample refers to: repair removes it
  };
  Kind kind;
  int64_t sample = -1;       ///< the sample concerned, -1 if none
  uint64_t offset = 0;       ///< journal byte offset (torn tail, corrupt record)
  uint64_t bytes = 0;        ///< bytes concerned
  std::string file;          ///< the file concerned, if any
  std::string message;       ///< a sentence saying what and where
};

const char* issue_kind_name(RecordingIssue::Kind kind);

/// Reads a recording. Opening checks the metadata and the journal's records (their
/// checksums, not the images'); a corrupt record is reported in issues() and skipped,
/// never dropped silently.
class RecordingReader {
 public:
  /// Throws FormatError (not a recording, bad metadata, a foreign journal) or IoError.
  static RecordingReader open(const std::string& path);

  const std::string& path() const noexcept { return path_; }
  const RecordingInfo& info() const noexcept { return info_; }
  const Schema& schema() const noexcept { return info_.schema; }
  /// Readable samples, in order.
  int64_t size() const noexcept { return static_cast<int64_t>(records_.size()); }
  /// What opening found (torn tail, corrupt records); see check() for the images too.
  const std::vector<RecordingIssue>& issues() const noexcept { return issues_; }

  /// The index and time stamp of the i-th readable sample.
  int64_t index(int64_t i) const;
  double time_stamp(int64_t i) const;
  /// The i-th readable record's checksum, which covers its values and its images'
  /// checksums: a fingerprint of the sample.
  uint32_t record_checksum(int64_t i) const;
  /// The values of a numeric channel for every readable sample, converted to double:
  /// size() x channel.size() values, row-major.
  std::vector<double> numeric(const std::string& channel) const;
  /// The same in the channel's own dtype, raw bytes (size() x channel bytes).
  std::vector<uint8_t> numeric_bytes(const std::string& channel) const;
  /// The i-th readable sample's image of an image channel, verified against its
  /// recorded size and checksum: FormatError if it is missing or differs.
  Image image(const std::string& channel, int64_t i) const;
  /// The i-th readable sample's image file, its bytes verified against the recorded
  /// size and checksum (not decoded): FormatError if it is missing or differs.
  std::string image_file(const std::string& channel, int64_t i) const;
  /// The image file's path (it may be checked with image()).
  std::string image_path(const std::string& channel, int64_t i) const;

  /// Everything wrong: the journal's issues plus every image's existence, size and
  /// checksum, and stray files.
  std::vector<RecordingIssue> check() const;

 private:
  friend std::vector<RecordingIssue> repair_recording(const std::string& path);
  struct Record {
    uint64_t offset;
    int64_t index;
    double time_stamp;
  };
  std::string path_;
  RecordingInfo info_;
  std::string journal_;  // the whole journal (records are small)
  std::vector<Record> records_;
  std::vector<RecordingIssue> issues_;
  uint64_t valid_end_ = 0;  // end of the last readable record
  int record_bytes_ = 0;
  std::vector<int> field_offset_;  // per channel: where it lies in a record
};

/// Removes what a crash can leave behind: the torn tail of the journal (truncating it
/// to its last complete record), orphan image files and temporary files. Corrupt
/// records inside the journal and damaged images are reported, not removed. Returns
/// what it removed. Throws FormatError or IoError like RecordingReader::open.
std::vector<RecordingIssue> repair_recording(const std::string& path);

}  // namespace mlr
