// The seed author's layout: folders written by OpenCV's own FileStorage load, the round
// trips native -> seed -> native and seed -> native -> seed keep every seed field
// exactly, and damaged folders give FormatError (or a report), never a crash.
#include "mlr/seed_layout.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_data.h"

namespace mlr {
namespace {

namespace fs = std::filesystem;
using testing::read_bytes;
using testing::TempDir;
using testing::throws_with;
using testing::write_bytes;

constexpr int kSeedHeight = 14, kSeedWidth = 18;

// What the seed wrote for one sample.
struct SeedValues {
  int data_index;
  double ir[8], pose[3], command[3];
};

SeedValues values_of(int data_index) {
  testing::Rng rng(static_cast<uint64_t>(data_index) + 7);
  SeedValues v{data_index, {}, {}, {}};
  for (double& x : v.ir) x = rng.uniform(0.05, 4.0);
  v.pose[0] = rng.uniform(-10, 10);
  v.pose[1] = rng.uniform(-10, 10);
  v.pose[2] = rng.uniform(-M_PI, M_PI);
  v.command[0] = rng.uniform(-0.5, 1.0);
  v.command[1] = rng.uniform(-1, 1);
  v.command[2] = 1.0 / 3.0 + data_index;  // needs all 17 digits
  return v;
}

cv::Mat image_of(int data_index) {
  cv::Mat bgr(kSeedHeight, kSeedWidth, CV_8UC3);
  for (int y = 0; y < kSeedHeight; ++y) {
    for (int x = 0; x < kSeedWidth; ++x) {
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(x * 13 + data_index), static_cast<uint8_t>(y * 17),
                                          static_cast<uint8_t>((x + y + data_index) * 5));
    }
  }
  return bgr;
}

const char* const kIr[8] = {"front", "l", "ll", "lll", "rear", "rrr", "rr", "r"};

// One sample the way the seed's recorder wrote it: cv::FileStorage to data_%04d.xml and
// cv::imwrite to camera_images/camera_image_%04d.png. `image_name` overrides the name
// stored in camera_image_filename.
void write_seed_sample(const fs::path& folder, const std::string& label, const SeedValues& v,
                       const std::string& image_name = "") {
  fs::create_directories(folder / "camera_images");
  char name[64];
  std::snprintf(name, sizeof name, "camera_images/camera_image_%04d.png", v.data_index);
  ASSERT_TRUE(cv::imwrite((folder / name).string(), image_of(v.data_index)));
  char xml[32];
  std::snprintf(xml, sizeof xml, "data_%04d.xml", v.data_index);
  cv::FileStorage fs((folder / xml).string(), cv::FileStorage::WRITE);
  ASSERT_TRUE(fs.isOpened());
  fs << "time_stamp_string_label" << label;
  fs << "dir_name" << folder.string();
  fs << "data_index" << v.data_index;
  fs << "camera_image_filename" << (image_name.empty() ? std::string(name) : image_name);
  for (int k = 0; k < 8; ++k) fs << std::string("ir_distance_") + kIr[k] + "_value" << v.ir[k];
  fs << "pose_x" << v.pose[0] << "pose_y" << v.pose[1] << "pose_yaw" << v.pose[2];
  fs << "desired_velocity" << v.command[0] << "desired_angular_velocity" << v.command[1]
     << "desired_fork_position" << v.command[2];
  fs.release();
}

// A seed-layout recording of `n` samples with data indices first, first + 1, ...
fs::path write_seed_folder(const fs::path& parent, const std::string& label, int n, int first = 1) {
  const fs::path folder = parent / label;
  for (int i = 0; i < n; ++i) write_seed_sample(folder, label, values_of(first + i));
  return folder;
}

void expect_matches_seed(const RecordingReader& r, int n, int first) {
  ASSERT_EQ(r.size(), n);
  const std::vector<double> ir = r.numeric("ir"), pose = r.numeric("pose"), command = r.numeric("action"),
                            index = r.numeric("data_index");
  for (int i = 0; i < n; ++i) {
    const SeedValues v = values_of(first + i);
    EXPECT_EQ(index[i], v.data_index);
    EXPECT_EQ(r.time_stamp(i), v.data_index);  // 1 Hz
    for (int k = 0; k < 8; ++k) EXPECT_EQ(ir[i * 8 + k], v.ir[k]) << "sample " << i << " ir " << k;
    for (int k = 0; k < 3; ++k) EXPECT_EQ(pose[i * 3 + k], v.pose[k]);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(command[i * 3 + k], v.command[k]);
    const Image image = r.image("camera", i);
    cv::Mat rgb;
    cv::cvtColor(image_of(v.data_index), rgb, cv::COLOR_BGR2RGB);
    ASSERT_EQ(image.height, kSeedHeight);
    ASSERT_EQ(image.channels, 3);
    EXPECT_EQ(std::memcmp(image.pixels.data(), rgb.data, image.pixels.size()), 0) << "sample " << i;
  }
}

TEST(SeedLayout, AFolderWrittenByFileStorageLoads) {
  TempDir dir;
  const fs::path seed = write_seed_folder(dir.path() / "seed", "2016-05-12 10:00:00", 12);
  ASSERT_TRUE(is_seed_recording(seed.string()));
  const SeedImportReport report = import_seed(seed.string(), dir.file("native"));
  EXPECT_EQ(report.samples, 12);
  EXPECT_TRUE(report.skipped.empty());
  EXPECT_EQ(fs::path(report.recording).filename(), "2016-05-12_10_00_00");  // a valid native label
  const RecordingReader r = RecordingReader::open(report.recording);
  EXPECT_TRUE(r.issues().empty());
  EXPECT_TRUE(r.check().empty());
  EXPECT_EQ(r.schema().channel("ir").dtype, "float64");
  expect_matches_seed(r, 12, 1);
  // nothing but the recording is left under the root
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir.path() / "native")) entries += e.is_directory() ? 1 : 100;
  EXPECT_EQ(entries, 1);
}

