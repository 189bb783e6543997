// The seed author's layout (see seed_layout.h): import checks every XML file with mlr's
// strict reader and every image by decoding it, on all threads; export writes through
// cv::FileStorage itself, so that the seed's own code reads what we write.
#include "mlr/seed_layout.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <optional>
#include <opencv2/core.hpp>
#include <stdexcept>

#include "archive.h"
#include "image_header.h"
#include "input_file.h"
#include "json_text.h"
#include "mlr/error.h"
#include "mlr/images.h"
#include "opencv_xml.h"
#include "parallel_for.h"

namespace fs = std::filesystem;

namespace mlr {
namespace {

constexpr uint64_t kMaxXmlBytes = 1 << 20;
constexpr uint64_t kMaxImageBytes = uint64_t{1} << 30;
constexpr int kBatch = 32;  // images decoded at once

// The seed's names for the forklift schema's values, channel by channel.
const std::vector<std::string> kIrKeys = {
    "ir_distance_front_value", "ir_distance_l_value",   "ir_distance_ll_value", "ir_distance_lll_value",
    "ir_distance_rear_value",  "ir_distance_rrr_value", "ir_distance_rr_value", "ir_distance_r_value"};
const std::vector<std::string> kPoseKeys = {"pose_x", "pose_y", "pose_yaw"};
const std::vector<std::string> kCommandKeys = {"desired_velocity", "desired_angular_velocity",
                                               "desired_fork_position"};

// data_<digits>.xml -> the digits' value, or -1
int64_t data_file_number(const std::string& name) {
  if (name.size() < 10 || name.rfind("data_", 0) != 0 || name.substr(name.size() - 4) != ".xml") return -1;
  const std::string digits = name.substr(5, name.size() - 9);
  if (digits.empty() || digits.size() > 12) return -1;
  int64_t value = 0;
  const auto r = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  return r.ec == std::errc() && r.ptr == digits.data() + digits.size() ? value : -1;
}

std::vector<std::string> data_files(const std::string& folder) {
  std::vector<std::string> files;
  std::error_code error;
  for (fs::directory_iterator it(folder, error), end; !error && it != end; it.increment(error)) {
    if (data_file_number(it->path().filename().string()) >= 0) files.push_back(it->path().string());
  }
  if (error) throw IoError(folder, "list", error.value());
  std::sort(files.begin(), files.end());
  return files;
}

std::string label_of(std::string text) {
  // a native label has letters, digits, '_', '-', '.' and '+'
  for (char& c : text) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' || c == '+')) c = '_';
  }
  if (text.size() > 128) text.resize(128);
  if (text.empty() || text == "." || text == "..") text = "seed";
  return text;
}

// One sample file, read and checked.
struct SeedSample {
  std::string file;
  int64_t data_index = -1;
  std::string label;  // time_stamp_string_label
  std::string image;  // the image file found for camera_image_filename
  double ir[8], pose[3], command[3];
  std::string png;                      // the image file's bytes (while its batch is written)
  Image pixels;                         // decoded, when the bytes cannot be stored as they are
  std::string problem;                  // why it is bad, empty if good
  bool reported = false;                // problem listed in the report
};

const detail::XmlNode& field(const detail::XmlNode& root, const std::string& key, const std::string& file) {
  const detail::XmlNode* node = root.child(key);
  if (node == nullptr) throw FormatError(file, "has no <" + key + ">");
  if (!node->children.empty()) throw FormatError(file, "<" + key + "> holds elements, expected a value");
  return *node;
}

double number(const detail::XmlNode& root, const std::string& key, const std::string& file) {
  const std::string text = detail::opencv_string(field(root, key, file));
  double value = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), value);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size()) {
    throw FormatError(file, "<" + key + "> must be a number, got '" + text.substr(0, 32) + "'");
  }
  if (!std::isfinite(value)) throw FormatError(file, "<" + key + "> must be finite, got " + text.substr(0, 32));
  return value;
}

