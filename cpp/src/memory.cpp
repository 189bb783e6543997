// Memory: opening a root of recordings and building input and output matrices,
// decoding images on all threads; the first bad row in order is the one reported.
#include "mlr/memory.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "crc32c.h"
#include "mlr/error.h"
#include "parallel_for.h"

namespace fs = std::filesystem;

namespace mlr {

Memory Memory::open(const std::string& root, bool verify_images) {
  Memory m;
  m.root_ = root;
  std::error_code error;
  if (!fs::is_directory(root, error)) throw IoError(root, "open the memory folder", error ? error.value() : ENOTDIR);
  std::vector<std::string> folders;
  for (fs::directory_iterator it(root, error), end; !error && it != end; it.increment(error)) {
    std::error_code gone;  // a folder renamed or removed meanwhile (an import's staging) is skipped
    const std::string name = it->path().filename().string();
    if (!name.empty() && name[0] != '.' && it->is_directory(gone) && !gone) folders.push_back(it->path().string());
  }
  if (error) throw IoError(root, "list", error.value());
  std::sort(folders.begin(), folders.end());
  m.add(folders, verify_images);
  return m;
}

std::string Memory::where() const { return root_.empty() ? "the list of recordings" : root_; }

Memory Memory::of(const std::vector<std::string>& recordings, bool verify_images) {
  Memory m;
  m.add(recordings, verify_images);
  return m;
}

void Memory::add(const std::vector<std::string>& folders, bool verify_images) {
  for (const std::string& folder : folders) {
    try {
      recordings_.push_back(RecordingReader::open(folder));
    } catch (const std::exception& e) {
      skipped_.push_back(e.what());
    }
  }
  for (size_t r = 0; r < recordings_.size(); ++r) {
    const RecordingReader& rec = recordings_[r];
    std::vector<bool> bad(rec.size(), false);
    for (const RecordingIssue& issue : verify_images ? rec.check() : rec.issues()) {
      issues_.push_back(issue);
      if (issue.kind == RecordingIssue::Kind::kMissingImage || issue.kind == RecordingIssue::Kind::kDamagedImage) {
        for (int64_t i = 0; i < rec.size(); ++i) {
          if (rec.index(i) == issue.sample) bad[i] = true;
        }
      }
    }
    for (int64_t i = 0; i < rec.size(); ++i) {
      if (!bad[i]) rows_.push_back(Row{static_cast<int>(r), i});
    }
  }
}

std::vector<Provenance> Memory::provenance() const {
  std::vector<Provenance> out;
  out.reserve(rows_.size());
  for (const Row& row : rows_) {
    const RecordingReader& rec = recordings_[row.recording];
    out.push_back(Provenance{rec.info().label, rec.index(row.sample), rec.time_stamp(row.sample)});
  }
  return out;
}

uint32_t Memory::checksum() const {
  uint32_t crc = 0;
  for (const Row& row : rows_) {
    const RecordingReader& rec = recordings_[row.recording];
    const std::string& label = rec.info().label;
    crc = detail::crc32c(label.data(), label.size(), crc);
    // the record's own checksum covers its index, values and images' checksums
    const uint32_t record = rec.record_checksum(row.sample);
    crc = detail::crc32c(&record, sizeof record, crc);
  }
  for (const RecordingReader& rec : recordings_) {
    const std::string schema = rec.schema().to_json();
    crc = detail::crc32c(schema.data(), schema.size(), crc);
  }
  return crc;
}

namespace {

// a schema's channels as a sample with no values: unnamed parts resolve against it by
// the one rule every sample follows (Sample::channel_for)
Sample schema_sample(const Schema& schema) {
  Sample s;
  for (const Channel& c : schema.channels()) {
    if (c.is_image()) {
      s.add_image(c.name, static_cast<int>(c.shape[0]), static_cast<int>(c.shape[1]), static_cast<int>(c.shape[2]),
                  nullptr);
    } else {
      s.add(c.name, ValueType::kF64, c.shape, nullptr);
    }
  }
  return s;
}

}  // namespace

std::string Memory::resolve(const PreprocessPart& part, bool image) const {
  if (recordings_.empty()) throw std::invalid_argument("Memory: " + where() + " holds no recordings");
  if (!part.channel.empty()) {
    for (const RecordingReader& rec : recordings_) (void)rec.schema().channel(part.channel);  // names the channels
    return part.channel;
  }
  std::string name;
  try {
    name = schema_sample(recordings_[0].schema()).channel_for(part.channel, image).name;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("Memory: ") + e.what());
  }
  for (const RecordingReader& rec : recordings_) (void)rec.schema().channel(name);
  return name;
}

bool Memory::inputs_are_float(const Preprocess& preprocess) const {
  if (preprocess.outputs_float()) return true;
  if (preprocess.is_image()) return false;
  // uint8 only if every recording holds the channel as uint8 (mixed dtypes: float32)
  const std::string channel = resolve(preprocess.parts()[0], false);
  for (const RecordingReader& rec : recordings_) {
    if (rec.schema().channel(channel).dtype != "uint8") return true;
  }
  return false;
}