TEST(SeedLayout, SamplesGoInDataIndexOrderAndImagesAreFoundByName) {
  TempDir dir;
  const fs::path seed = dir.path() / "rec";
  // written out of order, one of them naming its image by an absolute path on the
  // machine that recorded it
  for (int k : {9, 3, 11, 5}) {
    write_seed_sample(seed, "rec", values_of(k),
                      k == 5 ? "/home/someone/finroc/rec/camera_images/camera_image_0005.png" : "");
  }
  const SeedImportReport report = import_seed(seed.string(), dir.file("native"));
  const RecordingReader r = RecordingReader::open(report.recording);
  const std::vector<double> index = r.numeric("data_index");
  EXPECT_EQ(index, (std::vector<double>{3, 5, 9, 11}));
  EXPECT_EQ(r.time_stamp(1), 5.0);
}

TEST(SeedLayout, FloatThirtyTwoAndTheRateAreOptions) {
  TempDir dir;
  const fs::path seed = write_seed_folder(dir.path(), "s", 3, 0);
  SeedImportOptions options;
  options.dtype = "float32";
  options.rate_hz = 4;
  options.label = "mine";
  const RecordingReader r = RecordingReader::open(import_seed(seed.string(), dir.file("n"), options).recording);
  EXPECT_EQ(r.info().label, "mine");
  EXPECT_EQ(r.schema().channel("pose").dtype, "float32");
  EXPECT_EQ(r.numeric("pose")[0], static_cast<double>(static_cast<float>(values_of(0).pose[0])));
  EXPECT_EQ(r.time_stamp(2), 0.5);
  options.dtype = "int8";
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { import_seed(seed.string(), dir.file("m"), options); },
                                                 "float32 or float64"));
  options.dtype = "float64";
  options.rate_hz = 0;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { import_seed(seed.string(), dir.file("m"), options); },
                                                 "rate > 0"));
}

