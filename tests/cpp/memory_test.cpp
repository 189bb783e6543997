// Tests Memory (memory.cpp): opening a root of recordings, provenance and checksum, and
// inputs() and outputs() against a naive oracle (each image decoded with decode_image
// and transformed by hand, as preprocess.cpp defines it), with damaged images.
#include "mlr/memory.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <typeinfo>
#include <utility>
#include <vector>

#include "crc32c.h"
#include "mlr/error.h"
#include "mlr/images.h"
#include "mlr/parallel.h"
#include "test_data.h"

namespace mlr {
namespace {

namespace fs = std::filesystem;
using testing::read_bytes;
using testing::Rng;
using testing::throws_with;
using testing::write_bytes;
using Kind = RecordingIssue::Kind;

constexpr int kHeight = 12, kWidth = 16;

using testing::DefaultThreads;

// one sample of the forklift's schema
struct ForkliftSample {
  std::vector<uint8_t> camera;  // kHeight x kWidth x 3 RGB
  std::array<float, 8> ir;
  std::array<float, 3> pose, command;
  double time_stamp;
};

struct WrittenForklift {
  std::string label, path;
  std::vector<ForkliftSample> samples;
};

// n random samples into root/label; time stamps 1000 + seed + i / 4, exact
WrittenForklift write_forklift(const std::string& root, const std::string& label, int n, uint64_t seed) {
  RecordingWriter w = RecordingWriter::create(root, Schema::forklift(kHeight, kWidth), label, 10, "test",
                                              Durability::parse("close"));
  Rng rng(seed);
  WrittenForklift out{label, w.path(), {}};
  for (int i = 0; i < n; ++i) {
    ForkliftSample s;
    s.camera.resize(kHeight * kWidth * 3);
    for (auto& p : s.camera) p = static_cast<uint8_t>(rng.integer(0, 255));
    for (auto& v : s.ir) v = static_cast<float>(rng.uniform(0, 4));
    for (auto& v : s.pose) v = static_cast<float>(rng.uniform(-10, 10));
    for (auto& v : s.command) v = static_cast<float>(rng.uniform(-1, 1));
    s.time_stamp = 1000.0 + static_cast<double>(seed) + i * 0.25;
    w.append({s.camera.data(), s.ir.data(), s.pose.data(), s.command.data()}, s.time_stamp);
    out.samples.push_back(std::move(s));
  }
  w.close();
  return out;
}

// the rows Memory should have: (recording, sample) in order, leaving out `excluded`
struct Row {
  const WrittenForklift* recording;
  int64_t index;
};

std::vector<Row> rows_of(const std::vector<const WrittenForklift*>& recordings,
                         const std::set<std::pair<std::string, int64_t>>& excluded = {}) {
  std::vector<Row> rows;
  for (const WrittenForklift* w : recordings) {
    for (int64_t i = 0; i < static_cast<int64_t>(w->samples.size()); ++i) {
      if (!excluded.count({w->label, i})) rows.push_back({w, i});
    }
  }
  return rows;
}

std::string image_file(const WrittenForklift& w, int64_t index) {
  char name[32];
  std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(index));
  return (fs::path(w.path) / "images" / "camera" / name).string();
}

// the oracle's image: the file decoded with mlr's own decoder, then converted to gray
// (cv::cvtColor RGB2GRAY) and resized (cv::resize INTER_AREA) unless the size is kept
std::vector<uint8_t> transformed_by_hand(const WrittenForklift& w, int64_t index, bool gray, int height,
                                         int width) {
  const std::string file = image_file(w, index);
  const Image image = decode_image(read_bytes(file), file);
  EXPECT_EQ(image.pixels, w.samples[index].camera) << "PNG is lossless: " << file;
  cv::Mat in(image.height, image.width, CV_8UC(image.channels), const_cast<uint8_t*>(image.pixels.data()));
  cv::Mat converted = in;
  if (gray) cv::cvtColor(in, converted, cv::COLOR_RGB2GRAY);
  cv::Mat out;
  if (height == image.height && width == image.width) {
    out = converted.clone();
  } else {
    cv::resize(converted, out, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  }
  return std::vector<uint8_t>(out.data, out.data + out.total() * out.elemSize());
}

// a buffer of n values with guard values after it; check() says they were not touched
template <typename T>
struct Guarded {
  explicit Guarded(size_t n) : size(n), values(n + 16, static_cast<T>(77)) {}
  T* data() { return values.data(); }
  void check() const {
    for (size_t i = size; i < values.size(); ++i)
      EXPECT_EQ(values[i], static_cast<T>(77)) << "wrote past the end";
  }
  size_t size;
  std::vector<T> values;
};

// a root of two recordings, opened out of order, and folders Memory must not take
struct TwoRecordings {
  testing::TempDir dir;
  std::string root = dir.file("memory");
  WrittenForklift a, b;
  TwoRecordings(int na = 4, int nb = 3) {
    b = write_forklift(root, "2026-01-02_10-00-00", nb, 2);
    a = write_forklift(root, "2026-01-01_10-00-00", na, 1);
  }
  std::vector<const WrittenForklift*> both() const { return {&a, &b}; }
};

// ---- opening ----

// recordings in name order; hidden folders ignored; other folders listed in skipped()
TEST(Memory, OpensRecordingsInOrder) {
  TwoRecordings m;
  // a valid recording in a hidden folder, a folder with no metadata, one with bad
  // metadata, and a plain file
  const WrittenForklift hidden = write_forklift(m.dir.file("elsewhere"), "hidden", 2, 9);
  fs::rename(hidden.path, fs::path(m.root) / ".cache");
  fs::create_directories(fs::path(m.root) / "notes");
  fs::create_directories(fs::path(m.root) / "broken");
  write_bytes((fs::path(m.root) / "broken" / "recording.json").string(), "{not json");
  write_bytes((fs::path(m.root) / "README.txt").string(), "not a folder");
  // a writer stopped between its metadata and its journal
  fs::create_directories(fs::path(m.root) / "half");
  fs::copy_file(fs::path(m.a.path) / "recording.json", fs::path(m.root) / "half" / "recording.json");

  const Memory memory = Memory::open(m.root);
  EXPECT_EQ(memory.root(), m.root);
  ASSERT_EQ(memory.recordings().size(), 2u);
  EXPECT_EQ(memory.recordings()[0].info().label, m.a.label);
  EXPECT_EQ(memory.recordings()[1].info().label, m.b.label);
  EXPECT_EQ(memory.size(), 7);
  EXPECT_TRUE(memory.issues().empty());
  ASSERT_EQ(memory.skipped().size(), 3u);
  const fs::path root(m.root);
  EXPECT_EQ(memory.skipped()[0].rfind((root / "broken" / "recording.json").string() + ": bad metadata", 0),
            0u)
      << memory.skipped()[0];
  EXPECT_EQ(memory.skipped()[1].rfind((root / "half" / "journal.bin").string() + ": cannot open", 0), 0u)
      << memory.skipped()[1];
  EXPECT_EQ(memory.skipped()[2], (root / "notes").string() + ": not a recording: it has no recording.json");
}

// an empty root is an empty memory; a missing root or a file is an IoError
TEST(Memory, EmptyAndMissingRoots) {
  testing::TempDir dir;
  const Memory empty = Memory::open(dir.path().string());
  EXPECT_EQ(empty.size(), 0);
  EXPECT_TRUE(empty.recordings().empty());
  EXPECT_TRUE(empty.skipped().empty());
  EXPECT_TRUE(empty.provenance().empty());
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { empty.output_size({"action"}); }, "holds no recordings"));
  uint8_t byte = 0;
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { empty.inputs(Preprocess::image(kHeight, kWidth, 3, false), &byte); }, "holds no recordings"));
  EXPECT_THROW(Memory::open(dir.file("missing")), IoError);
  write_bytes(dir.file("file"), "x");
  EXPECT_THROW(Memory::open(dir.file("file")), IoError);
}

