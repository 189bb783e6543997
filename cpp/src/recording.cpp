// Recordings on disk (see recording.h and docs/recording-format.md): the writer's
// protocol (image written and renamed, then the journal record, then fsync per the
// durability policy) and the reader's validation of every record.
#include "mlr/recording.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "archive.h"
#include "crc32c.h"
#include "image_header.h"
#include "input_file.h"
#include "json_text.h"
#include "mlr/error.h"

namespace fs = std::filesystem;

namespace mlr {
namespace {

constexpr char kJournalMagic[8] = {'M', 'L', 'R', 'J', 'O', 'U', 'R', 'N'};
constexpr uint32_t kRecordMagic = 0x53524C4D;  // "MLRS"
constexpr uint32_t kFormatVersion = 1;
constexpr size_t kHeaderBytes = 64;
constexpr int kRecordHeader = 24;  // magic, size, index, time stamp
constexpr int kImageRef = 16;      // file size, crc, reserved
constexpr const char* kMetadata = "recording.json";
constexpr size_t kMaxMetadataBytes = size_t{1} << 20;  // what a reader reads of recording.json
constexpr size_t kMaxSourceBytes = size_t{1} << 16;
constexpr const char* kJournal = "journal.bin";

template <typename T>
void put(uint8_t* out, T value) {
  std::memcpy(out, &value, sizeof(T));
}
template <typename T>
T get(const uint8_t* in) {
  T value;
  std::memcpy(&value, in, sizeof(T));
  return value;
}

// at most 28 + 2^28 + 256 * 16 bytes: Schema bounds its channels and their sizes
int record_bytes_of(const Schema& schema) {
  int64_t bytes = kRecordHeader + 4 + schema.numeric_bytes();
  for (const Channel& c : schema.channels()) {
    if (c.is_image()) bytes += kImageRef;
  }
  return static_cast<int>(bytes);
}

std::string image_name(int64_t index) {
  char name[32];
  std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(index));
  return name;
}

std::string now_label() {
  const std::time_t t = std::time(nullptr);
  std::tm local;
  localtime_r(&t, &local);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%d_%H-%M-%S", &local);
  return text;
}

std::string now_iso() {
  const std::time_t t = std::time(nullptr);
  std::tm utc;
  gmtime_r(&t, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

bool valid_label(const std::string& label) {
  // a leading '.' would hide the recording from Memory, which skips hidden folders
  if (label.empty() || label.size() > 128 || label[0] == '.') return false;
  for (char c : label) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' || c == '+')) return false;
  }
  return true;
}

std::string info_json(const RecordingInfo& info, const Durability& durability) {
  nlohmann::json j = {{"format", "mlr-recording"},
                      {"version", kFormatVersion},
                      {"label", info.label},
                      {"created", info.created},
                      {"rate_hz", info.rate_hz},
                      {"source", info.source},
                      {"durability", durability.to_string()},
                      {"schema", nlohmann::json::parse(info.schema.to_json())}};
  return j.dump(2) + "\n";
}

}  // namespace

const char* issue_kind_name(RecordingIssue::Kind kind) {
  switch (kind) {
    case RecordingIssue::Kind::kTornTail: return "torn tail";
    case RecordingIssue::Kind::kCorruptRecord: return "corrupt record";
    case RecordingIssue::Kind::kMissingImage: return "missing image";
    case RecordingIssue::Kind::kDamagedImage: return "damaged image";
    case RecordingIssue::Kind::kOrphanFile: return "orphan file";
  }
  return "issue";
}

Durability Durability::parse(const std::string& text) {
  Durability d;
  if (text == "every") return d;
  if (text == "close") {
    d.kind = Kind::kOnClose;
    return d;
  }
  if (text.rfind("every:", 0) == 0) {
    char* end = nullptr;
    const long n = std::strtol(text.c_str() + 6, &end, 10);
    if (end != text.c_str() + 6 && *end == '\0' && n >= 1 && n <= 1000000) {
      d.kind = n == 1 ? Kind::kEvery : Kind::kEveryN;
      d.n = static_cast<int>(n);
      return d;
    }
  }
  throw std::invalid_argument("unknown durability '" + text + "': expected every, every:N (N >= 1) or close");
}

std::string Durability::to_string() const {
  switch (kind) {
    case Kind::kEvery: return "every";
    case Kind::kEveryN: return "every:" + std::to_string(n);
    case Kind::kOnClose: return "close";
  }
  return "every";
}

// ---- the writer ----

struct RecordingWriter::State {
  std::string path;
  RecordingInfo info;
  Durability durability;
  int journal = -1;
  int record_bytes = 0;
  int64_t count = 0;
  int64_t since_sync = 0;
  bool open = false;
  bool failed = false;
  std::vector<uint8_t> record;
  std::vector<std::string> pending;  // image files written but not yet forced to disk
  std::vector<std::string> image_dirs;