// The image file camera_image_filename names: as given (relative to the folder), else
// its file name under camera_images/ or beside the XML (the seed stored absolute paths
// of the machine that recorded).
std::string find_image(const std::string& folder, const std::string& name, const std::string& file) {
  const fs::path given(name);
  std::vector<fs::path> candidates;
  if (given.is_relative()) candidates.push_back(fs::path(folder) / given);
  candidates.push_back(fs::path(folder) / "camera_images" / given.filename());
  candidates.push_back(fs::path(folder) / given.filename());
  for (const fs::path& p : candidates) {
    std::error_code error;
    if (fs::is_regular_file(p, error)) return p.string();
  }
  throw FormatError(file, "its camera image '" + name + "' is missing (looked in " + folder + " and camera_images/)");
}

SeedSample read_sample(const std::string& file, const std::string& folder) {
  SeedSample s;
  s.file = file;
  const std::string bytes = detail::read_file(file, kMaxXmlBytes);
  const auto root = detail::parse_opencv_xml(bytes, file);
  s.label = detail::opencv_string(field(*root, "time_stamp_string_label", file));
  if (!detail::valid_utf8(s.label) || s.label.size() > 256) {
    throw FormatError(file, "<time_stamp_string_label> must be UTF-8 text of at most 256 bytes, got " +
                                std::to_string(s.label.size()) + " bytes" +
                                (detail::valid_utf8(s.label) ? "" : " that are not UTF-8"));
  }
  (void)field(*root, "dir_name", file);
  const double index = number(*root, "data_index", file);
  if (index < 0 || index > 1e15 || index != std::floor(index)) {
    throw FormatError(file, "<data_index> must be an integer >= 0, got " + std::to_string(index));
  }
  s.data_index = static_cast<int64_t>(index);
  s.image = find_image(folder, detail::opencv_string(field(*root, "camera_image_filename", file)), file);
  for (int k = 0; k < 8; ++k) s.ir[k] = number(*root, kIrKeys[k], file);
  for (int k = 0; k < 3; ++k) s.pose[k] = number(*root, kPoseKeys[k], file);
  for (int k = 0; k < 3; ++k) s.command[k] = number(*root, kCommandKeys[k], file);
  return s;
}

// Writes a file inside a staging folder; Staging::publish() forces it to disk.
void write_file(const std::string& path, const std::string& bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(path, "create", errno);
  try {
    detail::write_all(fd, bytes.data(), bytes.size(), path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  if (::close(fd) != 0) throw IoError(path, "close", errno);
}

void remove_quietly(const std::string& path) {
  std::error_code ignored;
  fs::remove_all(path, ignored);
}

// A hidden staging folder beside the destination: what is built there appears under its
// final name in one rename, or not at all.
struct Staging {
  std::string dir;
  explicit Staging(const std::string& parent) {
    dir = (fs::path(parent) / (".mlr-staging-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++)))
              .string();
    remove_quietly(dir);
    if (::mkdir(dir.c_str(), 0755) != 0) throw IoError(dir, "create the folder", errno);
  }
  ~Staging() { remove_quietly(dir); }
  static int& counter() {
    static int n = 0;
    return n;
  }
  /// Forces what was built to disk, then moves it to final_path.
  void publish(const std::string& name, const std::string& final_path) {
    const std::string built = (fs::path(dir) / name).string();
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0 || ::syncfs(fd) != 0) {
      const int err = errno;
      if (fd >= 0) ::close(fd);
      throw IoError(dir, "flush", err);
    }
    ::close(fd);
    if (::rename(built.c_str(), final_path.c_str()) != 0) throw IoError(final_path, "move into place", errno);
    detail::sync_folder(fs::path(final_path).parent_path().string());
  }
};

}  // namespace

const std::vector<std::string>& seed_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k = {"time_stamp_string_label", "dir_name", "data_index", "camera_image_filename"};
    k.insert(k.end(), kIrKeys.begin(), kIrKeys.end());
    k.insert(k.end(), kPoseKeys.begin(), kPoseKeys.end());
    k.insert(k.end(), kCommandKeys.begin(), kCommandKeys.end());
    return k;
  }();
  return keys;
}