// each row's recording label, sample index and time stamp
TEST(Memory, Provenance) {
  TwoRecordings m;
  const Memory memory = Memory::open(m.root);
  const std::vector<Provenance> p = memory.provenance();
  const std::vector<Row> rows = rows_of(m.both());
  ASSERT_EQ(p.size(), rows.size());
  for (size_t r = 0; r < rows.size(); ++r) {
    EXPECT_EQ(p[r].recording, rows[r].recording->label) << r;
    EXPECT_EQ(p[r].index, rows[r].index) << r;
    EXPECT_EQ(p[r].time_stamp, rows[r].recording->samples[rows[r].index].time_stamp) << r;
  }
}

// the checksum is a function of the rows' records: the same when nothing changed,
// different when a record, a recording or the set of rows changes
TEST(Memory, ChecksumFollowsTheRecordings) {
  TwoRecordings m;
  const uint32_t first = Memory::open(m.root).checksum();
  EXPECT_EQ(Memory::open(m.root).checksum(), first);
  std::set<uint32_t> seen{first};

  // the same recordings under another root: the root's path is no part of it
  const std::string same = m.dir.file("same"), relabelled = m.dir.file("relabelled");
  write_forklift(same, "2026-01-01_10-00-00", 4, 1);
  write_forklift(same, "2026-01-02_10-00-00", 3, 2);
  EXPECT_EQ(Memory::open(same).checksum(), first);
  // the same samples under other labels
  write_forklift(relabelled, "2026-01-01_10-00-01", 4, 1);
  write_forklift(relabelled, "2026-01-02_10-00-00", 3, 2);
  EXPECT_TRUE(seen.insert(Memory::open(relabelled).checksum()).second) << "a label changed nothing";

  // one value of one record rewritten, its checksum made to fit: a valid, different record
  const std::string journal = m.b.path + "/journal.bin";
  const std::string original = read_bytes(journal);
  const size_t R = 24 + 16 + 4 * (8 + 3 + 3) + 4;
  const size_t record = 64 + 1 * R;
  const size_t command = record + 24 + 16 + 4 * (8 + 3);
  std::string bytes = original;
  const float faster = 0.75f;
  std::memcpy(bytes.data() + command, &faster, 4);
  const uint32_t crc = detail::crc32c_portable(bytes.data() + record, R - 4);
  std::memcpy(bytes.data() + record + R - 4, &crc, 4);
  write_bytes(journal, bytes);
  {
    const Memory memory = Memory::open(m.root);
    ASSERT_TRUE(memory.issues().empty()) << memory.issues()[0].message;
    ASSERT_EQ(memory.size(), 7);
    EXPECT_EQ(memory.outputs({"action"})[(4 + 1) * 3], faster);
    EXPECT_TRUE(seen.insert(memory.checksum()).second) << "a rewritten record left the checksum as it was";
  }
  // the same record corrupt: it is skipped, a row fewer
  bytes[command] ^= 1;
  write_bytes(journal, bytes);
  {
    const Memory memory = Memory::open(m.root);
    ASSERT_EQ(memory.size(), 6);
    EXPECT_TRUE(seen.insert(memory.checksum()).second) << "a skipped row left the checksum as it was";
  }
  write_bytes(journal, original);
  EXPECT_EQ(Memory::open(m.root).checksum(), first);
  // another recording
  write_forklift(m.root, "2026-01-03_10-00-00", 1, 3);
  EXPECT_TRUE(seen.insert(Memory::open(m.root).checksum()).second)
      << "a new recording left the checksum as it was";
  fs::remove_all(fs::path(m.root) / "2026-01-03_10-00-00");
  EXPECT_EQ(Memory::open(m.root).checksum(), first);
}

