// The seed author's recording layout, read and written: a folder named by its time-stamp
// label holding one cv::FileStorage XML file per sample, data_%04d.xml, beside
// camera_images/camera_image_%04d.png. Every XML file is checked by mlr's own strict
// reader; none is ever handed to cv::FileStorage, which can crash on truncated input.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "mlr/recording.h"

namespace mlr {

/// The keys of a seed-layout sample file, in the order the seed wrote them.
const std::vector<std::string>& seed_keys();

/// Whether folder holds seed-layout sample files (data_<digits>.xml).
bool is_seed_recording(const std::string& folder);

struct SeedImportOptions {
  /// Skip a sample whose file or image is bad and list it in the report; otherwise the
  /// first bad sample is an error and nothing is written.
  bool skip_bad = false;
  /// The dtype of the numeric channels; float64 keeps the files' values exactly.
  std::string dtype = "float64";
  /// The nominal sample rate: the layout keeps no clock, so a sample's time stamp is
  /// data_index / rate_hz seconds from the start (the paper recorded at 1 Hz).
  double rate_hz = 1.0;
  /// The native recording's label; empty: the folder's name.
  std::string label;
};

struct SeedImportReport {
  std::string recording;             ///< the native recording written
  int64_t samples = 0;               ///< samples imported
  std::vector<std::string> skipped;  ///< "file: reason" for each sample left out
};

/// Imports one seed-layout recording folder as a native recording ROOT/<label> with the
/// forklift schema (Schema::forklift, the image size taken from the first image) plus
/// an int64 channel data_index. Samples go in data_index order. Image files are
/// decoded on all threads to check them and stored as they are when they are 8-bit
/// RGB (or gray) PNGs. The recording appears under its label only once complete.
/// Throws FormatError (a bad file, unless skip_bad), IoError, std::invalid_argument
/// (ROOT/<label> exists, bad options).
SeedImportReport import_seed(const std::string& folder, const std::string& root, const SeedImportOptions& options = {},
                             const std::function<void(double)>& progress = {});

/// Writes a recording in the seed layout as DEST/<label>/ and returns that folder. The
/// recording needs the forklift's channels: camera (image), ir (8), pose (3) and
/// command (3); data_index is its data_index channel if it has one, else the sample
/// index. Values are written as doubles (exact); image files are copied byte for byte
/// after their checksums are verified. The folder appears only once complete. Throws
/// std::invalid_argument (missing channels, DEST/<label> exists), FormatError (a
/// damaged image), IoError.
std::string export_seed(const RecordingReader& recording, const std::string& dest,
                        const std::function<void(double)>& progress = {});

}  // namespace mlr