template <typename T>
void Memory::fill(const Preprocess& preprocess, int64_t first, int64_t count, T* out,
                  const std::function<void(double)>& progress) const {
  if (first < 0 || count < 0 || first > size() || count > size() - first) {
    throw std::out_of_range("Memory: rows [" + std::to_string(first) + ", " + std::to_string(first + count) +
                            ") are not all within its " + std::to_string(size()) + " rows");
  }
  const auto& parts = preprocess.parts();
  const int64_t d = preprocess.output_size();
  std::vector<std::string> names;
  std::vector<bool> repeated;  // a channel several parts read (views of one image) goes into the sample once
  for (const PreprocessPart& part : parts) {
    // the transform itself checks each row's channels against what it expects
    names.push_back(resolve(part, part.image));
    repeated.push_back(std::find(names.begin(), names.end() - 1, names.back()) != names.end() - 1);
  }
  // numeric channels of the recordings these rows come from, read once; each channel is
  // given to the transform as what the recording holds (an image, or values of its own
  // size), so the transform's checks see the truth
  std::vector<std::vector<std::vector<double>>> numeric(recordings_.size());
  std::vector<std::vector<const Channel*>> channels(recordings_.size());
  std::vector<bool> touched(recordings_.size(), false);
  for (int64_t row = first; row < first + count; ++row) touched[rows_[row].recording] = true;
  for (size_t r = 0; r < recordings_.size(); ++r) {
    if (!touched[r]) continue;
    for (size_t p = 0; p < parts.size(); ++p) {
      const Channel& c = recordings_[r].schema().channel(names[p]);
      channels[r].push_back(&c);
      numeric[r].push_back(c.is_image() ? std::vector<double>() : recordings_[r].numeric(names[p]));
    }
  }
  // on failure, the error of the first bad row in order, whichever thread met it
  detail::parallel_rows(
      count, 4,
      [&](int64_t i, int) {
        const int64_t row = first + i;
        std::vector<Image> images(parts.size());
        std::vector<std::vector<uint8_t>> bytes(parts.size());
        const Row& at = rows_[row];
        const RecordingReader& rec = recordings_[at.recording];
        Sample sample;
        for (size_t p = 0; p < parts.size(); ++p) {
          if (repeated[p]) continue;
          const Channel& c = *channels[at.recording][p];
          if (c.is_image()) {
            images[p] = rec.image(names[p], at.sample);
            sample.add_image(names[p], images[p].height, images[p].width, images[p].channels, images[p].pixels.data());
            continue;
          }
          const double* values = numeric[at.recording][p].data() + at.sample * c.size();
          if constexpr (std::is_same_v<T, uint8_t>) {
            // a vector transform of a uint8 channel keeps its bytes (the recording checked their range)
            bytes[p].assign(values, values + c.size());
            sample.add(names[p], ValueType::kU8, c.shape, bytes[p].data());
          } else {
            sample.add(names[p], ValueType::kF64, c.shape, values);
          }
        }
        try {
          preprocess.apply(sample, out + i * d);
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument("Memory: recording " + rec.info().label + ", sample " +
                                      std::to_string(rec.index(at.sample)) + ": " + e.what());
        }
      },
      progress);
}

void Memory::inputs(const Preprocess& preprocess, uint8_t* out, const std::function<void(double)>& progress) const {
  inputs(preprocess, 0, size(), out, progress);
}

void Memory::inputs(const Preprocess& preprocess, float* out, const std::function<void(double)>& progress) const {
  inputs(preprocess, 0, size(), out, progress);
}

void Memory::inputs(const Preprocess& preprocess, int64_t first, int64_t count, uint8_t* out,
                    const std::function<void(double)>& progress) const {
  if (inputs_are_float(preprocess)) {
    throw std::invalid_argument("Memory: this transform gives float32 inputs, not uint8: " + preprocess.to_json());
  }
  fill(preprocess, first, count, out, progress);
}

void Memory::inputs(const Preprocess& preprocess, int64_t first, int64_t count, float* out,
                    const std::function<void(double)>& progress) const {
  fill(preprocess, first, count, out, progress);
}

int64_t Memory::output_size(const std::vector<std::string>& channels) const {
  if (recordings_.empty()) throw std::invalid_argument("Memory: " + where() + " holds no recordings");
  if (channels.empty()) throw std::invalid_argument("Memory: expected at least one output channel");
  int64_t total = 0;
  for (const std::string& name : channels) {
    const Channel& c = recordings_[0].schema().channel(name);
    if (c.is_image()) throw std::invalid_argument("Memory: output channel '" + name + "' is an image, expected numbers");
    for (const RecordingReader& rec : recordings_) {
      if (rec.schema().channel(name).size() != c.size()) {
        throw std::invalid_argument("Memory: channel '" + name + "' has different sizes in different recordings");
      }
    }
    total += c.size();
  }
  return total;
}

std::vector<float> Memory::outputs(const std::vector<std::string>& channels) const {
  const int64_t m = output_size(channels);
  std::vector<float> out(rows_.size() * m);
  std::vector<std::vector<std::vector<double>>> values(recordings_.size());
  for (size_t r = 0; r < recordings_.size(); ++r) {
    for (const std::string& name : channels) values[r].push_back(recordings_[r].numeric(name));
  }
  for (size_t row = 0; row < rows_.size(); ++row) {
    float* dst = out.data() + row * m;
    for (size_t c = 0; c < channels.size(); ++c) {
      const int64_t size = recordings_[rows_[row].recording].schema().channel(channels[c]).size();
      const double* src = values[rows_[row].recording][c].data() + rows_[row].sample * size;
      for (int64_t k = 0; k < size; ++k) *dst++ = static_cast<float>(src[k]);
    }
  }
  return out;
}

}  // namespace mlr