// ---- inputs ----

struct ImageCase {
  bool gray;
  int height, width;  // 0 x 0: the source size
};
constexpr ImageCase kImageCases[] = {
    {true, 6, 8}, {false, 5, 7}, {true, 0, 0}, {false, 0, 0}, {false, 24, 20}};

std::string describe(const ImageCase& c) {
  return std::string(c.gray ? "gray " : "colour ") + std::to_string(c.height) + " x " +
         std::to_string(c.width);
}

// image transforms as uint8: row r is the r-th sample's image, decoded and transformed by hand
TEST(Memory, ImageInputsUint8) {
  DefaultThreads restore;
  TwoRecordings m(9, 6);
  const Memory memory = Memory::open(m.root);
  const std::vector<Row> rows = rows_of(m.both());
  for (int threads : {1, 3}) {
    set_num_threads(threads);
    for (const ImageCase& c : kImageCases) {
      SCOPED_TRACE(describe(c) + ", " + std::to_string(threads) + " threads");
      const Preprocess p = Preprocess::image(kHeight, kWidth, 3, c.gray, c.height, c.width);
      EXPECT_FALSE(memory.inputs_are_float(p));
      const size_t d = static_cast<size_t>(p.output_size());
      Guarded<uint8_t> out(rows.size() * d);
      memory.inputs(p, out.data());
      out.check();
      for (size_t r = 0; r < rows.size(); ++r) {
        const std::vector<uint8_t> expected =
            transformed_by_hand(*rows[r].recording, rows[r].index, c.gray, p.height(), p.width());
        ASSERT_EQ(expected.size(), d);
        EXPECT_TRUE(std::equal(expected.begin(), expected.end(), out.values.begin() + r * d)) << "row " << r;
      }
    }
  }
}