// native (float32 and float64) -> seed -> native keeps every seed field and the images'
// bytes; and the export is what the seed's own FileStorage code reads
TEST(SeedLayout, NativeToSeedToNativeIsLossless) {
  for (const std::string dtype : {"float32", "float64"}) {
    TempDir dir;
    const Schema schema = Schema::forklift(kSeedHeight, kSeedWidth, dtype);
    std::vector<std::vector<double>> written;
    {
      RecordingWriter w = RecordingWriter::create(dir.file("native"), schema, "2026-12-13_10-00-00");
      testing::Rng rng(3);
      for (int i = 0; i < 20; ++i) {
        cv::Mat rgb;
        cv::cvtColor(image_of(i), rgb, cv::COLOR_BGR2RGB);
        std::vector<double> v(14);
        for (double& x : v) x = rng.uniform(-5, 5);
        v[13] = i == 0 ? std::numeric_limits<double>::denorm_min() : v[13];
        v[12] = i == 1 ? 0.0 : v[12];  // (FileStorage writes -0 as 0)
        std::vector<float> f(v.begin(), v.end());
        if (dtype == "float32") {
          for (size_t k = 0; k < v.size(); ++k) v[k] = f[k];
        }
        written.push_back(v);
        const void* base = dtype == "float32" ? static_cast<const void*>(f.data()) : v.data();
        const size_t item = dtype == "float32" ? 4 : 8;
        const auto* b = static_cast<const uint8_t*>(base);
        w.append({rgb.data, b, b + 8 * item, b + 11 * item}, 1000.0 + i);
      }
    }
    const RecordingReader native = RecordingReader::open(dir.file("native/2026-12-13_10-00-00"));
    const std::string seed = export_seed(native, dir.file("seed"));
    EXPECT_EQ(seed, dir.file("seed/2026-12-13_10-00-00"));
    EXPECT_TRUE(fs::exists(seed + "/data_0019.xml"));
    EXPECT_TRUE(fs::exists(seed + "/camera_images/camera_image_0019.png"));

    // the seed's code: cv::FileStorage and cv::imread. The text holds every double
    // exactly (17 digits), but OpenCV's reader rounds the last bit now and then and
    // flushes subnormals to zero; mlr's reader is exact (checked below)
    const auto near = [](double a, double b) { return std::abs(a - b) <= 4e-16 * std::abs(b) + 1e-300; };
    for (int i = 0; i < 20; ++i) {
      char name[64];
      std::snprintf(name, sizeof name, "/data_%04d.xml", i);
      cv::FileStorage fs(seed + name, cv::FileStorage::READ);
      ASSERT_TRUE(fs.isOpened());
      EXPECT_EQ(static_cast<std::string>(fs["time_stamp_string_label"]), "2026-12-13_10-00-00");
      EXPECT_EQ(static_cast<int>(fs["data_index"]), i);
      EXPECT_TRUE(near(static_cast<double>(fs["ir_distance_rear_value"]), written[i][4]));
      EXPECT_TRUE(near(static_cast<double>(fs["pose_yaw"]), written[i][10]));
      EXPECT_TRUE(near(static_cast<double>(fs["desired_fork_position"]), written[i][13]));
      const std::string image = seed + "/" + static_cast<std::string>(fs["camera_image_filename"]);
      const cv::Mat bgr = cv::imread(image, cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(bgr.empty()) << image;
      EXPECT_EQ(cv::norm(bgr, image_of(i), cv::NORM_INF), 0);
    }

    const RecordingReader back = RecordingReader::open(import_seed(seed, dir.file("back")).recording);
    ASSERT_EQ(back.size(), 20);
    const std::vector<double> ir = back.numeric("ir"), pose = back.numeric("pose"), command = back.numeric("action");
    for (int i = 0; i < 20; ++i) {
      for (int k = 0; k < 8; ++k) EXPECT_EQ(ir[i * 8 + k], written[i][k]);
      for (int k = 0; k < 3; ++k) EXPECT_EQ(pose[i * 3 + k], written[i][8 + k]);
      for (int k = 0; k < 3; ++k) EXPECT_EQ(command[i * 3 + k], written[i][11 + k]);
      EXPECT_EQ(back.index(i), native.index(i));
      EXPECT_EQ(read_bytes(back.image_path("camera", i)), read_bytes(native.image_path("camera", i)));
    }
  }
}

// seed -> native -> seed writes the same values under the same names
TEST(SeedLayout, SeedToNativeToSeedKeepsTheFields) {
  TempDir dir;
  const fs::path seed = write_seed_folder(dir.path() / "a", "rec-1", 6, 40);
  const std::string native = import_seed(seed.string(), dir.file("native")).recording;
  const std::string again = export_seed(RecordingReader::open(native), dir.file("b"));
  for (int k = 40; k < 46; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "/data_%04d.xml", k);
    cv::FileStorage a((seed.string() + name), cv::FileStorage::READ), b(again + name, cv::FileStorage::READ);
    ASSERT_TRUE(b.isOpened()) << again + name;
    for (const std::string& key : seed_keys()) {
      if (key == "dir_name" || key == "camera_image_filename") continue;
      if (key == "time_stamp_string_label") {
        EXPECT_EQ(static_cast<std::string>(b[key]), "rec-1");
      } else {
        EXPECT_EQ(static_cast<double>(a[key]), static_cast<double>(b[key])) << key;
      }
    }
  }
}