  ~State() {
    if (journal >= 0) ::close(journal);  // a writer whose create() failed half way
  }

  /// Forces the images written since the last sync, their folders (unless they were
  /// synced already) and the journal to disk.
  void sync(bool folders = true) {
    for (const std::string& file : pending) {
      const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
      if (fd < 0) throw IoError(file, "open", errno);
      const int synced = ::fsync(fd);
      const int err = errno;
      ::close(fd);
      if (synced != 0) throw IoError(file, "flush", err);
    }
    pending.clear();
    if (folders) {
      for (const std::string& dir : image_dirs) detail::sync_folder(dir);
    }
    if (::fsync(journal) != 0) throw IoError(path + "/" + kJournal, "flush", errno);
    since_sync = 0;
  }
};

RecordingWriter::RecordingWriter(std::unique_ptr<State> state) : state_(std::move(state)) {}
RecordingWriter::RecordingWriter(RecordingWriter&&) noexcept = default;
RecordingWriter& RecordingWriter::operator=(RecordingWriter&&) noexcept = default;

RecordingWriter::~RecordingWriter() {
  try {
    close();
  } catch (...) {
  }
}

RecordingWriter RecordingWriter::create(const std::string& root, const Schema& schema, std::string label,
                                        double rate_hz, std::string source, Durability durability) {
  if (schema.channels().empty()) throw std::invalid_argument("Recording: expected a schema with channels, got none");
  if (!(rate_hz >= 0) || !std::isfinite(rate_hz)) {
    throw std::invalid_argument("Recording: expected a rate >= 0 Hz, got " + std::to_string(rate_hz));
  }
  if (!label.empty() && !valid_label(label)) {
    throw std::invalid_argument("Recording: a label has letters, digits, '_', '-', '.' or '+', got '" + label + "'");
  }
  if (!detail::valid_utf8(source) || source.size() > kMaxSourceBytes) {
    throw std::invalid_argument("Recording: a source is UTF-8 text of at most " + std::to_string(kMaxSourceBytes) +
                                " bytes, got " + std::to_string(source.size()) + " bytes" +
                                (detail::valid_utf8(source) ? "" : " that are not UTF-8"));
  }
  {
    // recording.json is read back only up to kMaxMetadataBytes: refuse one that would be longer
    // (a schema of many long labels), with room for the label's "_N" suffix
    const RecordingInfo draft{label.empty() ? now_label() : label, now_iso(), rate_hz, source, schema};
    const size_t bytes = info_json(draft, durability).size() + 16;
    if (bytes > kMaxMetadataBytes) {
      throw std::invalid_argument("Recording: its recording.json would be " + std::to_string(bytes) +
                                  " bytes, at most " + std::to_string(kMaxMetadataBytes) +
                                  " are read back (shorten the schema's labels or the source)");
    }
  }
  std::error_code error;
  fs::create_directories(root, error);
  if (error) throw IoError(root, "create the folder", error.value());
  const bool automatic = label.empty();
  if (automatic) label = now_label();
  std::string dir;
  for (int attempt = 1;; ++attempt) {
    const std::string name = attempt == 1 ? label : label + "_" + std::to_string(attempt);
    dir = (fs::path(root) / name).string();
    if (::mkdir(dir.c_str(), 0755) == 0) {
      label = name;
      break;
    }
    if (errno != EEXIST) throw IoError(dir, "create the folder", errno);
    if (!automatic) throw std::invalid_argument("Recording: " + dir + " exists already");
    if (attempt > 1000) throw IoError(dir, "find a free label", EEXIST);
  }
  auto state = std::make_unique<State>();
  state->path = dir;
  state->info = RecordingInfo{label, now_iso(), rate_hz, std::move(source), schema};
  state->durability = durability;
  state->record_bytes = record_bytes_of(schema);
  state->record.assign(state->record_bytes, 0);
  for (const Channel& c : schema.channels()) {
    if (!c.is_image()) continue;
    const std::string images = (fs::path(dir) / "images" / c.name).string();
    fs::create_directories(images, error);
    if (error) throw IoError(images, "create the folder", error.value());
    state->image_dirs.push_back(images);
  }
  // the metadata first, whole and durable: a folder without it is no recording
  detail::write_bytes_atomically((fs::path(dir) / kMetadata).string(), info_json(state->info, durability));
  const std::string journal = (fs::path(dir) / kJournal).string();
  state->journal = ::open(journal.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (state->journal < 0) throw IoError(journal, "create", errno);
  if (::flock(state->journal, LOCK_EX | LOCK_NB) != 0) throw IoError(journal, "lock", errno);
  uint8_t header[kHeaderBytes] = {};
  std::memcpy(header, kJournalMagic, 8);
  put<uint32_t>(header + 8, kFormatVersion);
  put<uint32_t>(header + 12, static_cast<uint32_t>(state->record_bytes));
  const std::string schema_text = schema.to_json();
  put<uint32_t>(header + 16, detail::crc32c(schema_text.data(), schema_text.size()));
  put<uint32_t>(header + 60, detail::crc32c(header, 60));
  detail::write_all(state->journal, header, sizeof header, journal);
  if (::fsync(state->journal) != 0) throw IoError(journal, "flush", errno);
  detail::sync_folder(dir);
  detail::sync_folder(root);
  state->open = true;
  return RecordingWriter(std::move(state));
}

RecordingWriter::State& RecordingWriter::state() const {
  if (!state_) throw std::logic_error("Recording: this writer was moved from");
  return *state_;
}

int64_t RecordingWriter::append(const SampleValues& values, double time_stamp) {
  return append_sample(values, nullptr, time_stamp);
}

namespace {

// a shape as Python writes it: (3,), (4, 6, 3), ()
std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

// a value as the caller wrote it: 3, 1.5, nan, 1e+300
std::string value_text(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (v == std::floor(v) && std::abs(v) < 1e18) return std::to_string(static_cast<int64_t>(v));
  char buffer[32];
  const auto end = std::to_chars(buffer, buffer + sizeof buffer, v).ptr;
  return std::string(buffer, end);
}

template <typename T>
void convert_to(const Channel& ch, const ChannelView& v, std::vector<uint8_t>& out) {
  const int64_t n = ch.size();
  out.resize(static_cast<size_t>(n) * sizeof(T));
  T* dst = reinterpret_cast<T*>(out.data());
  for (int64_t k = 0; k < n; ++k) {
    const double x = v.value(k);
    if constexpr (std::is_integral_v<T>) {
      // a cast would truncate fractions, wrap values out of range and turn NaN into garbage
      const bool whole = std::isfinite(x) && x == std::floor(x) &&
                         x >= static_cast<double>(std::numeric_limits<T>::min()) &&
                         x <= static_cast<double>(std::numeric_limits<T>::max());
      if (!whole) {
        throw std::invalid_argument("Recording: channel '" + ch.name + "': expected whole numbers in the range of " +
                                    ch.dtype + ", got " + value_text(x) + " at position " + std::to_string(k));
      }
    }
    dst[k] = static_cast<T>(x);  // floats out of range become inf, refused as not finite
  }
}

}  // namespace

int64_t RecordingWriter::append(const Sample& sample, double time_stamp) {
  const Schema& schema = state().info.schema;
  std::string missing;
  for (const ChannelView& v : sample.channels()) {
    if (schema.find(v.name) < 0) {
      std::string names;
      for (const Channel& c : schema.channels()) names += (names.empty() ? "" : ", ") + c.name;
      throw std::invalid_argument("Recording: unknown channel '" + v.name + "': the recording has " + names);
    }
  }
  for (const Channel& c : schema.channels()) {
    if (!sample.find(c.name)) missing += (missing.empty() ? "" : ", ") + c.name;
  }
  if (!missing.empty()) throw std::invalid_argument("Recording: expected a value for every channel, missing " + missing);
  // each channel in the schema's dtype, checked before anything is written
  std::vector<std::vector<uint8_t>> buffers(schema.channels().size());
  SampleValues values;
  for (size_t c = 0; c < schema.channels().size(); ++c) {
    const Channel& ch = schema.channels()[c];
    const ChannelView& v = *sample.find(ch.name);
    if (ch.is_image()) {
      if (v.type != ValueType::kU8) {
        throw std::invalid_argument("Recording: channel '" + ch.name + "': expected a uint8 image, got " +
                                    value_type_name(v.type));
      }
      const bool gray = ch.shape[2] == 1 && v.shape == std::vector<int64_t>{ch.shape[0], ch.shape[1]};
      if (v.shape != ch.shape && !gray) {
        throw std::invalid_argument("Recording: channel '" + ch.name + "': expected an image of shape " +
                                    shape_text(ch.shape) + ", got " + shape_text(v.shape));
      }
      values.push_back(v.data);
      continue;
    }
    if (v.shape != ch.shape && v.size() != ch.size()) {
      throw std::invalid_argument("Recording: channel '" + ch.name + "': expected shape " + shape_text(ch.shape) +
                                  ", got " + shape_text(v.shape));
    }
    if (value_type_name(v.type) == ch.dtype) {
      values.push_back(v.data);  // the channel's own dtype: as it is (floats are checked for finite values)
      continue;
    }
    if (ch.dtype == "uint8") convert_to<uint8_t>(ch, v, buffers[c]);
    else if (ch.dtype == "int32") convert_to<int32_t>(ch, v, buffers[c]);
    else if (ch.dtype == "int64") convert_to<int64_t>(ch, v, buffers[c]);
    else if (ch.dtype == "float32") convert_to<float>(ch, v, buffers[c]);
    else convert_to<double>(ch, v, buffers[c]);
    values.push_back(buffers[c].data());
  }
  return append_sample(values, nullptr, time_stamp);
}

int64_t RecordingWriter::append_png(const SampleValues& values, const std::vector<std::string_view>& png,
                                    double time_stamp) {
  const std::vector<Channel>& channels = state().info.schema.channels();
  size_t expected = 0;
  for (const Channel& ch : channels) expected += ch.is_image() ? 1 : 0;
  if (png.size() != expected) {
    throw std::invalid_argument("Recording: expected " + std::to_string(expected) +
                                " PNG files (one per image channel), got " + std::to_string(png.size()));
  }
  size_t image = 0;
  for (const Channel& ch : channels) {
    if (!ch.is_image()) continue;
    const std::string_view bytes = png[image++];
    const PngHeader h = read_png_header(bytes);
    if (h.plain(static_cast<int>(ch.shape[0]), static_cast<int>(ch.shape[1]), static_cast<int>(ch.shape[2]))) continue;
    throw std::invalid_argument(
        "Recording: channel '" + ch.name + "': expected an 8-bit " + (ch.shape[2] == 1 ? "gray" : "RGB") +
        " PNG of " + std::to_string(ch.shape[1]) + " x " + std::to_string(ch.shape[0]) + " pixels, not interlaced, got " +
        (h.is_png ? "a PNG of " + std::to_string(h.width) + " x " + std::to_string(h.height) + " (colour type " +
                        std::to_string(h.color_type) + ", depth " + std::to_string(h.depth) + ")"
                  : std::string("bytes that are not a PNG")));
  }
  return append_sample(values, &png, time_stamp);
}

int64_t RecordingWriter::append_sample(const SampleValues& values, const std::vector<std::string_view>* png,
                                       double time_stamp) {
  State& s = state();
  if (!s.open) throw std::logic_error("Recording: append() after close()");
  if (s.failed) throw std::logic_error("Recording: an earlier append failed; close and repair the recording");
  const std::vector<Channel>& channels = s.info.schema.channels();
  if (values.size() != channels.size()) {
    throw std::invalid_argument("Recording: expected values for " + std::to_string(channels.size()) +
                                " channels, got " + std::to_string(values.size()));
  }
  // validate everything before writing anything
  for (size_t c = 0; c < channels.size(); ++c) {
    const Channel& ch = channels[c];
    if (values[c] == nullptr && !(ch.is_image() && png != nullptr)) {
      throw std::invalid_argument("Recording: channel '" + ch.name + "' has no values");
    }
    if (ch.is_image() || (ch.dtype != "float32" && ch.dtype != "float64")) continue;
    for (int64_t i = 0; i < ch.size(); ++i) {
      const double v = ch.dtype == "float32" ? static_cast<const float*>(values[c])[i]
                                             : static_cast<const double*>(values[c])[i];
      if (!std::isfinite(v)) {
        throw std::invalid_argument("Recording: channel '" + ch.name + "': expected finite values, got " +
                                    (std::isnan(v) ? std::string("nan") : v > 0 ? "inf" : "-inf") + " at position " +
                                    std::to_string(i));
      }
    }
  }
  if (std::isnan(time_stamp)) {
    time_stamp = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  }
  if (!std::isfinite(time_stamp)) throw std::invalid_argument("Recording: expected a finite time stamp");
  const int64_t index = s.count;
  uint8_t* r = s.record.data();
  put<uint32_t>(r, kRecordMagic);
  put<uint32_t>(r + 4, static_cast<uint32_t>(s.record_bytes));
  put<int64_t>(r + 8, index);
  put<double>(r + 16, time_stamp);
  int at = kRecordHeader;
  size_t image = 0;
  try {
    for (size_t c = 0; c < channels.size(); ++c) {
      const Channel& ch = channels[c];
      if (!ch.is_image()) {
        const size_t bytes = static_cast<size_t>(ch.size() * ch.item_bytes());
        std::memcpy(r + at, values[c], bytes);
        at += static_cast<int>(bytes);
        continue;
      }
      // the image goes to disk under its final name before the record that names it
      std::string encoded;
      if (png == nullptr) {
        encoded = encode_png(static_cast<const uint8_t*>(values[c]), static_cast<int>(ch.shape[0]),
                             static_cast<int>(ch.shape[1]), static_cast<int>(ch.shape[2]));
      }
      const std::string_view file_bytes = png != nullptr ? (*png)[image] : std::string_view(encoded);
      const std::string final_path = (fs::path(s.image_dirs[image]) / image_name(index)).string();
      const std::string tmp = final_path + ".tmp";
      const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
      if (fd < 0) throw IoError(tmp, "create", errno);
      try {
        detail::write_all(fd, file_bytes.data(), file_bytes.size(), tmp);
        if (s.durability.kind == Durability::Kind::kEvery && ::fsync(fd) != 0) throw IoError(tmp, "flush", errno);
      } catch (...) {
        ::close(fd);
        throw;
      }
      if (::rename(tmp.c_str(), final_path.c_str()) != 0) {
        const int err = errno;
        ::close(fd);
        throw IoError(final_path, "rename into place", err);
      }
      ::close(fd);
      if (s.durability.kind == Durability::Kind::kEvery) {
        detail::sync_folder(s.image_dirs[image]);  // the image's name is on disk before the record naming it
      } else {
        s.pending.push_back(final_path);
      }
      put<uint64_t>(r + at, file_bytes.size());
      put<uint32_t>(r + at + 8, detail::crc32c(file_bytes.data(), file_bytes.size()));
      put<uint32_t>(r + at + 12, 0);
      at += kImageRef;
      ++image;
    }
    put<uint32_t>(r + at, detail::crc32c(r, at));
    const std::string journal = s.path + "/" + kJournal;
    const off_t offset = static_cast<off_t>(kHeaderBytes + static_cast<uint64_t>(index) * s.record_bytes);
    size_t done = 0;
    while (done < s.record.size()) {
      const ssize_t w = ::pwrite(s.journal, r + done, s.record.size() - done, offset + static_cast<off_t>(done));
      if (w < 0) {
        if (errno == EINTR) continue;
        throw IoError(journal, "write", errno);
      }
      done += static_cast<size_t>(w);
    }
    ++s.count;
    ++s.since_sync;
    if (s.durability.kind == Durability::Kind::kEvery) {
      s.sync(false);
    } else if (s.durability.kind == Durability::Kind::kEveryN && s.since_sync >= s.durability.n) {
      s.sync();
    }
  } catch (const IoError&) {
    s.failed = true;  // the journal may end in a torn record now: repair() removes it
    throw;
  }
  return index;
}

void RecordingWriter::flush() {
  if (state_ && state_->open) state_->sync();
}

void RecordingWriter::close() {
  if (!state_ || !state_->open) return;
  state_->open = false;
  try {
    if (!state_->failed) state_->sync();
  } catch (...) {
    ::close(state_->journal);
    state_->journal = -1;
    throw;
  }
  ::close(state_->journal);  // releases the lock
  state_->journal = -1;
}

const std::string& RecordingWriter::path() const { return state().path; }
const RecordingInfo& RecordingWriter::info() const { return state().info; }
int64_t RecordingWriter::size() const noexcept { return state_ ? state_->count : 0; }
bool RecordingWriter::is_open() const noexcept { return state_ && state_->open; }

// ---- the reader ----

RecordingReader RecordingReader::open(const std::string& path) {
  RecordingReader r;
  r.path_ = path;
  const std::string meta_path = (fs::path(path) / kMetadata).string();
  std::error_code error;
  if (!fs::is_directory(path, error)) {
    throw IoError(path, "open a recording folder", fs::exists(path, error) ? ENOTDIR : ENOENT);
  }
  if (!fs::exists(meta_path, error)) throw FormatError(path, "not a recording: it has no recording.json");
  try {
    const nlohmann::json j = detail::parse_json(detail::read_file(meta_path, kMaxMetadataBytes), kMaxMetadataBytes, 8);
    if (j.at("format").get<std::string>() != "mlr-recording") throw FormatError(meta_path, "not an mlr recording");
    const uint32_t version = detail::json_integer<uint32_t>(j.at("version"), "version");
    if (version == 0 || version > kFormatVersion) {
      throw FormatError(meta_path, "format version " + std::to_string(version) + " is not supported (this mlr reads " +
                                       std::to_string(kFormatVersion) + ")");
    }
    r.info_.label = j.at("label").get<std::string>();
    r.info_.created = j.at("created").get<std::string>();
    r.info_.rate_hz = j.at("rate_hz").get<double>();
    r.info_.source = j.at("source").get<std::string>();
    r.info_.schema = Schema::from_json(j.at("schema").dump());
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(meta_path, "bad metadata (" + detail::printable(e.what()) + ")");
  } catch (const std::invalid_argument& e) {
    throw FormatError(meta_path, "bad metadata (" + detail::printable(e.what()) + ")");
  }
  r.record_bytes_ = record_bytes_of(r.info_.schema);
  // a record holds each channel in schema order: a numeric one's values, an image's
  // reference (file size and checksum)
  int offset = kRecordHeader;
  for (const Channel& c : r.info_.schema.channels()) {
    r.field_offset_.push_back(offset);
    offset += c.is_image() ? kImageRef : static_cast<int>(c.size() * c.item_bytes());
  }
  const std::string journal_path = (fs::path(path) / kJournal).string();
  r.journal_ = detail::read_file(journal_path, uint64_t{1} << 40);
  const auto* data = reinterpret_cast<const uint8_t*>(r.journal_.data());
  const uint64_t size = r.journal_.size();
  if (size < kHeaderBytes) throw FormatError(journal_path, "truncated: " + std::to_string(size) + " bytes, no header");
  if (std::memcmp(data, kJournalMagic, 8) != 0) throw FormatError(journal_path, "not an mlr journal");
  if (get<uint32_t>(data + 60) != detail::crc32c(data, 60)) throw FormatError(journal_path, "corrupted header");
  if (get<uint32_t>(data + 8) != kFormatVersion) {
    throw FormatError(journal_path, "journal version " + std::to_string(get<uint32_t>(data + 8)) +
                                        " is not supported (this mlr reads " + std::to_string(kFormatVersion) + ")");
  }
  const std::string schema_text = r.info_.schema.to_json();
  if (get<uint32_t>(data + 12) != static_cast<uint32_t>(r.record_bytes_) ||
      get<uint32_t>(data + 16) != detail::crc32c(schema_text.data(), schema_text.size())) {
    throw FormatError(journal_path, "the journal does not belong to this recording.json (another schema)");
  }
  // every record at its place; a bad one inside is reported and skipped, bad bytes
  // at the end are the torn tail of an interrupted append
  const uint64_t R = static_cast<uint64_t>(r.record_bytes_);
  std::vector<std::pair<uint64_t, int64_t>> bad;  // offset, position
  uint64_t at = kHeaderBytes;
  for (int64_t position = 0; at + R <= size; at += R, ++position) {
    const uint8_t* rec = data + at;
    const bool ok = get<uint32_t>(rec) == kRecordMagic && get<uint32_t>(rec + 4) == R &&
                    get<int64_t>(rec + 8) == position && get<uint32_t>(rec + R - 4) == detail::crc32c(rec, R - 4) &&
                    std::isfinite(get<double>(rec + 16));
    if (ok) {
      r.records_.push_back(Record{at, position, get<double>(rec + 16)});
      r.valid_end_ = at + R;
    } else {
      bad.emplace_back(at, position);
    }
  }
  if (r.valid_end_ == 0) r.valid_end_ = kHeaderBytes;
  for (const auto& [offset_bad, position] : bad) {
    if (offset_bad < r.valid_end_) {
      r.issues_.push_back({RecordingIssue::Kind::kCorruptRecord, position, offset_bad, R, journal_path,
                           "sample " + std::to_string(position) + " (bytes " + std::to_string(offset_bad) + " to " +
                               std::to_string(offset_bad + R) + " of " + kJournal +
                               ") fails its checksum: it is skipped"});
    }
  }
  if (size > r.valid_end_) {
    const int64_t position = static_cast<int64_t>((r.valid_end_ - kHeaderBytes) / R);
    r.issues_.push_back({RecordingIssue::Kind::kTornTail, position, r.valid_end_, size - r.valid_end_, journal_path,
                         std::to_string(size - r.valid_end_) + " bytes after the last complete record (sample " +
                             std::to_string(position) + " was being written): `mlr memory repair` removes them"});
  }
  return r;
}

int64_t RecordingReader::index(int64_t i) const {
  if (i < 0 || i >= size()) throw std::out_of_range("Recording: sample " + std::to_string(i) + " of " + std::to_string(size()));
  return records_[i].index;
}

double RecordingReader::time_stamp(int64_t i) const {
  if (i < 0 || i >= size()) throw std::out_of_range("Recording: sample " + std::to_string(i) + " of " + std::to_string(size()));
  return records_[i].time_stamp;
}

uint32_t RecordingReader::record_checksum(int64_t i) const {
  (void)index(i);  // range check
  return get<uint32_t>(reinterpret_cast<const uint8_t*>(journal_.data()) + records_[i].offset + record_bytes_ - 4);
}

std::vector<uint8_t> RecordingReader::numeric_bytes(const std::string& channel) const {
  const int c = info_.schema.find(channel);
  const Channel& ch = info_.schema.channel(channel);
  if (ch.is_image()) throw std::invalid_argument("Recording: '" + channel + "' is an image channel, not numeric");
  const size_t bytes = static_cast<size_t>(ch.size() * ch.item_bytes());
  std::vector<uint8_t> out(records_.size() * bytes);
  for (size_t i = 0; i < records_.size(); ++i) {
    std::memcpy(out.data() + i * bytes, journal_.data() + records_[i].offset + field_offset_[c], bytes);
  }
  return out;
}

std::vector<double> RecordingReader::numeric(const std::string& channel) const {
  const Channel& ch = info_.schema.channel(channel);
  const std::vector<uint8_t> raw = numeric_bytes(channel);
  const size_t n = raw.size() / ch.item_bytes();
  std::vector<double> out(n);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = raw.data() + i * ch.item_bytes();
    if (ch.dtype == "uint8") out[i] = *p;
    else if (ch.dtype == "int32") out[i] = get<int32_t>(p);
    else if (ch.dtype == "int64") out[i] = static_cast<double>(get<int64_t>(p));
    else if (ch.dtype == "float32") out[i] = get<float>(p);
    else out[i] = get<double>(p);
  }
  return out;
}

std::string RecordingReader::image_path(const std::string& channel, int64_t i) const {
  const Channel& ch = info_.schema.channel(channel);
  if (!ch.is_image()) throw std::invalid_argument("Recording: '" + channel + "' is a numeric channel, not an image");
  return (fs::path(path_) / "images" / channel / image_name(index(i))).string();
}

std::string RecordingReader::image_file(const std::string& channel, int64_t i) const {
  const std::string file = image_path(channel, i);
  const int c = info_.schema.find(channel);
  const uint8_t* mine = reinterpret_cast<const uint8_t*>(journal_.data()) + records_[i].offset + field_offset_[c];
  const uint64_t expected_size = get<uint64_t>(mine);
  const uint32_t expected_crc = get<uint32_t>(mine + 8);
  std::string bytes;
  try {
    detail::InputFile in(file);  // FormatError if it is not a regular file
    if (in.size() != expected_size) {
      throw FormatError(file, "differs from what was recorded (" + std::to_string(in.size()) + " bytes, expected " +
                                  std::to_string(expected_size) + ")");
    }
    bytes = in.read_rest(expected_size);
  } catch (const IoError& e) {
    // ENOTDIR: a file where the image folder should be
    if (e.error_code() == ENOENT || e.error_code() == ENOTDIR) {
      throw FormatError(file, "missing: sample " + std::to_string(index(i)) + " recorded it");
    }
    throw;
  }
  if (detail::crc32c(bytes.data(), bytes.size()) != expected_crc) {
    throw FormatError(file, "differs from what was recorded (" + std::to_string(bytes.size()) +
                                " bytes as recorded, another checksum)");
  }
  return bytes;
}

Image RecordingReader::image(const std::string& channel, int64_t i) const {
  const std::string file = image_path(channel, i);
  const std::string bytes = image_file(channel, i);
  const auto& shape = info_.schema.channel(channel).shape;
  const std::string schema_says = std::to_string(shape[0]) + " x " + std::to_string(shape[1]) + " x " +
                                  std::to_string(shape[2]);
  // an image of another size is refused by its header, before it is decoded
  const detail::ImageHeader header = detail::read_image_header(bytes);
  if (header.known && (header.height != static_cast<uint64_t>(shape[0]) ||
                       header.width != static_cast<uint64_t>(shape[1]))) {
    throw FormatError(file, "is " + std::to_string(header.height) + " x " + std::to_string(header.width) +
                                " by its header, the schema says " + schema_says);
  }
  Image image = decode_image(bytes, file);
  if (image.height != shape[0] || image.width != shape[1] || image.channels != shape[2]) {
    throw FormatError(file, "is " + std::to_string(image.height) + " x " + std::to_string(image.width) + " x " +
                                std::to_string(image.channels) + ", the schema says " + schema_says);
  }
  return image;
}

std::vector<RecordingIssue> RecordingReader::check() const {
  std::vector<RecordingIssue> out = issues_;
  std::set<std::string> expected;
  for (const Channel& ch : info_.schema.channels()) {
    if (!ch.is_image()) continue;
    // a corrupt record's images are no orphans: repair keeps the record, and so them
    for (const RecordingIssue& issue : issues_) {
      if (issue.kind == RecordingIssue::Kind::kCorruptRecord) {
        expected.insert((fs::path(path_) / "images" / ch.name / image_name(issue.sample)).string());
      }
    }
    for (int64_t i = 0; i < size(); ++i) {
      const std::string file = image_path(ch.name, i);
      expected.insert(file);
      std::error_code error;
      if (!fs::exists(file, error)) {
        out.push_back({RecordingIssue::Kind::kMissingImage, index(i), 0, 0, file,
                       "sample " + std::to_string(index(i)) + "'s " + ch.name + " image is missing"});
        continue;
      }
      try {
        (void)image(ch.name, i);
      } catch (const FormatError& e) {
        out.push_back({RecordingIssue::Kind::kDamagedImage, index(i), 0, 0, file, e.what()});
      } catch (const IoError& e) {  // unreadable: reported like the rest, not thrown
        out.push_back({RecordingIssue::Kind::kDamagedImage, index(i), 0, 0, file, e.what()});
      }
    }
  }
  // files no acknowledged sample names: images of an interrupted append (or of one under
  // way, while a writer appends), temporaries. Files may come and go meanwhile: one that
  // is gone by the time it is looked at is skipped, not an error.
  const fs::path images = fs::path(path_) / "images";
  std::error_code error;
  const auto orphan = [&](const fs::directory_entry& entry, const std::string& why) {
    std::error_code gone;
    const uint64_t size = entry.file_size(gone);
    if (!gone) out.push_back({RecordingIssue::Kind::kOrphanFile, -1, 0, size, entry.path().string(), why});
  };
  // a folder that cannot be listed (but one gone meanwhile) is an error, as before
  const auto listed = [&](const fs::path& folder) {
    if (error && error != std::errc::no_such_file_or_directory) throw IoError(folder.string(), "list", error.value());
    error.clear();
  };
  if (fs::is_directory(images, error)) {
    for (fs::recursive_directory_iterator it(images, error), end; !error && it != end; it.increment(error)) {
      std::error_code gone;
      if (!it->is_regular_file(gone) || gone) continue;
      const std::string file = it->path().string();
      if (!expected.count(file)) orphan(*it, file + " belongs to no recorded sample (an interrupted append leaves one)");
    }
  }
  listed(images);
  for (fs::directory_iterator it(path_, error), end; !error && it != end; it.increment(error)) {
    std::error_code gone;
    const std::string name = it->path().filename().string();
    if (it->is_regular_file(gone) && !gone && name.find(".tmp") != std::string::npos) {
      orphan(*it, it->path().string() + " is a leftover temporary file");
    }
  }
  listed(path_);
  return out;
}

std::vector<RecordingIssue> repair_recording(const std::string& path) {
  const std::string journal = (fs::path(path) / kJournal).string();
  const int fd = ::open(journal.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) throw IoError(journal, "open", errno);
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    throw IoError(journal, "lock (is the recording still being written?)", errno);
  }
  const RecordingReader r = RecordingReader::open(path);
  std::vector<RecordingIssue> removed;
  for (const RecordingIssue& issue : r.check()) {
    if (issue.kind == RecordingIssue::Kind::kTornTail) {
      if (::ftruncate(fd, static_cast<off_t>(r.valid_end_)) != 0) throw IoError(journal, "truncate", errno);
      if (::fsync(fd) != 0) throw IoError(journal, "flush", errno);
      removed.push_back(issue);
    } else if (issue.kind == RecordingIssue::Kind::kOrphanFile) {
      if (::unlink(issue.file.c_str()) != 0 && errno != ENOENT) throw IoError(issue.file, "remove", errno);
      removed.push_back(issue);
    }
  }
  detail::sync_folder(path);
  return removed;
}

}  // namespace mlr