// a range of rows (a cache written a chunk at a time): the same rows, nothing beyond
// them written, and ranges outside the memory refused
TEST(Memory, InputsOfARangeOfRows) {
  TwoRecordings m(9, 6);
  const Memory memory = Memory::open(m.root);
  const Preprocess p = Preprocess::image(kHeight, kWidth, 3, true);
  const int64_t d = p.output_size(), t = memory.size();
  std::vector<uint8_t> whole(static_cast<size_t>(t * d));
  memory.inputs(p, whole.data());
  for (auto [first, count] : {std::pair<int64_t, int64_t>{0, 4}, {4, 7}, {11, 4}, {15, 0}}) {
    SCOPED_TRACE("rows " + std::to_string(first) + " + " + std::to_string(count));
    Guarded<uint8_t> out(static_cast<size_t>(count * d));
    memory.inputs(p, first, count, out.data());
    out.check();
    EXPECT_TRUE(std::equal(out.values.begin(), out.values.begin() + count * d, whole.begin() + first * d));
    Guarded<float> floats(static_cast<size_t>(count * d));
    memory.inputs(p, first, count, floats.data());
    floats.check();
    for (int64_t i = 0; i < count * d; ++i) ASSERT_EQ(floats.values[i], whole[first * d + i]);
  }
  uint8_t byte = 0;
  EXPECT_THROW(memory.inputs(p, -1, 1, &byte), std::out_of_range);
  EXPECT_THROW(memory.inputs(p, 14, 2, &byte), std::out_of_range);
  EXPECT_THROW(memory.inputs(p, 16, 0, &byte), std::out_of_range);
}

// the same transforms as float32: the same numbers
TEST(Memory, ImageInputsFloat) {
  TwoRecordings m;
  const Memory memory = Memory::open(m.root);
  const std::vector<Row> rows = rows_of(m.both());
  for (const ImageCase& c : kImageCases) {
    SCOPED_TRACE(describe(c));
    const Preprocess p = Preprocess::image(kHeight, kWidth, 3, c.gray, c.height, c.width, "camera");
    const size_t d = static_cast<size_t>(p.output_size());
    Guarded<float> out(rows.size() * d);
    memory.inputs(p, out.data());
    out.check();
    for (size_t r = 0; r < rows.size(); ++r) {
      const std::vector<uint8_t> expected =
          transformed_by_hand(*rows[r].recording, rows[r].index, c.gray, p.height(), p.width());
      for (size_t k = 0; k < d; ++k) {
        ASSERT_EQ(out.values[r * d + k], static_cast<float>(expected[k])) << "row " << r << ", value " << k;
      }
    }
  }
}

// a fused transform: each part's values become (v - offset) * scale * weight, as floats
TEST(Memory, FusedInputs) {
  TwoRecordings m;
  const Memory memory = Memory::open(m.root);
  const std::vector<Row> rows = rows_of(m.both());
  const Preprocess p = Preprocess::fused(
      {Preprocess::image_part("camera", kHeight, kWidth, 3, true, 5, 7, 1.0 / 255, 0.5, 10),
       Preprocess::vector_part("ir", 8, {2.0}, 0.25, {1.0}), Preprocess::vector_part("pose", 3)});
  EXPECT_TRUE(memory.inputs_are_float(p));
  const size_t d = static_cast<size_t>(p.output_size());
  ASSERT_EQ(d, 5u * 7 + 8 + 3);
  Guarded<float> out(rows.size() * d);
  memory.inputs(p, out.data());
  out.check();
  for (size_t r = 0; r < rows.size(); ++r) {
    const ForkliftSample& s = rows[r].recording->samples[rows[r].index];
    std::vector<float> expected;
    const double image_factor = (1.0 / 255) * 0.5, ir_factor = 2.0 * 0.25;
    for (uint8_t v : transformed_by_hand(*rows[r].recording, rows[r].index, true, 5, 7)) {
      expected.push_back(static_cast<float>((static_cast<double>(v) - 10) * image_factor));
    }
    for (float v : s.ir) expected.push_back(static_cast<float>((static_cast<double>(v) - 1.0) * ir_factor));
    for (float v : s.pose) expected.push_back(static_cast<float>((static_cast<double>(v) - 0) * 1.0));
    ASSERT_EQ(expected.size(), d);
    for (size_t k = 0; k < d; ++k)
      ASSERT_EQ(out.values[r * d + k], expected[k]) << "row " << r << ", value " << k;
  }
  uint8_t byte = 0;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.inputs(p, &byte); },
                                                 "gives float32 inputs, not uint8"));
}