TEST(SeedLayout, EveryTruncationOfASampleFileIsAnErrorOrSkipped) {
  TempDir dir;
  const fs::path seed = write_seed_folder(dir.path(), "t", 3, 0);
  const std::string file = (seed / "data_0001.xml").string();
  const std::string whole = read_bytes(file);
  const size_t complete = whole.rfind("</opencv_storage>") + std::string("</opencv_storage>").size();
  int format_errors = 0;
  for (size_t cut = 0; cut < complete; ++cut) {
    write_bytes(file, whole.substr(0, cut));
    std::string message;
    const testing::Outcome strict = testing::outcome_of(
        [&] { import_seed(seed.string(), dir.file("strict")); }, &message);
    // every prefix lacks the closing tag, so none is accepted
    ASSERT_EQ(strict, testing::Outcome::kFormatError) << "cut at " << cut << ": " << message;
    ASSERT_FALSE(fs::exists(dir.file("strict/t"))) << "a failed import left a recording behind";
    ++format_errors;
    if (cut % 97 == 0) {
      SeedImportOptions options;
      options.skip_bad = true;
      const SeedImportReport report = import_seed(seed.string(), dir.file("lenient"), options);
      EXPECT_EQ(report.samples, 2);
      ASSERT_EQ(report.skipped.size(), 1u);
      EXPECT_NE(report.skipped[0].find("data_0001.xml"), std::string::npos);
      fs::remove_all(report.recording);
    }
  }
  EXPECT_EQ(format_errors, static_cast<int>(complete));
}

TEST(SeedLayout, BadSamplesAreNamedOrSkipped) {
  struct Case {
    const char* what;
    std::function<void(const fs::path&)> damage;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"a NaN command",
       [](const fs::path& f) {
         std::string x = read_bytes((f / "data_0002.xml").string());
         const size_t at = x.find("<desired_velocity>");
         const size_t end = x.find("</desired_velocity>");
         x.replace(at, end - at, "<desired_velocity>.Nan");
         write_bytes((f / "data_0002.xml").string(), x);
       },
       "<desired_velocity> must be a number"},
      {"a label that is not UTF-8",
       [](const fs::path& f) {
         std::string x = read_bytes((f / "data_0002.xml").string());
         const size_t at = x.find("<time_stamp_string_label>") + std::strlen("<time_stamp_string_label>");
         x.replace(at, x.find("</time_stamp_string_label>") - at, "b\xe0");
         write_bytes((f / "data_0002.xml").string(), x);
       },
       "<time_stamp_string_label> must be UTF-8 text"},
      {"a missing key",
       [](const fs::path& f) {
         std::string x = read_bytes((f / "data_0002.xml").string());
         const size_t at = x.find("<pose_y>");
         x.erase(at, x.find("\n", at) - at);
         write_bytes((f / "data_0002.xml").string(), x);
       },
       "has no <pose_y>"},
      {"a missing image", [](const fs::path& f) { fs::remove(f / "camera_images/camera_image_0002.png"); },
       "is missing"},
      {"an image of another size",
       [](const fs::path& f) {
         cv::imwrite((f / "camera_images/camera_image_0002.png").string(), cv::Mat(5, 5, CV_8UC3, cv::Scalar(1)));
       },
       "the first was"},
      {"an image that is not an image",
       [](const fs::path& f) { write_bytes((f / "camera_images/camera_image_0002.png").string(), "not a png"); },
       "camera image"},
      {"a duplicate data index",
       [](const fs::path& f) { fs::copy_file(f / "data_0002.xml", f / "data_0099.xml"); }, "is also in"},
      {"a folder named like a sample file", [](const fs::path& f) { fs::create_directories(f / "data_0050.xml"); },
       "data_0050.xml"},
      {"foreign XML", [](const fs::path& f) { write_bytes((f / "data_0002.xml").string(), "<html></html>"); },
       "<?xml"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    TempDir dir;
    const fs::path seed = write_seed_folder(dir.path(), "b", 4, 0);
    c.damage(seed);
    EXPECT_TRUE(throws_with<FormatError>([&] { import_seed(seed.string(), dir.file("strict")); }, c.message));
    EXPECT_FALSE(fs::exists(dir.file("strict/b")));
    SeedImportOptions options;
    options.skip_bad = true;
    const SeedImportReport report = import_seed(seed.string(), dir.file("lenient"), options);
    ASSERT_EQ(report.skipped.size(), 1u);
    EXPECT_NE(report.skipped[0].find(c.message), std::string::npos) << report.skipped[0];
    // the duplicate and the folder are extra files: the four samples are all there
    const bool extra = std::string(c.what) == "a duplicate data index" || std::string(c.what).find("folder") != std::string::npos;
    EXPECT_EQ(report.samples, extra ? 4 : 3);
    EXPECT_TRUE(RecordingReader::open(report.recording).check().empty());
  }
}