bool is_seed_recording(const std::string& folder) {
  std::error_code error;
  if (!fs::is_directory(folder, error)) return false;
  for (fs::directory_iterator it(folder, error), end; !error && it != end; it.increment(error)) {
    if (data_file_number(it->path().filename().string()) >= 0) return true;
  }
  return false;
}

SeedImportReport import_seed(const std::string& folder, const std::string& root, const SeedImportOptions& options,
                             const std::function<void(double)>& progress) {
  if (!(options.rate_hz > 0) || !std::isfinite(options.rate_hz)) {
    throw std::invalid_argument("import_seed: expected a rate > 0 Hz, got " + std::to_string(options.rate_hz));
  }
  if (options.dtype != "float32" && options.dtype != "float64") {
    throw std::invalid_argument("import_seed: expected dtype float32 or float64, got '" + options.dtype + "'");
  }
  std::error_code error;
  if (!fs::is_directory(folder, error)) throw IoError(folder, "open the seed-layout folder", ENOTDIR);
  const std::vector<std::string> files = data_files(folder);
  if (files.empty()) throw FormatError(folder, "not a seed-layout recording: it has no data_*.xml files");
  const std::string label =
      options.label.empty() ? label_of(fs::path(folder).lexically_normal().filename().string()) : options.label;
  const std::string final_path = (fs::path(root) / label).string();
  if (fs::exists(final_path, error)) throw std::invalid_argument("import_seed: " + final_path + " exists already");

  SeedImportReport report;
  auto reject = [&](SeedSample& s, const std::string& problem) {
    if (!options.skip_bad) throw FormatError(s.file, problem);
    report.skipped.push_back(s.file + ": " + problem);
    s.problem = problem;
    s.reported = true;
  };

  // the XML files, all checked before anything is written
  std::vector<SeedSample> samples(files.size());
  detail::parallel_for(static_cast<int64_t>(files.size()), 16, [&](int64_t begin, int64_t end, int) {
    for (int64_t i = begin; i < end; ++i) {
      try {
        samples[i] = read_sample(files[i], folder);
      } catch (const std::exception& e) {
        samples[i].file = files[i];
        const FormatError* format = dynamic_cast<const FormatError*>(&e);
        samples[i].problem = format != nullptr ? format->problem() : e.what();
        if (samples[i].problem.empty()) samples[i].problem = "unreadable";
      }
    }
  });
  for (SeedSample& s : samples) {
    if (!s.problem.empty()) reject(s, s.problem);
  }
  std::stable_sort(samples.begin(), samples.end(), [](const SeedSample& a, const SeedSample& b) {
    return a.data_index < b.data_index;
  });
  for (size_t i = 1; i < samples.size(); ++i) {
    if (samples[i].problem.empty() && samples[i - 1].problem.empty() &&
        samples[i].data_index == samples[i - 1].data_index) {
      reject(samples[i], "data_index " + std::to_string(samples[i].data_index) + " is also in " + samples[i - 1].file);
    }
  }

  fs::create_directories(root, error);
  if (error) throw IoError(root, "create the folder", error.value());
  Staging staging(root);
  std::optional<RecordingWriter> writer;
  Channel camera;
  const int64_t n = static_cast<int64_t>(samples.size());
  // an image whose size is not the first's: one message, whichever batch finds it
  auto other_size = [&camera](const std::string& image, const std::string& size) {
    return "its camera image " + image + " is " + size + ", the first was " + std::to_string(camera.shape[1]) + " x " +
           std::to_string(camera.shape[0]) + " x " + std::to_string(camera.shape[2]);
  };
  for (int64_t batch = 0; batch < n; batch += kBatch) {
    const int64_t batch_end = std::min(n, batch + kBatch);
    // decode the batch's images on all threads: each must be an image, of one size
    detail::parallel_for(batch_end - batch, 1, [&](int64_t begin, int64_t end, int) {
      for (int64_t i = batch + begin; i < batch + end; ++i) {
        SeedSample& s = samples[i];
        if (!s.problem.empty()) continue;
        try {
          s.png = detail::read_file(s.image, kMaxImageBytes);
          // after the first batch, the camera's size is known: checked before decoding, with
          // the message a first-batch image of another size gets below
          if (writer) {
            const detail::ImageHeader header = detail::read_image_header(s.png);
            if (header.known && (header.height != static_cast<uint64_t>(camera.shape[0]) ||
                                 header.width != static_cast<uint64_t>(camera.shape[1]))) {
              s.problem = other_size(s.image, std::to_string(header.width) + " x " + std::to_string(header.height));
              s.png = std::string();  // a rejected sample's bytes are not kept to the end
              continue;
            }
          }
          s.pixels = decode_image(s.png, s.image, writer ? static_cast<int>(camera.shape[0]) : 0,
                                  writer ? static_cast<int>(camera.shape[1]) : 0);
          // 8-bit gray or RGB PNGs are stored as they are; others are re-encoded
          if (read_png_header(s.png).plain(s.pixels.height, s.pixels.width, s.pixels.channels)) {
            s.pixels = Image{s.pixels.height, s.pixels.width, s.pixels.channels, {}};
          }
        } catch (const std::exception& e) {
          s.problem = std::string("its camera image: ") + e.what();
          s.png = std::string();
        }
      }
    });
    for (int64_t i = batch; i < batch_end; ++i) {
      SeedSample& s = samples[i];
      if (!s.problem.empty()) {
        if (!s.reported) reject(s, s.problem);  // an image problem found just now
        continue;
      }
      if (!writer) {
        Schema forklift = Schema::forklift(s.pixels.height, s.pixels.width, options.dtype);
        std::vector<Channel> channels = forklift.channels();
        channels[0] = Channel::image("camera", s.pixels.height, s.pixels.width, s.pixels.channels);
        channels.push_back(Channel::numeric("data_index", {1}, "int64"));
        camera = channels[0];
        writer.emplace(RecordingWriter::create(staging.dir, Schema(channels), label, options.rate_hz,
                                               "seed layout: " + s.label, Durability::parse("close")));
      }
      if (s.pixels.height != camera.shape[0] || s.pixels.width != camera.shape[1] ||
          s.pixels.channels != camera.shape[2]) {
        reject(s, other_size(s.image, std::to_string(s.pixels.width) + " x " + std::to_string(s.pixels.height) +
                                          " x " + std::to_string(s.pixels.channels)));
        continue;
      }
      float ir32[8], pose32[3], command32[3];
      for (int k = 0; k < 8; ++k) ir32[k] = static_cast<float>(s.ir[k]);
      for (int k = 0; k < 3; ++k) pose32[k] = static_cast<float>(s.pose[k]);
      for (int k = 0; k < 3; ++k) command32[k] = static_cast<float>(s.command[k]);
      const bool f64 = options.dtype == "float64";
      const SampleValues values = {s.pixels.pixels.empty() ? nullptr : s.pixels.pixels.data(),
                                   f64 ? static_cast<const void*>(s.ir) : ir32,
                                   f64 ? static_cast<const void*>(s.pose) : pose32,
                                   f64 ? static_cast<const void*>(s.command) : command32, &s.data_index};
      const double time_stamp = static_cast<double>(s.data_index) / options.rate_hz;
      try {
        if (s.pixels.pixels.empty()) {
          writer->append_png(values, {s.png}, time_stamp);
        } else {
          writer->append(values, time_stamp);
        }
      } catch (const std::invalid_argument& e) {
        reject(s, e.what());
        continue;
      }
      ++report.samples;
      s.png.clear();
      s.png.shrink_to_fit();
      s.pixels = Image{};
    }
    if (progress) progress(static_cast<double>(batch_end) / static_cast<double>(n));
  }
  if (!writer) throw FormatError(folder, "no readable sample: " + (report.skipped.empty() ? "" : report.skipped[0]));
  writer->close();
  staging.publish(label, final_path);
  report.recording = final_path;
  return report;
}