// vector transforms: a float channel gives floats (and no uint8), a uint8 channel both
TEST(Memory, VectorInputs) {
  TwoRecordings m;
  const Memory memory = Memory::open(m.root);
  const std::vector<Row> rows = rows_of(m.both());
  const Preprocess ir = Preprocess::vector(8, "ir");
  EXPECT_TRUE(memory.inputs_are_float(ir));
  Guarded<float> out(rows.size() * 8);
  memory.inputs(ir, out.data());
  out.check();
  for (size_t r = 0; r < rows.size(); ++r) {
    for (size_t k = 0; k < 8; ++k)
      EXPECT_EQ(out.values[r * 8 + k], rows[r].recording->samples[rows[r].index].ir[k]);
  }
  uint8_t byte = 0;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.inputs(ir, &byte); }, "gives float32 inputs"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.inputs(Preprocess::vector(8), out.data()); },
                                                 "several numeric channels"));

  // a recording of uint8 values, a gray image and float64 outputs
  const std::string root = m.dir.file("small");
  const Schema schema({Channel::numeric("u8", {4}, "uint8"), Channel::image("cam", 5, 6, 1),
                       Channel::numeric("out", {2}, "float64")});
  RecordingWriter w = RecordingWriter::create(root, schema, "r", 0, "", Durability::parse("close"));
  Rng rng(7);
  std::vector<std::array<uint8_t, 4>> u8(5);
  std::vector<std::vector<uint8_t>> cam(5, std::vector<uint8_t>(30));
  std::vector<std::array<double, 2>> outs(5);
  for (int i = 0; i < 5; ++i) {
    for (auto& v : u8[i]) v = static_cast<uint8_t>(rng.integer(0, 255));
    for (auto& v : cam[i]) v = static_cast<uint8_t>(rng.integer(0, 255));
    for (auto& v : outs[i]) v = rng.normal() * 1e3;
    w.append({u8[i].data(), cam[i].data(), outs[i].data()}, i);
  }
  w.close();
  const Memory small = Memory::open(root);
  const Preprocess bytes = Preprocess::vector(4, "u8");
  EXPECT_FALSE(small.inputs_are_float(bytes));
  Guarded<uint8_t> got(5 * 4);
  small.inputs(bytes, got.data());
  got.check();
  Guarded<float> as_float(5 * 4);
  small.inputs(bytes, as_float.data());
  for (int i = 0; i < 5; ++i) {
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(got.values[i * 4 + k], u8[i][k]);
      EXPECT_EQ(as_float.values[i * 4 + k], static_cast<float>(u8[i][k]));
    }
  }
  // no channel name: the only image channel
  Guarded<uint8_t> image(5 * 30);
  small.inputs(Preprocess::image(5, 6, 1, false), image.data());
  image.check();
  for (int i = 0; i < 5; ++i)
    EXPECT_TRUE(std::equal(cam[i].begin(), cam[i].end(), image.values.begin() + i * 30));
  EXPECT_EQ(small.output_size({"out", "u8"}), 6);
  const std::vector<float> o = small.outputs({"out", "u8"});
  ASSERT_EQ(o.size(), 30u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(o[i * 6 + 0], static_cast<float>(outs[i][0]));
    EXPECT_EQ(o[i * 6 + 1], static_cast<float>(outs[i][1]));
    for (int k = 0; k < 4; ++k) EXPECT_EQ(o[i * 6 + 2 + k], static_cast<float>(u8[i][k]));
  }
}

// the progress callback goes up to 1
TEST(Memory, InputsProgress) {
  TwoRecordings m(30, 20);
  const Memory memory = Memory::open(m.root);
  const Preprocess p = Preprocess::image(kHeight, kWidth, 3, true, 6, 8);
  std::vector<uint8_t> out(static_cast<size_t>(memory.size() * p.output_size()));
  std::vector<double> seen;
  memory.inputs(p, out.data(), [&](double f) { seen.push_back(f); });
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back(), 1.0);
  for (size_t i = 0; i < seen.size(); ++i) {
    EXPECT_GT(seen[i], 0.0);
    EXPECT_LE(seen[i], 1.0);
    if (i > 0) {
      EXPECT_GE(seen[i], seen[i - 1]);
    }
  }
}

// ---- outputs ----

// the named channels of each row, concatenated, as floats
TEST(Memory, Outputs) {
  TwoRecordings m;
  const Memory memory = Memory::open(m.root);
  const std::vector<Row> rows = rows_of(m.both());
  EXPECT_EQ(memory.output_size({"action"}), 3);
  EXPECT_EQ(memory.output_size({"action", "pose", "ir"}), 14);
  const std::vector<float> command = memory.outputs({"action"});
  const std::vector<float> all = memory.outputs({"action", "pose", "ir"});
  ASSERT_EQ(command.size(), rows.size() * 3);
  ASSERT_EQ(all.size(), rows.size() * 14);
  for (size_t r = 0; r < rows.size(); ++r) {
    const ForkliftSample& s = rows[r].recording->samples[rows[r].index];
    std::vector<float> expected(s.command.begin(), s.command.end());
    EXPECT_TRUE(std::equal(expected.begin(), expected.end(), command.begin() + r * 3)) << "row " << r;
    expected.insert(expected.end(), s.pose.begin(), s.pose.end());
    expected.insert(expected.end(), s.ir.begin(), s.ir.end());
    EXPECT_TRUE(std::equal(expected.begin(), expected.end(), all.begin() + r * 14)) << "row " << r;
  }
}