// images are decoded 32 at a time; after the first batch the size is checked from the
// header, before decoding: the message is the same in either batch
TEST(SeedLayout, AnImageOfAnotherSizeGetsOneMessageWhicheverBatchFindsIt) {
  for (const int odd : {3, 40}) {
    SCOPED_TRACE(odd);
    TempDir dir;
    const fs::path seed = write_seed_folder(dir.path(), "b", 45, 0);
    char name[64];
    std::snprintf(name, sizeof name, "camera_images/camera_image_%04d.png", odd);
    cv::imwrite((seed / name).string(), cv::Mat(5, 7, CV_8UC3, cv::Scalar(1)));
    const std::string expected = "is 7 x 5";
    EXPECT_TRUE(throws_with<FormatError>([&] { import_seed(seed.string(), dir.file("strict")); },
                                         "the first was 18 x 14 x 3"));
    SeedImportOptions options;
    options.skip_bad = true;
    const SeedImportReport report = import_seed(seed.string(), dir.file("lenient"), options);
    ASSERT_EQ(report.skipped.size(), 1u);
    EXPECT_NE(report.skipped[0].find(expected), std::string::npos) << report.skipped[0];
    EXPECT_NE(report.skipped[0].find("the first was 18 x 14 x 3"), std::string::npos) << report.skipped[0];
    EXPECT_EQ(report.samples, 44);
  }
}

TEST(SeedLayout, ImportRefusesWhatIsNotThere) {
  TempDir dir;
  fs::create_directories(dir.path() / "empty");
  EXPECT_FALSE(is_seed_recording(dir.file("empty")));
  EXPECT_TRUE(throws_with<FormatError>([&] { import_seed(dir.file("empty"), dir.file("n")); }, "no data_*.xml"));
  EXPECT_TRUE(throws_with<IoError>([&] { import_seed(dir.file("nowhere"), dir.file("n")); }, "nowhere"));
  const fs::path seed = write_seed_folder(dir.path(), "x", 2, 0);
  import_seed(seed.string(), dir.file("n"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { import_seed(seed.string(), dir.file("n")); }, "exists"));
}

TEST(SeedLayout, ExportNeedsTheForkliftsChannelsAndIntactImages) {
  TempDir dir;
  {
    RecordingWriter w = RecordingWriter::create(dir.file("n"), Schema({Channel::numeric("speed", {1})}), "other");
    const float v = 1;
    w.append({&v});
  }
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { export_seed(RecordingReader::open(dir.file("n/other")), dir.file("s")); }, "'camera'"));
  const fs::path seed = write_seed_folder(dir.path(), "f", 3, 0);
  const std::string native = import_seed(seed.string(), dir.file("n")).recording;
  write_bytes(RecordingReader::open(native).image_path("camera", 1), "damaged");
  EXPECT_TRUE(throws_with<FormatError>([&] { export_seed(RecordingReader::open(native), dir.file("s")); },
                                       "differs from what was recorded"));
  EXPECT_FALSE(fs::exists(dir.file("s/f")));
  for (const auto& e : fs::directory_iterator(dir.file("s"))) ADD_FAILURE() << "left behind: " << e.path();
}

}  // namespace
}  // namespace mlr