std::string export_seed(const RecordingReader& recording, const std::string& dest,
                        const std::function<void(double)>& progress) {
  const Schema& schema = recording.schema();
  auto need = [&](const std::string& name, bool image, int64_t size) {
    const int at = schema.find(name);
    const bool ok = at >= 0 && schema.channels()[at].is_image() == image &&
                    (image || schema.channels()[at].size() == size);
    if (!ok) {
      throw std::invalid_argument("export_seed: " + recording.path() + " needs the forklift's channel '" + name +
                                  "' (" + (image ? "an image" : std::to_string(size) + " values") + ")" +
                                  (at < 0 ? ", it has none" : ", it has another kind"));
    }
  };
  need("camera", true, 0);
  need("ir", false, 8);
  need("pose", false, 3);
  // the command channel, "action" (older recordings: "command")
  const std::string action = schema.find("action") >= 0 ? "action" : "command";
  need(action, false, 3);
  const int64_t n = recording.size();
  const std::vector<double> ir = recording.numeric("ir");
  const std::vector<double> pose = recording.numeric("pose");
  const std::vector<double> command = recording.numeric(action);
  std::vector<double> data_index;
  const int index_channel = schema.find("data_index");
  if (index_channel >= 0 && !schema.channels()[index_channel].is_image() && schema.channels()[index_channel].size() == 1) {
    data_index = recording.numeric("data_index");
  } else {
    for (int64_t i = 0; i < n; ++i) data_index.push_back(static_cast<double>(recording.index(i)));
  }
  for (int64_t i = 0; i < n; ++i) {
    if (!(data_index[i] >= 0 && data_index[i] <= 2147483647.0 && data_index[i] == std::floor(data_index[i]))) {
      throw std::invalid_argument("export_seed: sample " + std::to_string(recording.index(i)) +
                                  ": data_index must be an integer in [0, 2^31), got " + std::to_string(data_index[i]));
    }
  }
  const std::string label = recording.info().label;
  const std::string final_path = (fs::path(dest) / label).string();
  std::error_code error;
  if (fs::exists(final_path, error)) throw std::invalid_argument("export_seed: " + final_path + " exists already");
  fs::create_directories(dest, error);
  if (error) throw IoError(dest, "create the folder", error.value());
  Staging staging(dest);
  const fs::path out = fs::path(staging.dir) / label;
  fs::create_directories(out / "camera_images", error);
  if (error) throw IoError((out / "camera_images").string(), "create the folder", error.value());

  detail::parallel_for(n, 8, [&](int64_t begin, int64_t end, int) {
    for (int64_t i = begin; i < end; ++i) {
      char name[64];
      const int k = static_cast<int>(data_index[i]);
      std::snprintf(name, sizeof name, "camera_images/camera_image_%04d.png", k);
      const std::string image_name = name;
      write_file((out / image_name).string(), recording.image_file("camera", i));
      std::string xml;
      try {
        cv::FileStorage fs(".xml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
        fs << "time_stamp_string_label" << label;
        fs << "dir_name" << label;
        fs << "data_index" << k;
        fs << "camera_image_filename" << image_name;
        for (int j = 0; j < 8; ++j) fs << kIrKeys[j] << ir[i * 8 + j];
        for (int j = 0; j < 3; ++j) fs << kPoseKeys[j] << pose[i * 3 + j];
        for (int j = 0; j < 3; ++j) fs << kCommandKeys[j] << command[i * 3 + j];
        xml = fs.releaseAndGetString();
      } catch (const cv::Exception& e) {
        throw IoError(out.string(), std::string("write a sample file (") + e.what() + ")", EIO);
      }
      std::snprintf(name, sizeof name, "data_%04d.xml", k);
      write_file((out / name).string(), xml);
    }
  });
  if (progress) progress(1.0);
  staging.publish(label, final_path);
  return final_path;
}

}  // namespace mlr