// a channel that is missing, or that does not fit the transform
TEST(Memory, MissingOrUnfitChannels) {
  TwoRecordings m;
  const Memory memory = Memory::open(m.root);
  std::vector<float> out(static_cast<size_t>(memory.size()) * kHeight * kWidth * 3);
  uint8_t* bytes = reinterpret_cast<uint8_t*>(out.data());
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { memory.inputs(Preprocess::vector(3, "nope"), out.data()); },
      "unknown channel 'nope': the recording has camera, ir, pose, action"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { memory.inputs(Preprocess::image(kHeight, kWidth, 3, false, 0, 0, "nope"), bytes); }, "'nope'"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] {
        memory.inputs(
            Preprocess::fused({Preprocess::vector_part("ir", 8), Preprocess::vector_part("nope", 1)}),
            out.data());
      },
      "'nope'"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { memory.output_size({"nope"}); }, "unknown channel 'nope'"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.outputs({"action", "nope"}); }, "'nope'"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { memory.output_size({}); }, "at least one output channel"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.output_size({"camera"}); }, "is an image"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.outputs({"camera"}); }, "is an image"));
  // channels that are there but do not fit
  for (const Preprocess& p :
       {Preprocess::image(kHeight + 1, kWidth, 3, false), Preprocess::image(kHeight, kWidth, 1, false),
        Preprocess::vector(7, "ir"), Preprocess::vector(kHeight * kWidth * 3 + 1, "camera"),
        Preprocess::image(3, 1, 1, false, 0, 0, "pose")}) {
    // the transform's own check, naming the recording and the sample
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { memory.inputs(p, out.data()); },
                                                   ", sample 0: Preprocess: channel '"))
        << p.to_json();
  }
  // no image channel to default to
  const std::string root = m.dir.file("numeric");
  RecordingWriter w = RecordingWriter::create(root, Schema({Channel::numeric("v", {2})}), "r");
  const float v[2] = {1, 2};
  w.append({v}, 0);
  w.close();
  const Memory numeric = Memory::open(root);
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { numeric.inputs(Preprocess::image(2, 2, 1, false), bytes); }, "expected an image channel, the sample has v"));
  Guarded<float> vector(2);
  numeric.inputs(Preprocess::vector(2), vector.data());
  EXPECT_EQ(vector.values[0], 1.0f);
  EXPECT_EQ(vector.values[1], 2.0f);
}

// recordings whose image channels differ: the transform fits one, and the error names the other
TEST(Memory, RecordingsThatDisagree) {
  testing::TempDir dir;
  const std::string root = dir.path().string();
  write_forklift(root, "a", 2, 1);
  RecordingWriter w = RecordingWriter::create(root, Schema::forklift(kHeight, kWidth + 1), "b", 0, "",
                                              Durability::parse("close"));
  std::vector<uint8_t> camera(kHeight * (kWidth + 1) * 3, 9);
  const float ir[8] = {}, pose[3] = {}, command[3] = {};
  w.append({camera.data(), ir, pose, command}, 0);
  w.close();
  const Memory memory = Memory::open(root);
  ASSERT_EQ(memory.size(), 3);
  std::vector<uint8_t> out(static_cast<size_t>(3 * kHeight * (kWidth + 1) * 3));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { memory.inputs(Preprocess::image(kHeight, kWidth, 3, false), out.data()); },
      "recording b, sample 0: Preprocess: channel 'camera'"));
  EXPECT_EQ(memory.output_size({"action"}), 3);
}

// a channel that is uint8 in one recording and float32 in another cannot give uint8
// inputs: the float values would be cut to bytes
TEST(Memory, MixedDtypesAcrossRecordings) {
  testing::TempDir dir;
  const std::string root = dir.path().string();
  {
    RecordingWriter w = RecordingWriter::create(root, Schema({Channel::numeric("x", {4}, "uint8")}), "a");
    const uint8_t v[4] = {1, 2, 3, 4};
    w.append({v}, 0);
  }
  {
    RecordingWriter w = RecordingWriter::create(root, Schema({Channel::numeric("x", {4}, "float32")}), "b");
    const float v[4] = {0.5f, 300.0f, -1.0f, 2.0f};
    w.append({v}, 0);
  }
  const Memory memory = Memory::open(root);
  ASSERT_EQ(memory.size(), 2);
  const Preprocess p = Preprocess::vector(4, "x");
  Guarded<float> floats(8);
  memory.inputs(p, floats.data());
  EXPECT_EQ(floats.values, (std::vector<float>{1,  2,  3,  4,  0.5f, 300, -1, 2,  77, 77, 77, 77,
                                               77, 77, 77, 77, 77,   77,  77, 77, 77, 77, 77, 77}));
  std::vector<uint8_t> bytes(8);
  EXPECT_THROW(memory.inputs(p, bytes.data()), std::invalid_argument)
      << "BUG: inputs_are_float() looks only at the first recording's dtype; recording b's float32 values "
         "0.5, 300, -1 were converted to uint8";
}

// ---- damaged images ----

// damage: recording a's sample 9 image flipped, b's 0, 5 and 17 missing or damaged
struct DamagedMemory {
  TwoRecordings m{12, 20};
  std::set<std::pair<std::string, int64_t>> bad;
  std::string first_bad;
  std::string orphan;
  DamagedMemory() {
    const std::string a9 = image_file(m.a, 9);
    std::string bytes = read_bytes(a9);
    bytes[bytes.size() / 2] ^= 0x10;
    write_bytes(a9, bytes);
    fs::remove(image_file(m.b, 0));
    write_bytes(image_file(m.b, 5), read_bytes(image_file(m.b, 6)));
    fs::remove(image_file(m.b, 17));
    bad = {{m.a.label, 9}, {m.b.label, 0}, {m.b.label, 5}, {m.b.label, 17}};
    first_bad = a9;
    // an orphan is an issue but no sample's
    orphan = (fs::path(m.b.path) / "images" / "camera" / "000099.png").string();
    write_bytes(orphan, "stray");
  }
};

// with verify_images the damaged samples are left out and listed; inputs, outputs and
// provenance agree on the rows that are left
TEST(Memory, VerifyImagesLeavesOutDamagedSamples) {
  DamagedMemory d;
  const Memory memory = Memory::open(d.m.root, true);
  const std::vector<Row> rows = rows_of(d.m.both(), d.bad);
  ASSERT_EQ(memory.size(), static_cast<int64_t>(rows.size()));
  ASSERT_EQ(rows.size(), 12u + 20u - 4u);
  std::set<std::string> files;
  for (const RecordingIssue& i : memory.issues()) files.insert(i.file);
  EXPECT_EQ(memory.issues().size(), 5u);
  EXPECT_TRUE(files.count(d.first_bad));
  EXPECT_TRUE(files.count(image_file(d.m.b, 0)));
  EXPECT_TRUE(files.count(image_file(d.m.b, 5)));
  EXPECT_TRUE(files.count(image_file(d.m.b, 17)));
  EXPECT_TRUE(files.count(d.orphan));
  for (const RecordingIssue& i : memory.issues()) {
    const Kind expected = i.file == d.orphan ? Kind::kOrphanFile
                          : i.file == image_file(d.m.b, 0) || i.file == image_file(d.m.b, 17)
                              ? Kind::kMissingImage
                              : Kind::kDamagedImage;
    EXPECT_EQ(i.kind, expected) << i.file;
  }

  const std::vector<Provenance> p = memory.provenance();
  const std::vector<float> command = memory.outputs({"action"});
  const Preprocess gray = Preprocess::image(kHeight, kWidth, 3, true, 6, 8);
  std::vector<uint8_t> inputs(rows.size() * 48);
  memory.inputs(gray, inputs.data());
  for (size_t r = 0; r < rows.size(); ++r) {
    const ForkliftSample& s = rows[r].recording->samples[rows[r].index];
    EXPECT_EQ(p[r].recording, rows[r].recording->label);
    EXPECT_EQ(p[r].index, rows[r].index);
    EXPECT_EQ(p[r].time_stamp, s.time_stamp);
    EXPECT_TRUE(std::equal(s.command.begin(), s.command.end(), command.begin() + r * 3)) << "row " << r;
    const std::vector<uint8_t> expected = transformed_by_hand(*rows[r].recording, rows[r].index, true, 6, 8);
    EXPECT_TRUE(std::equal(expected.begin(), expected.end(), inputs.begin() + r * 48)) << "row " << r;
  }
  EXPECT_NE(memory.checksum(), Memory::open(d.m.root).checksum());
}

// without verify_images every sample is a row, and inputs() reports the first bad row
// in order (whichever thread meets it first)
TEST(Memory, InputsNameTheFirstBadRow) {
  DefaultThreads restore;
  DamagedMemory d;
  const Memory memory = Memory::open(d.m.root);
  EXPECT_EQ(memory.size(), 32);
  EXPECT_TRUE(memory.issues().empty()) << "opening does not look at images";
  for (int threads : {1, 2, 4}) {
    set_num_threads(threads);
    for (const Preprocess& p :
         {Preprocess::image(kHeight, kWidth, 3, true, 6, 8),
          Preprocess::fused({Preprocess::image_part("camera", kHeight, kWidth, 3, false),
                             Preprocess::vector_part("ir", 8)})}) {
      for (int repeat = 0; repeat < 5; ++repeat) {
        std::vector<float> out(static_cast<size_t>(memory.size() * p.output_size()));
        try {
          memory.inputs(p, out.data());
          ADD_FAILURE() << "inputs() read damaged images without an error";
        } catch (const FormatError& e) {
          EXPECT_EQ(e.path(), d.first_bad) << threads << " threads: " << e.what();
        } catch (const std::exception& e) {
          ADD_FAILURE() << "threw " << typeid(e).name() << ": " << e.what() << ", expected FormatError";
        }
      }
    }
  }
  // a transform that reads no image does not care
  std::vector<float> ir(static_cast<size_t>(memory.size() * 8));
  EXPECT_NO_THROW(memory.inputs(Preprocess::vector(8, "ir"), ir.data()));
  EXPECT_EQ(memory.outputs({"action"}).size(), 32u * 3);
}

// corrupt records are skipped and listed, and their rows are not there
TEST(Memory, CorruptRecordsAreSkipped) {
  TwoRecordings m;
  const std::string journal = m.b.path + "/journal.bin";
  std::string bytes = read_bytes(journal);
  const size_t R = 24 + 16 + 4 * (8 + 3 + 3) + 4;
  bytes[64 + 1 * R + 50] ^= 0x04;
  write_bytes(journal, bytes);
  const Memory memory = Memory::open(m.root);
  ASSERT_EQ(memory.size(), 6);
  ASSERT_EQ(memory.issues().size(), 1u);
  EXPECT_EQ(memory.issues()[0].kind, Kind::kCorruptRecord);
  EXPECT_EQ(memory.issues()[0].sample, 1);
  const std::vector<Row> rows = rows_of(m.both(), {{m.b.label, 1}});
  const std::vector<Provenance> p = memory.provenance();
  const std::vector<float> command = memory.outputs({"action"});
  std::vector<uint8_t> inputs(rows.size() * 48);
  memory.inputs(Preprocess::image(kHeight, kWidth, 3, true, 6, 8), inputs.data());
  for (size_t r = 0; r < rows.size(); ++r) {
    EXPECT_EQ(p[r].recording, rows[r].recording->label);
    EXPECT_EQ(p[r].index, rows[r].index);
    const ForkliftSample& s = rows[r].recording->samples[rows[r].index];
    EXPECT_TRUE(std::equal(s.command.begin(), s.command.end(), command.begin() + r * 3)) << "row " << r;
    const std::vector<uint8_t> expected = transformed_by_hand(*rows[r].recording, rows[r].index, true, 6, 8);
    EXPECT_TRUE(std::equal(expected.begin(), expected.end(), inputs.begin() + r * 48)) << "row " << r;
  }
}

// a list of recordings, wherever they lie, in the order given; no root
TEST(Memory, OfRecordingsInTheOrderGiven) {
  TwoRecordings m;
  const WrittenForklift far = write_forklift(m.dir.file("elsewhere"), "far", 2, 5);
  const Memory memory = Memory::of({m.b.path, far.path, m.a.path, m.dir.file("missing")});
  EXPECT_EQ(memory.root(), "");
  ASSERT_EQ(memory.recordings().size(), 3u);
  EXPECT_EQ(memory.recordings()[0].info().label, m.b.label);
  EXPECT_EQ(memory.recordings()[1].info().label, "far");
  EXPECT_EQ(memory.recordings()[2].info().label, m.a.label);
  EXPECT_EQ(memory.size(), 3 + 2 + 4);
  ASSERT_EQ(memory.skipped().size(), 1u);
  EXPECT_NE(memory.skipped()[0].find("missing"), std::string::npos) << memory.skipped()[0];
  const std::vector<Provenance> p = memory.provenance();
  EXPECT_EQ(p[3].recording, "far");
  EXPECT_EQ(p[3].index, 0);
  std::vector<uint8_t> inputs(memory.size() * 48);
  memory.inputs(Preprocess::image(kHeight, kWidth, 3, true, 6, 8), inputs.data());
  const std::vector<uint8_t> expected = transformed_by_hand(far, 1, true, 6, 8);
  EXPECT_TRUE(std::equal(expected.begin(), expected.end(), inputs.begin() + 4 * 48));
  const Memory none = Memory::of({});
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { none.output_size({"action"}); },
                                                 "the list of recordings holds no recordings"));
}

}  // namespace
}  // namespace mlr
