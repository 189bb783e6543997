// Tests recordings (recording.cpp): the writer and reader round trip for every dtype,
// the journal's layout, validation before writing, labels, and what crashes and damage
// leave behind (torn tails, corrupt records, bad images, orphans) through check and repair.
#include "mlr/recording.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <tuple>
#include <typeinfo>
#include <utility>
#include <vector>

#include "crc32c.h"
#include "mlr/error.h"
#include "mlr/images.h"
#include "test_data.h"

namespace mlr {
namespace {

namespace fs = std::filesystem;
using testing::Outcome;
using testing::outcome_of;
using testing::read_bytes;
using testing::Rng;
using testing::throws_with;
using testing::write_bytes;

constexpr uint64_t kHeaderBytes = 64;
using Kind = RecordingIssue::Kind;

// one sample: each channel's raw bytes (numeric values in the dtype, images RGB or gray)
struct RawSample {
  std::vector<std::vector<uint8_t>> values;
  double time_stamp = 0;
  SampleValues pointers() const {
    SampleValues p;
    for (const auto& v : values) p.push_back(v.data());
    return p;
  }
};

// every dtype, a multi-dimensional and a scalar channel, and both kinds of image
Schema every_dtype_schema() {
  return Schema({Channel::numeric("u8", {3}, "uint8"), Channel::image("rgb", 6, 5, 3),
                 Channel::numeric("i32", {2}, "int32"), Channel::numeric("i64", {2, 2}, "int64"),
                 Channel::numeric("f32", {5}, "float32", "m"), Channel::image("gray", 4, 7, 1),
                 Channel::numeric("f64", {}, "float64")});
}

template <typename T>
void put(std::vector<uint8_t>& bytes, size_t at, T value) {
  std::memcpy(bytes.data() + at * sizeof(T), &value, sizeof(T));
}

// random values of a channel; float channels begin with the awkward finite values
std::vector<uint8_t> random_values(const Channel& c, Rng& rng) {
  std::vector<uint8_t> bytes(static_cast<size_t>(c.size() * c.item_bytes()));
  const size_t n = static_cast<size_t>(c.size());
  if (c.dtype == "float32") {
    const float edge[] = {-0.0f, FLT_MAX, FLT_TRUE_MIN, -FLT_MAX};
    for (size_t i = 0; i < n; ++i) {
      put<float>(bytes, i, i < 4 ? edge[i] : static_cast<float>(rng.uniform(-1e3, 1e3)));
    }
  } else if (c.dtype == "float64") {
    for (size_t i = 0; i < n; ++i) put<double>(bytes, i, rng.normal() * 1e6);
  } else {
    for (auto& b : bytes) b = static_cast<uint8_t>(rng.bits());
  }
  return bytes;
}

RawSample random_sample(const Schema& schema, Rng& rng, double time_stamp) {
  RawSample s;
  for (const Channel& c : schema.channels()) s.values.push_back(random_values(c, rng));
  s.time_stamp = time_stamp;
  return s;
}

// appends n random samples with exact time stamps 100 + i / 8
std::vector<RawSample> write_samples(RecordingWriter& writer, const Schema& schema, int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<RawSample> samples;
  for (int i = 0; i < n; ++i) {
    samples.push_back(random_sample(schema, rng, 100.0 + i * 0.125));
    EXPECT_EQ(writer.append(samples.back().pointers(), samples.back().time_stamp), i);
    EXPECT_EQ(writer.size(), i + 1);
  }
  return samples;
}

struct Written {
  std::string path;
  std::vector<RawSample> samples;
};

// (the policy only matters against power loss; "close" spares the tests the fsyncs)
Written record(const std::string& root, const Schema& schema, int n, uint64_t seed,
               const std::string& label = "rec", Durability durability = Durability::parse("close")) {
  RecordingWriter writer = RecordingWriter::create(root, schema, label, 10, "test", durability);
  Written w{writer.path(), write_samples(writer, schema, n, seed)};
  writer.close();
  return w;
}

std::string journal_of(const std::string& recording) {
  return (fs::path(recording) / "journal.bin").string();
}

// the record size the format defines: 24-byte header, each channel's values or a
// 16-byte image reference, a 4-byte checksum
uint64_t record_bytes(const Schema& schema) {
  uint64_t bytes = 24 + 4;
  for (const Channel& c : schema.channels()) {
    bytes += c.is_image() ? 16 : static_cast<uint64_t>(c.size() * c.item_bytes());
  }
  return bytes;
}

uint64_t file_size(const std::string& path) { return static_cast<uint64_t>(fs::file_size(path)); }

// replaces a file's contents in place (no truncation to zero first, which some file
// systems answer with a flush to disk)
void rewrite(const std::string& path, const std::string& bytes) {
  {
    std::fstream out(path, std::ios::in | std::ios::out | std::ios::binary);
    ASSERT_TRUE(out.good()) << path;
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  fs::resize_file(path, bytes.size());
}

void flip_byte(const std::string& path, uint64_t at, uint8_t mask = 0x01) {
  std::string bytes = read_bytes(path);
  ASSERT_LT(at, bytes.size());
  bytes[at] = static_cast<char>(bytes[at] ^ mask);
  rewrite(path, bytes);
}

// every file under a folder, relative paths
std::set<std::string> files_under(const std::string& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out.insert(fs::relative(e.path(), dir).string());
  }
  return out;
}

double as_double(const Channel& c, const uint8_t* p) {
  if (c.dtype == "uint8") return *p;
  if (c.dtype == "int32") {
    int32_t v;
    std::memcpy(&v, p, 4);
    return v;
  }
  if (c.dtype == "int64") {
    int64_t v;
    std::memcpy(&v, p, 8);
    return static_cast<double>(v);
  }
  if (c.dtype == "float32") {
    float v;
    std::memcpy(&v, p, 4);
    return v;
  }
  double v;
  std::memcpy(&v, p, 8);
  return v;
}

// the reader gives back exactly what was appended: its i-th sample is samples[indices[i]]
void expect_samples(const RecordingReader& r, const std::vector<RawSample>& samples,
                    const std::vector<int64_t>& indices) {
  ASSERT_EQ(r.size(), static_cast<int64_t>(indices.size()));
  const Schema& schema = r.schema();
  for (int64_t i = 0; i < r.size(); ++i) {
    EXPECT_EQ(r.index(i), indices[i]);
    EXPECT_EQ(r.time_stamp(i), samples[indices[i]].time_stamp);
  }
  for (size_t c = 0; c < schema.channels().size(); ++c) {
    const Channel& ch = schema.channels()[c];
    SCOPED_TRACE("channel " + ch.name);
    if (ch.is_image()) {
      for (int64_t i = 0; i < r.size(); ++i) {
        const Image image = r.image(ch.name, i);
        EXPECT_EQ(image.height, ch.shape[0]);
        EXPECT_EQ(image.width, ch.shape[1]);
        EXPECT_EQ(image.channels, ch.shape[2]);
        EXPECT_EQ(image.pixels, samples[indices[i]].values[c]) << "sample " << indices[i];
        char name[32];
        std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(indices[i]));
        EXPECT_EQ(r.image_path(ch.name, i), (fs::path(r.path()) / "images" / ch.name / name).string());
      }
      continue;
    }
    std::vector<uint8_t> bytes;
    std::vector<double> values;
    for (int64_t i : indices) {
      const std::vector<uint8_t>& v = samples[i].values[c];
      bytes.insert(bytes.end(), v.begin(), v.end());
      for (int64_t k = 0; k < ch.size(); ++k) values.push_back(as_double(ch, v.data() + k * ch.item_bytes()));
    }
    EXPECT_EQ(r.numeric_bytes(ch.name), bytes);
    const std::vector<double> got = r.numeric(ch.name);
    ASSERT_EQ(got.size(), values.size());
    for (size_t k = 0; k < got.size(); ++k) {
      // bitwise: -0.0 stays -0.0
      EXPECT_EQ(std::memcmp(&got[k], &values[k], sizeof(double)), 0)
          << k << ": " << got[k] << " vs " << values[k];
    }
  }
}

std::vector<int64_t> iota(int64_t n) {
  std::vector<int64_t> v(n);
  for (int64_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

bool same_issue(const RecordingIssue& a, const RecordingIssue& b) {
  return a.kind == b.kind && a.sample == b.sample && a.offset == b.offset && a.bytes == b.bytes &&
         a.file == b.file && a.message == b.message;
}

std::string describe(const std::vector<RecordingIssue>& issues) {
  std::string out;
  for (const RecordingIssue& i : issues) {
    out += std::string(issue_kind_name(i.kind)) + " sample " + std::to_string(i.sample) + " offset " +
           std::to_string(i.offset) + " bytes " + std::to_string(i.bytes) + " file " + i.file + "\n";
  }
  return out.empty() ? "no issues" : out;
}

std::vector<RecordingIssue> of_kinds(const std::vector<RecordingIssue>& issues, std::set<Kind> kinds) {
  std::vector<RecordingIssue> out;
  for (const RecordingIssue& i : issues) {
    if (kinds.count(i.kind)) out.push_back(i);
  }
  return out;
}

// the same issues in any order
void expect_same_issues(std::vector<RecordingIssue> got, std::vector<RecordingIssue> expected) {
  const auto order = [](const RecordingIssue& a, const RecordingIssue& b) {
    return std::tie(a.kind, a.file, a.offset) < std::tie(b.kind, b.file, b.offset);
  };
  std::sort(got.begin(), got.end(), order);
  std::sort(expected.begin(), expected.end(), order);
  ASSERT_EQ(got.size(), expected.size()) << "got:\n" << describe(got) << "expected:\n" << describe(expected);
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_TRUE(same_issue(got[i], expected[i])) << "got:\n"
                                                 << describe(got) << "expected:\n"
                                                 << describe(expected);
  }
}

// ---- durability ----

// the three policies parse and print back; anything else names what is expected
TEST(Recording, DurabilityParseAndPrint) {
  EXPECT_EQ(Durability::parse("every").kind, Durability::Kind::kEvery);
  EXPECT_EQ(Durability::parse("close").kind, Durability::Kind::kOnClose);
  EXPECT_EQ(Durability::parse("every:1").kind, Durability::Kind::kEvery);
  const Durability five = Durability::parse("every:5");
  EXPECT_EQ(five.kind, Durability::Kind::kEveryN);
  EXPECT_EQ(five.n, 5);
  EXPECT_EQ(Durability::parse("every:1000000").n, 1000000);
  for (const char* text : {"every", "close", "every:2", "every:1000000"}) {
    EXPECT_EQ(Durability::parse(text).to_string(), text);
  }
  EXPECT_EQ(Durability::parse("every:1").to_string(), "every");
  EXPECT_EQ(Durability().to_string(), "every");
  for (const char* text : {"", "Every", "never", "every:", "every:0", "every:-3", "every:1000001", "every:5x",
                           "every:2.5", "close:1", "every:99999999999999999999", "every 5"}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>(
        [&] { Durability::parse(text); },
        "unknown durability '" + std::string(text) + "': expected every, every:N (N >= 1) or close"))
        << text;
  }
}

// ---- writing and reading ----

// every dtype and both image kinds come back exactly, under every policy
TEST(Recording, RoundTripEveryDtype) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  uint64_t seed = 1;
  for (const char* policy : {"every", "every:3", "close"}) {
    SCOPED_TRACE(policy);
    const Written w =
        record(dir.path().string(), schema, 7, seed, "rec" + std::to_string(seed), Durability::parse(policy));
    ++seed;
    const RecordingReader r = RecordingReader::open(w.path);
    EXPECT_TRUE(r.issues().empty()) << describe(r.issues());
    EXPECT_TRUE(r.check().empty()) << describe(r.check());
    EXPECT_EQ(r.schema(), schema);
    expect_samples(r, w.samples, iota(7));
  }
}

// the metadata: label, creation time, rate, source, schema and the durability policy
TEST(Recording, Metadata) {
  testing::TempDir dir;
  const Schema schema = Schema::forklift(4, 6);
  RecordingWriter writer = RecordingWriter::create(dir.file("root"), schema, "run-1.a+b", 12.5,
                                                   "forklift \"sim\"", Durability::parse("every:4"));
  EXPECT_EQ(writer.path(), (fs::path(dir.file("root")) / "run-1.a+b").string());
  EXPECT_EQ(writer.info().label, "run-1.a+b");
  EXPECT_EQ(writer.size(), 0);
  EXPECT_TRUE(writer.is_open());
  // the metadata is on disk before the first sample
  const RecordingReader empty = RecordingReader::open(writer.path());
  EXPECT_EQ(empty.size(), 0);
  EXPECT_TRUE(empty.issues().empty());
  EXPECT_EQ(empty.info().label, "run-1.a+b");
  EXPECT_EQ(empty.info().rate_hz, 12.5);
  EXPECT_EQ(empty.info().source, "forklift \"sim\"");
  EXPECT_EQ(empty.info().schema, schema);
  EXPECT_EQ(empty.info().created, writer.info().created);
  EXPECT_TRUE(std::regex_match(empty.info().created, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")))
      << empty.info().created;
  writer.close();
  const nlohmann::json j = nlohmann::json::parse(read_bytes(writer.path() + "/recording.json"));
  EXPECT_EQ(j.at("format"), "mlr-recording");
  EXPECT_EQ(j.at("version"), 1);
  EXPECT_EQ(j.at("durability"), "every:4");
  EXPECT_EQ(Schema::from_json(j.at("schema").dump()), schema);
  // nothing but the metadata, the journal and the image folders
  EXPECT_EQ(files_under(writer.path()), (std::set<std::string>{"recording.json", "journal.bin"}));
  EXPECT_TRUE(fs::is_directory(writer.path() + "/images/camera"));
}

// bad rates and a schema with no channels are refused before a folder is made
TEST(Recording, CreateValidation) {
  testing::TempDir dir;
  const Schema schema = Schema::forklift(4, 6);
  for (double rate :
       {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>(
        [&] { RecordingWriter::create(dir.path().string(), schema, "r", rate); }, "expected a rate >= 0 Hz"));
  }
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { RecordingWriter::create(dir.path().string(), Schema(), "r"); },
                                         "expected a schema with channels"));
  // a source goes into recording.json as a JSON string: UTF-8, and short enough to read back
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { RecordingWriter::create(dir.path().string(), schema, "r", 10, "seed layout: f\xe0"); },
      "a source is UTF-8 text of at most 65536 bytes, got 15 bytes that are not UTF-8"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { RecordingWriter::create(dir.path().string(), schema, "r", 10, std::string(70000, 'x')); },
      "got 70000 bytes"));
  // a schema of many long labels would make a recording.json no reader reads back
  const Schema labelled({Channel::numeric("v", {8192}, "float32", "", std::vector<std::string>(8192, std::string(200, 'a')))});
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { RecordingWriter::create(dir.path().string(), labelled, "r"); },
                                                 "are read back"));
  EXPECT_TRUE(fs::is_empty(dir.path()));
  // a root that is a file
  write_bytes(dir.file("file"), "x");
  EXPECT_THROW(RecordingWriter::create(dir.file("file"), schema, "r"), IoError);
}

// a schema whose metadata cannot be written is refused as a bad argument, and no
// half-made recording folder is left behind
TEST(Recording, SchemaThatCannotBeWritten) {
  testing::TempDir dir;
  Channel bad;
  try {
    bad = Channel::numeric("v", {1}, "float32", "\xFF");
  } catch (const std::invalid_argument&) {
    GTEST_SUCCEED() << "refused when the channel was made";
    return;
  }
  std::string message;
  try {
    RecordingWriter::create(dir.path().string(), Schema({bad}), "r");
    message = "accepted";
  } catch (const std::invalid_argument&) {
  } catch (const std::exception& e) {
    message = std::string(typeid(e).name()) + ": " + e.what();
  }
  EXPECT_TRUE(message.empty()) << "BUG: a unit that is not UTF-8 is accepted by Channel::numeric; "
                                  "RecordingWriter::create then threw "
                               << message;
  EXPECT_FALSE(fs::exists(dir.path() / "r")) << "BUG: create left a folder without recording.json";
}

// the journal's layout as the format defines it: a 64-byte header (magic, version,
// record size, the schema's checksum, CRC-32C of the first 60 bytes), then records of
// magic, size, index, time stamp, values, image references and CRC-32C
TEST(Recording, JournalLayoutAndRecordChecksum) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written w = record(dir.path().string(), schema, 4, 11);
  const std::string journal = read_bytes(journal_of(w.path));
  const uint64_t R = record_bytes(schema);
  ASSERT_EQ(journal.size(), kHeaderBytes + 4 * R);
  const auto* h = reinterpret_cast<const uint8_t*>(journal.data());
  EXPECT_EQ(journal.substr(0, 8), "MLRJOURN");
  uint32_t version, size, schema_crc, header_crc;
  std::memcpy(&version, h + 8, 4);
  std::memcpy(&size, h + 12, 4);
  std::memcpy(&schema_crc, h + 16, 4);
  std::memcpy(&header_crc, h + 60, 4);
  EXPECT_EQ(version, 1u);
  EXPECT_EQ(size, R);
  const std::string schema_json = schema.to_json();
  EXPECT_EQ(schema_crc, detail::crc32c_portable(schema_json.data(), schema_json.size()));
  EXPECT_EQ(header_crc, detail::crc32c_portable(h, 60));
  for (int k = 20; k < 60; ++k) EXPECT_EQ(h[k], 0) << "reserved header byte " << k;

  const RecordingReader r = RecordingReader::open(w.path);
  for (int64_t i = 0; i < 4; ++i) {
    std::vector<uint8_t> expected(R, 0);
    const uint32_t magic = 0x53524C4D, bytes = static_cast<uint32_t>(R);
    std::memcpy(expected.data(), &magic, 4);
    std::memcpy(expected.data() + 4, &bytes, 4);
    std::memcpy(expected.data() + 8, &i, 8);
    std::memcpy(expected.data() + 16, &w.samples[i].time_stamp, 8);
    size_t at = 24;
    for (size_t c = 0; c < schema.channels().size(); ++c) {
      const Channel& ch = schema.channels()[c];
      if (ch.is_image()) {
        const std::string png = read_bytes(r.image_path(ch.name, i));
        const uint64_t png_size = png.size();
        const uint32_t png_crc = detail::crc32c_portable(png.data(), png.size());
        std::memcpy(expected.data() + at, &png_size, 8);
        std::memcpy(expected.data() + at + 8, &png_crc, 4);
        at += 16;
      } else {
        std::memcpy(expected.data() + at, w.samples[i].values[c].data(), w.samples[i].values[c].size());
        at += w.samples[i].values[c].size();
      }
    }
    ASSERT_EQ(at, R - 4);
    const uint32_t crc = detail::crc32c_portable(expected.data(), R - 4);
    std::memcpy(expected.data() + at, &crc, 4);
    EXPECT_EQ(journal.substr(kHeaderBytes + i * R, R), std::string(expected.begin(), expected.end()))
        << "record " << i;
    EXPECT_EQ(r.record_checksum(i), crc) << "record " << i;
  }
}

// the record checksum is a fingerprint of the sample: the same after reopening and in
// another recording of the same samples, different for different values or times
TEST(Recording, RecordChecksumIsStable) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written a = record(dir.path().string(), schema, 5, 21, "a");
  const Written b = record(dir.path().string(), schema, 5, 21, "b");
  const Written c = record(dir.path().string(), schema, 5, 22, "c");
  const RecordingReader ra = RecordingReader::open(a.path), ra2 = RecordingReader::open(a.path);
  const RecordingReader rb = RecordingReader::open(b.path), rc = RecordingReader::open(c.path);
  std::set<uint32_t> distinct;
  for (int64_t i = 0; i < 5; ++i) {
    EXPECT_EQ(ra.record_checksum(i), ra2.record_checksum(i));
    EXPECT_EQ(ra.record_checksum(i), rb.record_checksum(i));
    EXPECT_NE(ra.record_checksum(i), rc.record_checksum(i));
    distinct.insert(ra.record_checksum(i));
  }
  EXPECT_EQ(distinct.size(), 5u);
  // sample 0 again with only its time stamp changed, or one bit of one value
  const auto single = [&](const std::string& label, const RawSample& s) {
    RecordingWriter w =
        RecordingWriter::create(dir.path().string(), schema, label, 0, "", Durability::parse("close"));
    w.append(s.pointers(), s.time_stamp);
    w.close();
    return RecordingReader::open(w.path()).record_checksum(0);
  };
  EXPECT_EQ(single("same", a.samples[0]), ra.record_checksum(0));
  RawSample later = a.samples[0];
  later.time_stamp += 1;
  EXPECT_NE(single("later", later), ra.record_checksum(0));
  RawSample changed = a.samples[0];
  changed.values[4][0] ^= 1;  // f32's first value: -0.0 becomes a denormal
  EXPECT_NE(single("changed", changed), ra.record_checksum(0));
  RawSample pixel = a.samples[0];
  pixel.values[5][3] ^= 1;  // one gray pixel: the image's checksum in the record changes
  EXPECT_NE(single("pixel", pixel), ra.record_checksum(0));
  EXPECT_THROW(ra.record_checksum(5), std::out_of_range);
  EXPECT_THROW(ra.record_checksum(-1), std::out_of_range);
}

// indices and time stamps: a NaN time stamp is now; positions out of range are refused
TEST(Recording, IndicesAndTimeStamps) {
  testing::TempDir dir;
  const Schema schema({Channel::numeric("v", {1}, "int32")});
  RecordingWriter w = RecordingWriter::create(dir.path().string(), schema, "r");
  const int32_t value = 7;
  EXPECT_EQ(w.append({&value}, -5.5), 0);
  EXPECT_EQ(w.append({&value}, 0.0), 1);
  EXPECT_EQ(w.append({&value}), 2);  // now
  EXPECT_EQ(w.append({&value}, 1e300), 3);
  EXPECT_EQ(w.size(), 4);
  const RecordingReader r = RecordingReader::open(w.path());
  ASSERT_EQ(r.size(), 4);
  EXPECT_EQ(r.time_stamp(0), -5.5);
  EXPECT_EQ(r.time_stamp(1), 0.0);
  EXPECT_TRUE(std::isfinite(r.time_stamp(2)));
  EXPECT_GT(r.time_stamp(2), 1.5e9) << "seconds since the Unix epoch";
  EXPECT_EQ(r.time_stamp(3), 1e300);
  for (int64_t i = 0; i < 4; ++i) EXPECT_EQ(r.index(i), i);
  EXPECT_TRUE(throws_with<std::out_of_range>([&] { r.index(4); }, "sample 4 of 4"));
  EXPECT_THROW(r.index(-1), std::out_of_range);
  EXPECT_THROW(r.time_stamp(4), std::out_of_range);
  EXPECT_THROW(r.time_stamp(-1), std::out_of_range);
  // channels of the wrong kind or name
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { r.numeric("w"); }, "unknown channel 'w'"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { r.image("v", 0); }, "'v' is a numeric channel"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { r.image_path("w", 0); }, "unknown channel 'w'"));
}

// a sample the writer refuses leaves the recording as it was, and the writer usable
TEST(Recording, AppendValidationWritesNothing) {
  testing::TempDir dir;
  const Schema schema({Channel::numeric("f32", {3}), Channel::image("cam", 3, 4, 3),
                       Channel::numeric("f64", {2}, "float64"), Channel::numeric("i64", {1}, "int64")});
  RecordingWriter w = RecordingWriter::create(dir.path().string(), schema, "r");
  Rng rng(5);
  std::vector<RawSample> samples{random_sample(schema, rng, 1.0)};
  ASSERT_EQ(w.append(samples[0].pointers(), 1.0), 0);
  const std::string journal = journal_of(w.path());
  const std::string journal_before = read_bytes(journal);
  const std::set<std::string> files_before = files_under(w.path());

  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const float f32_bad[][3] = {{0, 0, nan}, {inf, 0, 0}, {0, -inf, 0}, {0, 0, -nan}};
  const double f64_bad[][2] = {{std::numeric_limits<double>::quiet_NaN(), 0},
                               {0, -std::numeric_limits<double>::infinity()},
                               {0, std::numeric_limits<double>::signaling_NaN()}};
  const RawSample& good = samples[0];
  const auto refused = [&](const SampleValues& values, double time_stamp, const std::string& problem) {
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.append(values, time_stamp); }, problem))
        << problem;
    EXPECT_EQ(w.size(), 1);
    EXPECT_TRUE(w.is_open());
    EXPECT_EQ(read_bytes(journal), journal_before) << problem;
    EXPECT_EQ(files_under(w.path()), files_before) << problem;
  };
  for (int k = 0; k < 4; ++k) {
    SampleValues v = good.pointers();
    v[0] = f32_bad[k];
    refused(v, 2.0, "channel 'f32': expected finite values, got ");
  }
  {
    SampleValues v = good.pointers();
    v[0] = f32_bad[0];
    refused(v, 2.0, "at position 2");
  }
  for (const auto& bad : f64_bad) {
    SampleValues v = good.pointers();
    v[2] = bad;
    refused(v, 2.0, "channel 'f64': expected finite values");
  }
  refused({}, 2.0, "expected values for 4 channels, got 0");
  refused({good.values[0].data(), good.values[1].data(), good.values[2].data()}, 2.0,
          "expected values for 4 channels, got 3");
  SampleValues five = good.pointers();
  five.push_back(good.values[0].data());
  refused(five, 2.0, "expected values for 4 channels, got 5");
  for (size_t c = 0; c < 4; ++c) {
    SampleValues v = good.pointers();
    v[c] = nullptr;
    refused(v, 2.0, "channel '" + schema.channels()[c].name + "' has no values");
  }
  refused(good.pointers(), std::numeric_limits<double>::infinity(), "expected a finite time stamp");
  refused(good.pointers(), -std::numeric_limits<double>::infinity(), "expected a finite time stamp");

  // still usable: the next sample is index 1 and everything reads back
  samples.push_back(random_sample(schema, rng, 3.0));
  EXPECT_EQ(w.append(samples[1].pointers(), 3.0), 1);
  w.close();
  const RecordingReader r = RecordingReader::open(w.path());
  EXPECT_TRUE(r.check().empty()) << describe(r.check());
  expect_samples(r, samples, {0, 1});
}

// append_png stores the given PNG files as they are; a header that does not fit the
// channel is refused before anything is written
TEST(Recording, AppendPng) {
  testing::TempDir dir;
  const Schema schema({Channel::image("rgb", 6, 5, 3), Channel::numeric("v", {2}, "float64"),
                       Channel::image("gray", 4, 7, 1)});
  RecordingWriter w =
      RecordingWriter::create(dir.path().string(), schema, "r", 0, "", Durability::parse("close"));
  Rng rng(9);
  std::vector<RawSample> samples;
  std::vector<std::array<std::string, 2>> files;
  for (int i = 0; i < 3; ++i) {
    samples.push_back(random_sample(schema, rng, i));
    // level 9, unlike the writer's own encoding: the bytes on disk must be these
    files.push_back({encode_png(samples[i].values[0].data(), 6, 5, 3, 9),
                     encode_png(samples[i].values[2].data(), 4, 7, 1, 9)});
    SampleValues values = samples[i].pointers();
    values[0] = values[2] = nullptr;  // image entries are ignored
    EXPECT_EQ(w.append_png(values, {files[i][0], files[i][1]}, i), i);
  }
  const std::string journal = read_bytes(journal_of(w.path()));
  const std::set<std::string> files_before = files_under(w.path());
  const std::vector<uint8_t> rgb_pixels = samples[0].values[0];
  const std::string gray_png = encode_png(samples[0].values[2].data(), 4, 7, 1);
  const std::string rgb_png = files[0][0];
  const std::string wrong_size = encode_png(rgb_pixels.data(), 5, 6, 3);
  const std::string gray_for_rgb = encode_png(rgb_pixels.data(), 6, 5, 1);
  const std::pair<std::vector<std::string>, std::string> refused[] = {
      {{rgb_png}, "expected 2 PNG files (one per image channel), got 1"},
      {{rgb_png, gray_png, gray_png}, "expected 2 PNG files (one per image channel), got 3"},
      {{"not a png at all, but long enough to have a header", gray_png}, "channel 'rgb'"},
      {{rgb_png.substr(0, 20), gray_png}, "bytes that are not a PNG"},
      {{wrong_size, gray_png}, "expected an 8-bit RGB PNG of 5 x 6 pixels"},
      {{gray_for_rgb, gray_png}, "channel 'rgb'"},
      {{rgb_png, rgb_png}, "channel 'gray': expected an 8-bit gray PNG of 7 x 4 pixels"},
  };
  for (const auto& [png, problem] : refused) {
    std::vector<std::string_view> views(png.begin(), png.end());
    EXPECT_TRUE(
        throws_with<std::invalid_argument>([&] { w.append_png(samples[0].pointers(), views, 9); }, problem))
        << problem;
    EXPECT_EQ(w.size(), 3);
    EXPECT_EQ(read_bytes(journal_of(w.path())), journal) << problem;
    EXPECT_EQ(files_under(w.path()), files_before) << problem;
  }
  // the numeric values are still checked
  SampleValues nan_values = samples[0].pointers();
  const double nan[2] = {0, std::numeric_limits<double>::quiet_NaN()};
  nan_values[1] = nan;
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { w.append_png(nan_values, {files[0][0], files[0][1]}, 9); },
                                         "channel 'v': expected finite values"));
  // a PNG whose header fits but whose body does not decode: stored (the caller vouched
  // for it), then found by check() and refused by image()
  std::string broken = files[0][1];
  broken[broken.size() - 20] ^= 0x55;
  EXPECT_EQ(w.append_png(samples[0].pointers(), {files[0][0], broken}, 3), 3);
  w.close();

  const RecordingReader r = RecordingReader::open(w.path());
  ASSERT_EQ(r.size(), 4);
  for (int64_t i = 0; i < 3; ++i) {
    EXPECT_EQ(read_bytes(r.image_path("rgb", i)), files[i][0]);
    EXPECT_EQ(r.image_file("rgb", i), files[i][0]);
    EXPECT_EQ(r.image_file("gray", i), files[i][1]);
    EXPECT_EQ(r.image("rgb", i).pixels, samples[i].values[0]);
    EXPECT_EQ(r.image("gray", i).pixels, samples[i].values[2]);
  }
  EXPECT_EQ(r.numeric_bytes("v").size(), 4u * 16);
  EXPECT_EQ(r.image_file("gray", 3), broken);
  EXPECT_EQ(outcome_of([&] { r.image("gray", 3); }), Outcome::kFormatError);
  const std::vector<RecordingIssue> checked = r.check();
  ASSERT_EQ(checked.size(), 1u) << describe(checked);
  EXPECT_EQ(checked[0].kind, Kind::kDamagedImage);
  EXPECT_EQ(checked[0].sample, 3);
  fs::remove(r.image_path("rgb", 1));
  EXPECT_TRUE(throws_with<FormatError>([&] { r.image_file("rgb", 1); }, "missing"));
}

// close() is idempotent, flushes, and ends appending; flush() and the destructor close too
TEST(Recording, AppendAfterClose) {
  testing::TempDir dir;
  const Schema schema({Channel::numeric("v", {2}, "float64")});
  RecordingWriter w = RecordingWriter::create(dir.path().string(), schema, "r");
  const double v[2] = {1.5, -2.5};
  w.append({v}, 1);
  w.flush();
  w.close();
  EXPECT_FALSE(w.is_open());
  EXPECT_TRUE(throws_with<std::logic_error>([&] { w.append({v}, 2); }, "append() after close()"));
  EXPECT_NO_THROW(w.close());
  EXPECT_NO_THROW(w.flush());
  EXPECT_EQ(w.size(), 1);
  EXPECT_EQ(RecordingReader::open(w.path()).numeric("v"), (std::vector<double>{1.5, -2.5}));
  {
    RecordingWriter scoped = RecordingWriter::create(dir.path().string(), schema, "scoped");
    scoped.append({v}, 1);
    scoped.append({v}, 2);
  }
  const RecordingReader r = RecordingReader::open((dir.path() / "scoped").string());
  EXPECT_EQ(r.size(), 2);
  // repair can take the lock once the writer is gone
  EXPECT_TRUE(repair_recording(r.path()).empty());
}

// a writer that was moved from refuses to append, like a closed one
TEST(Recording, MovedFromWriter) {
  testing::TempDir dir;
  const Schema schema({Channel::numeric("v", {1}, "float64")});
  RecordingWriter a = RecordingWriter::create(dir.path().string(), schema, "r");
  RecordingWriter b = std::move(a);
  const double v = 1;
  EXPECT_EQ(b.append({&v}, 1), 0);
  EXPECT_FALSE(a.is_open());
  EXPECT_NO_THROW(a.close());
  EXPECT_NO_THROW(a.flush());
  EXPECT_THROW(a.append({&v}, 2), std::logic_error);
  EXPECT_THROW(a.append_png({&v}, {}, 2), std::logic_error);
  EXPECT_THROW(a.path(), std::logic_error);
  EXPECT_EQ(a.size(), 0);
}

// one writer per folder: a second create of the label is refused, repair waits for
// the lock, and the first writer goes on undisturbed
TEST(Recording, SecondWriterOnTheSameFolder) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  RecordingWriter first = RecordingWriter::create(dir.path().string(), schema, "r");
  std::vector<RawSample> samples = write_samples(first, schema, 2, 31);
  const std::string before = read_bytes(journal_of(first.path()));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { RecordingWriter::create(dir.path().string(), schema, "r"); }, "exists already"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { RecordingWriter::create(dir.path().string(), Schema::forklift(2, 2), "r"); }, "exists already"));
  EXPECT_TRUE(throws_with<IoError>([&] { repair_recording(first.path()); }, "lock"));
  EXPECT_EQ(read_bytes(journal_of(first.path())), before);
  Rng rng(32);
  for (int i = 2; i < 4; ++i) {
    samples.push_back(random_sample(schema, rng, 100.0 + i * 0.125));
    EXPECT_EQ(first.append(samples.back().pointers(), samples.back().time_stamp), i);
  }
  first.close();
  const RecordingReader r = RecordingReader::open(first.path());
  EXPECT_TRUE(r.check().empty()) << describe(r.check());
  expect_samples(r, samples, iota(4));
  EXPECT_TRUE(repair_recording(first.path()).empty());
}

// readers see the samples appended before they opened, whatever the policy; a reader
// is a snapshot
TEST(Recording, ReadingWhileWriting) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  int label = 0;
  for (const char* policy : {"every", "every:100", "close"}) {
    SCOPED_TRACE(policy);
    RecordingWriter w = RecordingWriter::create(dir.path().string(), schema, "r" + std::to_string(label++), 0,
                                                "", Durability::parse(policy));
    std::vector<RawSample> samples = write_samples(w, schema, 3, 41);
    const RecordingReader early = RecordingReader::open(w.path());
    EXPECT_TRUE(early.issues().empty()) << describe(early.issues());
    EXPECT_TRUE(early.check().empty()) << describe(early.check());
    expect_samples(early, samples, iota(3));
    Rng rng(42);
    for (int i = 3; i < 6; ++i) {
      samples.push_back(random_sample(schema, rng, 100.0 + i * 0.125));
      w.append(samples.back().pointers(), samples.back().time_stamp);
    }
    const RecordingReader later = RecordingReader::open(w.path());
    expect_samples(later, samples, iota(6));
    EXPECT_EQ(early.size(), 3);
    expect_samples(early, samples, iota(3));
    w.close();
    expect_samples(RecordingReader::open(w.path()), samples, iota(6));
  }
}

// readers in other threads open the recording while a thread appends to it: each sees
// a prefix of what was appended, whole and checked (the files of an append under way
// show as orphans, and nothing else), never fewer samples than before
// (ThreadSanitizer runs this too: scripts/sanitize.sh with SANITIZE=thread)
TEST(Recording, ReadersInOtherThreadsWhileOneWrites) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  constexpr int kSamples = 120, kReaders = 2;
  Rng rng(43);
  std::vector<RawSample> samples;
  for (int i = 0; i < kSamples; ++i) samples.push_back(random_sample(schema, rng, 10.0 + i * 0.25));
  RecordingWriter w = RecordingWriter::create(dir.path().string(), schema, "threads", 0, "", Durability::parse("every"));
  const std::string path = w.path();
  std::thread writer([&] {
    for (const RawSample& s : samples) w.append(s.pointers(), s.time_stamp);
  });
  std::vector<std::thread> readers;
  for (int t = 0; t < kReaders; ++t) {
    readers.emplace_back([&] {
      int64_t last = 0;
      while (last < kSamples) {
        const RecordingReader r = RecordingReader::open(path);
        std::vector<RecordingIssue> damage = r.check();  // files of the append under way are no damage
        std::erase_if(damage, [](const RecordingIssue& i) { return i.kind == RecordingIssue::Kind::kOrphanFile; });
        EXPECT_TRUE(damage.empty()) << describe(damage);
        EXPECT_GE(r.size(), last);
        last = r.size();
        expect_samples(r, samples, iota(last));
      }
    });
  }
  writer.join();
  for (auto& r : readers) r.join();
  w.close();
  expect_samples(RecordingReader::open(path), samples, iota(kSamples));
}

// the folder's name: the given label, or the local time with _2, _3 ... if taken
TEST(Recording, Labels) {
  testing::TempDir dir;
  const Schema schema({Channel::numeric("v", {1})});
  const std::regex time_label(R"(\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d)");
  {
    RecordingWriter w = RecordingWriter::create(dir.file("auto"), schema);
    EXPECT_TRUE(std::regex_match(w.info().label, time_label)) << w.info().label;
    EXPECT_EQ(fs::path(w.path()).filename().string(), w.info().label);
    EXPECT_EQ(RecordingReader::open(w.path()).info().label, w.info().label);
  }
  // every label of the coming minute is taken, and its _2: an automatic label gets _3
  const std::string root = dir.file("taken");
  const std::time_t now = std::time(nullptr);
  std::set<std::string> taken;
  for (int s = -1; s < 60; ++s) {
    const std::time_t t = now + s;
    std::tm local;
    localtime_r(&t, &local);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%d_%H-%M-%S", &local);
    fs::create_directories(fs::path(root) / text);
    fs::create_directories(fs::path(root) / (std::string(text) + "_2"));
    taken.insert(text);
  }
  {
    RecordingWriter w = RecordingWriter::create(root, schema);
    const std::string label = w.info().label;
    ASSERT_GT(label.size(), 2u);
    EXPECT_EQ(label.substr(label.size() - 2), "_3") << label;
    EXPECT_TRUE(taken.count(label.substr(0, label.size() - 2))) << label;
    EXPECT_EQ(fs::path(w.path()).filename().string(), label);
  }
  // a given label that is taken is an error, not a suffix
  RecordingWriter::create(dir.file("given"), schema, "run");
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { RecordingWriter::create(dir.file("given"), schema, "run"); }, "exists already"));
  EXPECT_EQ(RecordingWriter::create(dir.file("given"), schema, std::string(128, 'L')).info().label,
            std::string(128, 'L'));
  for (const std::string& label :
       {std::string("."), std::string(".."), std::string("a/b"), std::string("../x"), std::string("a b"),
        std::string(129, 'L'), std::string("caf\xC3\xA9"), std::string("x\n"), std::string("a\\b"),
        std::string("a:b")}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>(
        [&] { RecordingWriter::create(dir.file("bad"), schema, label); }, "a label has letters, digits"))
        << label;
  }
  EXPECT_FALSE(fs::exists(dir.file("bad")) && !fs::is_empty(dir.file("bad")));
}

// a label starting with '.' would make a hidden folder, which Memory leaves alone:
// such a recording could be written but never learned from
TEST(Recording, LabelThatWouldBeHidden) {
  testing::TempDir dir;
  const Schema schema({Channel::numeric("v", {1})});
  EXPECT_THROW(RecordingWriter::create(dir.path().string(), schema, ".cache"), std::invalid_argument)
      << "BUG: a label beginning with '.' is accepted; Memory::open ignores the folder it makes";
}

// ---- crashes and damage ----

// a journal cut inside its last record (an interrupted append): open() reports the
// torn tail, check() adds the images of the lost sample, repair_recording() removes
// exactly those and the recording is whole again
TEST(Recording, TornTailIsReportedAndRepaired) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const uint64_t R = record_bytes(schema);
  for (const uint64_t cut : {uint64_t{1}, R / 2, R - 1}) {
    SCOPED_TRACE("cut " + std::to_string(cut) + " of " + std::to_string(R));
    const Written w = record(dir.path().string(), schema, 5, 51, "r" + std::to_string(cut));
    const std::string journal = journal_of(w.path);
    fs::resize_file(journal, kHeaderBytes + 4 * R + cut);

    const RecordingReader r = RecordingReader::open(w.path);
    ASSERT_EQ(r.issues().size(), 1u) << describe(r.issues());
    const RecordingIssue& torn = r.issues()[0];
    EXPECT_EQ(torn.kind, Kind::kTornTail);
    EXPECT_EQ(torn.sample, 4);
    EXPECT_EQ(torn.offset, kHeaderBytes + 4 * R);
    EXPECT_EQ(torn.bytes, cut);
    EXPECT_EQ(torn.file, journal);
    EXPECT_NE(torn.message.find(std::to_string(cut) + " bytes after the last complete record"),
              std::string::npos)
        << torn.message;
    expect_samples(r, w.samples, iota(4));

    const std::vector<RecordingIssue> checked = r.check();
    std::vector<RecordingIssue> expected{torn};
    for (const char* channel : {"rgb", "gray"}) {
      const std::string file = (fs::path(w.path) / "images" / channel / "000004.png").string();
      expected.push_back({Kind::kOrphanFile, -1, 0, file_size(file), file, ""});
    }
    ASSERT_EQ(checked.size(), 3u) << describe(checked);
    for (const RecordingIssue& i : of_kinds(checked, {Kind::kOrphanFile})) {
      EXPECT_TRUE(i.file == expected[1].file || i.file == expected[2].file) << i.file;
      EXPECT_EQ(i.sample, -1);
      EXPECT_EQ(i.bytes, file_size(i.file));
    }
    EXPECT_TRUE(same_issue(of_kinds(checked, {Kind::kTornTail}).at(0), torn));

    const std::vector<RecordingIssue> removed = repair_recording(w.path);
    expect_same_issues(removed, of_kinds(checked, {Kind::kTornTail, Kind::kOrphanFile}));
    EXPECT_EQ(file_size(journal), kHeaderBytes + 4 * R);
    EXPECT_FALSE(fs::exists(expected[1].file));
    EXPECT_FALSE(fs::exists(expected[2].file));
    const RecordingReader repaired = RecordingReader::open(w.path);
    EXPECT_TRUE(repaired.issues().empty()) << describe(repaired.issues());
    EXPECT_TRUE(repaired.check().empty()) << describe(repaired.check());
    expect_samples(repaired, w.samples, iota(4));
    EXPECT_TRUE(repair_recording(w.path).empty()) << "a second repair has nothing to do";
  }
}

// a crash after the image but before its record: only an orphan image, no torn tail;
// a journal cut into its header is no journal
TEST(Recording, CleanCutAndCutHeader) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const uint64_t R = record_bytes(schema);
  const Written w = record(dir.path().string(), schema, 3, 52);
  fs::resize_file(journal_of(w.path), kHeaderBytes + 2 * R);
  const RecordingReader r = RecordingReader::open(w.path);
  EXPECT_TRUE(r.issues().empty()) << describe(r.issues());
  const std::vector<RecordingIssue> checked = r.check();
  EXPECT_EQ(checked.size(), 2u) << describe(checked);
  EXPECT_EQ(of_kinds(checked, {Kind::kOrphanFile}).size(), 2u) << describe(checked);
  expect_same_issues(repair_recording(w.path), checked);
  EXPECT_TRUE(RecordingReader::open(w.path).check().empty());
  // no complete record at all: every sample is gone, the recording still opens
  fs::resize_file(journal_of(w.path), kHeaderBytes + R / 3);
  const RecordingReader none = RecordingReader::open(w.path);
  EXPECT_EQ(none.size(), 0);
  ASSERT_EQ(none.issues().size(), 1u);
  EXPECT_EQ(none.issues()[0].kind, Kind::kTornTail);
  EXPECT_EQ(none.issues()[0].sample, 0);
  EXPECT_EQ(none.issues()[0].offset, kHeaderBytes);
  for (uint64_t size : {uint64_t{0}, uint64_t{1}, kHeaderBytes - 1}) {
    fs::resize_file(journal_of(w.path), size);
    EXPECT_TRUE(throws_with<FormatError>([&] { RecordingReader::open(w.path); }, "no header")) << size;
  }
}

// a record that fails its checksum inside the journal is reported and skipped; the
// others read as they were; repair leaves it (and its image) alone
TEST(Recording, CorruptRecordInTheMiddle) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const uint64_t R = record_bytes(schema);
  const Written w = record(dir.path().string(), schema, 5, 61);
  const std::string journal = journal_of(w.path);
  flip_byte(journal, kHeaderBytes + 2 * R + 30);
  const std::string damaged = read_bytes(journal);
  const RecordingReader r = RecordingReader::open(w.path);
  ASSERT_EQ(r.issues().size(), 1u) << describe(r.issues());
  const RecordingIssue& bad = r.issues()[0];
  EXPECT_EQ(bad.kind, Kind::kCorruptRecord);
  EXPECT_EQ(bad.sample, 2);
  EXPECT_EQ(bad.offset, kHeaderBytes + 2 * R);
  EXPECT_EQ(bad.bytes, R);
  EXPECT_EQ(bad.file, journal);
  EXPECT_NE(bad.message.find("sample 2"), std::string::npos) << bad.message;
  expect_samples(r, w.samples, {0, 1, 3, 4});

  // the skipped sample's images are not orphans: an acknowledged sample recorded them
  const std::vector<RecordingIssue> checked = r.check();
  EXPECT_EQ(checked.size(), 1u) << "BUG: the images of a corrupt record are reported as orphans:\n"
                                << describe(checked);
  const std::vector<RecordingIssue> removed = repair_recording(w.path);
  EXPECT_TRUE(removed.empty()) << "BUG: repair removed the corrupt record's images:\n" << describe(removed);
  EXPECT_EQ(read_bytes(journal), damaged) << "repair changed a journal with no torn tail";
  EXPECT_TRUE(fs::exists(fs::path(w.path) / "images" / "rgb" / "000002.png"));
  EXPECT_TRUE(fs::exists(fs::path(w.path) / "images" / "gray" / "000002.png"));
  expect_samples(RecordingReader::open(w.path), w.samples, {0, 1, 3, 4});
}

// any one flipped byte of a record is found: inside the journal it is a corrupt
// record, in the last record a torn tail; nothing else is lost
TEST(Recording, EveryFlippedRecordByteIsFound) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const uint64_t R = record_bytes(schema);
  const Written w = record(dir.path().string(), schema, 3, 62);
  const std::string journal = journal_of(w.path);
  const std::string original = read_bytes(journal);
  for (uint64_t b = 0; b < R; ++b) {
    for (const int64_t position : {int64_t{1}, int64_t{2}}) {
      std::string bytes = original;
      bytes[kHeaderBytes + position * R + b] ^= static_cast<char>(0x80);
      rewrite(journal, bytes);
      const RecordingReader r = RecordingReader::open(w.path);
      ASSERT_EQ(r.size(), 2) << "byte " << b << " of record " << position;
      ASSERT_EQ(r.issues().size(), 1u) << "byte " << b << " of record " << position;
      EXPECT_EQ(r.issues()[0].kind, position == 1 ? Kind::kCorruptRecord : Kind::kTornTail);
      EXPECT_EQ(r.issues()[0].offset, kHeaderBytes + position * R);
      EXPECT_EQ(r.issues()[0].sample, position);
      EXPECT_EQ(r.index(1), position == 1 ? 2 : 1);
    }
  }
}

// a missing or damaged image is found by check() and refused by image(), with the file named
TEST(Recording, MissingAndDamagedImages) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written w = record(dir.path().string(), schema, 5, 71);
  const RecordingReader r = RecordingReader::open(w.path);
  const std::string missing = r.image_path("rgb", 1);
  const std::string flipped = r.image_path("gray", 2);
  const std::string longer = r.image_path("rgb", 3);
  const std::string shorter = r.image_path("gray", 4);
  const std::string other = r.image_path("rgb", 0);
  fs::remove(missing);
  flip_byte(flipped, file_size(flipped) / 2);
  write_bytes(longer, read_bytes(longer) + "x");
  const std::string short_bytes = read_bytes(shorter);
  write_bytes(shorter, short_bytes.substr(0, short_bytes.size() - 1));
  // a valid PNG of the right shape, but not the one recorded
  std::vector<uint8_t> pixels = w.samples[0].values[1];
  pixels[0] ^= 1;
  write_bytes(other, encode_png(pixels.data(), 6, 5, 3));

  const std::pair<std::string, Kind> expected[] = {{missing, Kind::kMissingImage},
                                                   {flipped, Kind::kDamagedImage},
                                                   {longer, Kind::kDamagedImage},
                                                   {shorter, Kind::kDamagedImage},
                                                   {other, Kind::kDamagedImage}};
  const std::vector<RecordingIssue> checked = r.check();
  ASSERT_EQ(checked.size(), 5u) << describe(checked);
  EXPECT_TRUE(r.issues().empty()) << "opening does not look at images";
  for (const auto& [name, kind] : expected) {
    SCOPED_TRACE(name);
    const std::string& file = name;  // captured by the lambda: not a structured binding (clang < 16)
    const auto it =
        std::find_if(checked.begin(), checked.end(), [&](const RecordingIssue& i) { return i.file == file; });
    ASSERT_NE(it, checked.end()) << describe(checked);
    EXPECT_EQ(it->kind, kind);
    const int64_t sample = std::stoll(fs::path(file).stem().string());
    EXPECT_EQ(it->sample, sample);
    const std::string channel = fs::path(file).parent_path().filename().string();
    std::string message;
    EXPECT_EQ(outcome_of([&] { r.image(channel, sample); }, &message), Outcome::kFormatError) << message;
    EXPECT_NE(message.find(file), std::string::npos) << message;
    try {
      r.image(channel, sample);
    } catch (const FormatError& e) {
      EXPECT_EQ(e.path(), file);
    }
  }
  EXPECT_TRUE(throws_with<FormatError>([&] { r.image("rgb", 1); }, "missing"));
  EXPECT_TRUE(throws_with<FormatError>([&] { r.image("gray", 2); }, "differs from what was recorded"));
  EXPECT_TRUE(throws_with<FormatError>([&] { r.image("gray", 4); }, "differs from what was recorded"));
  EXPECT_TRUE(throws_with<FormatError>([&] { r.image("rgb", 0); }, "differs from what was recorded"));
  // the intact images still read, and repair removes none of the damaged ones
  EXPECT_EQ(r.image("gray", 0).pixels, w.samples[0].values[5]);
  EXPECT_EQ(r.image("rgb", 2).pixels, w.samples[2].values[1]);
  EXPECT_TRUE(repair_recording(w.path).empty());
  for (const auto& [file, kind] : expected) EXPECT_EQ(fs::exists(file), kind != Kind::kMissingImage) << file;
  EXPECT_THROW(r.image("rgb", 5), std::out_of_range);
  EXPECT_THROW(r.image("rgb", -1), std::out_of_range);
}

// an image file that is not a file at all is damaged, not a crash
TEST(Recording, ImageThatIsAFolder) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written w = record(dir.path().string(), schema, 2, 72);
  const RecordingReader r = RecordingReader::open(w.path);
  const std::string file = r.image_path("rgb", 1);
  fs::remove(file);
  fs::create_directories(file);
  EXPECT_EQ(outcome_of([&] { r.image("rgb", 1); }), Outcome::kFormatError);
  const std::vector<RecordingIssue> checked = r.check();
  ASSERT_EQ(checked.size(), 1u) << describe(checked);
  EXPECT_EQ(checked[0].kind, Kind::kDamagedImage);
  EXPECT_EQ(checked[0].file, file);
}

// files no sample refers to: images of samples never recorded, temporaries of an
// interrupted image or metadata write, strays; repair removes exactly those
TEST(Recording, OrphanFilesAreRemovedByRepair) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written w = record(dir.path().string(), schema, 3, 81);
  const fs::path rec(w.path);
  const std::set<std::string> before = files_under(w.path);
  const std::string orphans[] = {
      (rec / "images" / "rgb" / "000099.png").string(), (rec / "images" / "rgb" / "000003.png.tmp").string(),
      (rec / "images" / "gray" / "000000.png.tmp").string(), (rec / "images" / "gray" / "notes.txt").string(),
      (rec / "recording.json.tmp-1234").string()};
  for (const std::string& file : orphans) write_bytes(file, "partial " + file);
  const RecordingReader r = RecordingReader::open(w.path);
  EXPECT_TRUE(r.issues().empty());
  const std::vector<RecordingIssue> checked = r.check();
  ASSERT_EQ(checked.size(), std::size(orphans)) << describe(checked);
  std::set<std::string> reported;
  for (const RecordingIssue& i : checked) {
    EXPECT_EQ(i.kind, Kind::kOrphanFile) << i.file;
    EXPECT_EQ(i.sample, -1);
    EXPECT_EQ(i.bytes, 8 + i.file.size()) << i.file;
    reported.insert(i.file);
  }
  EXPECT_EQ(reported, std::set<std::string>(std::begin(orphans), std::end(orphans)));
  expect_same_issues(repair_recording(w.path), checked);
  for (const std::string& file : orphans) EXPECT_FALSE(fs::exists(file)) << file;
  EXPECT_EQ(files_under(w.path), before);
  const RecordingReader repaired = RecordingReader::open(w.path);
  EXPECT_TRUE(repaired.check().empty()) << describe(repaired.check());
  expect_samples(repaired, w.samples, iota(3));
}

// a failed disk write ends the writer: what was acknowledged stays readable
TEST(Recording, IoErrorEndsTheWriter) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  RecordingWriter w = RecordingWriter::create(dir.path().string(), schema, "r");
  std::vector<RawSample> samples = write_samples(w, schema, 2, 91);
  const std::string journal = read_bytes(journal_of(w.path()));
  // the image folder vanishes: the next image cannot be written
  fs::remove_all(fs::path(w.path()) / "images" / "gray");
  Rng rng(92);
  const RawSample next = random_sample(schema, rng, 5);
  EXPECT_THROW(w.append(next.pointers(), 5), IoError);
  EXPECT_EQ(w.size(), 2);
  EXPECT_TRUE(
      throws_with<std::logic_error>([&] { w.append(next.pointers(), 6); }, "an earlier append failed"));
  EXPECT_NO_THROW(w.close());
  EXPECT_FALSE(w.is_open());
  const RecordingReader r = RecordingReader::open(w.path());
  EXPECT_EQ(read_bytes(journal_of(w.path())), journal);
  EXPECT_EQ(r.size(), 2);
  EXPECT_TRUE(r.issues().empty()) << describe(r.issues());
  EXPECT_EQ(r.numeric_bytes("f32"), [&] {
    std::vector<uint8_t> v = samples[0].values[4];
    v.insert(v.end(), samples[1].values[4].begin(), samples[1].values[4].end());
    return v;
  }());
  // the vanished images are reported missing; the orphan rgb image of the failed sample too
  const std::vector<RecordingIssue> checked = r.check();
  EXPECT_EQ(of_kinds(checked, {Kind::kMissingImage}).size(), 2u) << describe(checked);
  EXPECT_EQ(of_kinds(checked, {Kind::kOrphanFile}).size(), 1u) << describe(checked);
}

// ---- foreign and damaged files ----

// every flipped header byte, another schema's journal, or bytes that are no journal at
// all: a FormatError, never a crash
TEST(Recording, ForeignOrDamagedJournal) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written w = record(dir.path().string(), schema, 3, 101);
  const Written other = record(dir.path().string(), Schema::forklift(4, 6), 3, 102, "other");
  const std::string journal = journal_of(w.path);
  const std::string original = read_bytes(journal);
  for (uint64_t b = 0; b < kHeaderBytes; ++b) {
    for (const uint8_t mask : {uint8_t{0x01}, uint8_t{0xFF}}) {
      std::string bytes = original;
      bytes[b] ^= static_cast<char>(mask);
      rewrite(journal, bytes);
      std::string message;
      EXPECT_EQ(outcome_of([&] { RecordingReader::open(w.path); }, &message), Outcome::kFormatError)
          << "header byte " << b << ": " << message;
    }
  }
  write_bytes(journal, read_bytes(journal_of(other.path)));
  EXPECT_TRUE(throws_with<FormatError>([&] { RecordingReader::open(w.path); }, "does not belong"));
  Rng rng(103);
  std::string noise(2000, '\0');
  for (char& c : noise) c = static_cast<char>(rng.bits());
  write_bytes(journal, noise);
  EXPECT_TRUE(throws_with<FormatError>([&] { RecordingReader::open(w.path); }, "not an mlr journal"));
  write_bytes(journal, "MLRJOURN" + noise);
  EXPECT_TRUE(throws_with<FormatError>([&] { RecordingReader::open(w.path); }, "corrupted header"));
  // a header of the right schema but another record size, checksum made to fit
  std::string bytes = original;
  const uint32_t wrong_size = static_cast<uint32_t>(record_bytes(schema) + 8);
  std::memcpy(bytes.data() + 12, &wrong_size, 4);
  const uint32_t crc = detail::crc32c_portable(bytes.data(), 60);
  std::memcpy(bytes.data() + 60, &crc, 4);
  write_bytes(journal, bytes);
  EXPECT_TRUE(throws_with<FormatError>([&] { RecordingReader::open(w.path); }, "does not belong"));
  EXPECT_EQ(outcome_of([&] { repair_recording(w.path); }), Outcome::kFormatError);
  EXPECT_EQ(read_bytes(journal), bytes) << "repair changed a journal it could not read";
  // the journal is a folder
  fs::remove(journal);
  fs::create_directories(journal);
  EXPECT_EQ(outcome_of([&] { RecordingReader::open(w.path); }), Outcome::kFormatError);
}

// a journal of a later format version is refused, even with a valid header checksum
TEST(Recording, JournalOfAnotherVersion) {
  testing::TempDir dir;
  const Written w = record(dir.path().string(), every_dtype_schema(), 2, 104);
  const std::string journal = journal_of(w.path);
  std::string bytes = read_bytes(journal);
  const uint32_t version = 2;
  std::memcpy(bytes.data() + 8, &version, 4);
  const uint32_t crc = detail::crc32c_portable(bytes.data(), 60);
  std::memcpy(bytes.data() + 60, &crc, 4);
  write_bytes(journal, bytes);
  EXPECT_EQ(outcome_of([&] { RecordingReader::open(w.path); }), Outcome::kFormatError)
      << "BUG: the journal header's version field is never checked";
}

// random damage anywhere in the journal: a FormatError or a reader whose every
// accessor works
TEST(Recording, RandomJournalDamageNeverCrashes) {
  testing::TempDir dir;
  const Schema schema = every_dtype_schema();
  const Written w = record(dir.path().string(), schema, 4, 111);
  const std::string journal = journal_of(w.path);
  const std::string original = read_bytes(journal);
  Rng rng(112);
  for (int trial = 0; trial < 300; ++trial) {
    std::string bytes = original;
    const int flips = static_cast<int>(rng.integer(1, 8));
    for (int f = 0; f < flips; ++f) {
      bytes[static_cast<size_t>(rng.integer(0, static_cast<int64_t>(bytes.size()) - 1))] =
          static_cast<char>(rng.bits());
    }
    if (rng.integer(0, 3) == 0)
      bytes.resize(static_cast<size_t>(rng.integer(0, static_cast<int64_t>(bytes.size()))));
    rewrite(journal, bytes);
    std::string message;
    const Outcome outcome = outcome_of(
        [&] {
          const RecordingReader r = RecordingReader::open(w.path);
          for (const Channel& c : schema.channels()) {
            if (!c.is_image()) {
              (void)r.numeric(c.name);
              continue;
            }
            for (int64_t i = 0; i < r.size(); ++i) {
              if (outcome_of([&] { (void)r.image(c.name, i); }) == Outcome::kOtherError) {
                throw std::logic_error("image() threw something other than FormatError");
              }
            }
          }
          (void)r.check();
        },
        &message);
    ASSERT_NE(outcome, Outcome::kOtherError) << "trial " << trial << ": " << message;
  }
}

// damaged or foreign metadata is a FormatError naming recording.json
TEST(Recording, DamagedMetadata) {
  testing::TempDir dir;
  const Written w = record(dir.path().string(), every_dtype_schema(), 2, 121);
  const std::string meta = w.path + "/recording.json";
  const std::string original = read_bytes(meta);
  const nlohmann::json j = nlohmann::json::parse(original);
  const auto with = [&](const std::string& key, const nlohmann::json& value) {
    nlohmann::json k = j;
    if (value.is_discarded()) {
      k.erase(key);
    } else {
      k[key] = value;
    }
    return k.dump();
  };
  const nlohmann::json gone = nlohmann::json::value_t::discarded;
  const std::string cases[] = {
      "",
      "{",
      "[]",
      "null",
      original.substr(0, original.size() / 2),
      with("format", "something-else"),
      with("format", 5),
      with("version", 2),
      with("version", 0),
      with("version", -1),
      with("version", "1"),
      with("label", gone),
      with("created", 7),
      with("rate_hz", "fast"),
      with("source", gone),
      with("schema", gone),
      with("schema", nlohmann::json::array()),
      with("schema", nlohmann::json::parse(
                         R"({"channels":[{"name":"v","kind":"numeric","dtype":"int7","shape":[1]}]})")),
      // another valid schema: the journal does not belong to it
      with("schema", nlohmann::json::parse(Schema::forklift(4, 6).to_json())),
      std::string(50, '[') + std::string(50, ']'),
      original + std::string((1 << 20) + 1, ' '),
  };
  for (const std::string& text : cases) {
    write_bytes(meta, text);
    std::string message;
    EXPECT_EQ(outcome_of([&] { RecordingReader::open(w.path); }, &message), Outcome::kFormatError)
        << text.substr(0, 200) << ": " << message;
    EXPECT_NE(message.find(w.path), std::string::npos) << message;
  }
  fs::remove(meta);
  EXPECT_TRUE(throws_with<FormatError>([&] { RecordingReader::open(w.path); }, "not a recording"));
  EXPECT_THROW(RecordingReader::open(dir.file("nothing")), IoError);
  write_bytes(dir.file("plain"), "x");
  EXPECT_THROW(RecordingReader::open(dir.file("plain")), IoError);
}

}  // namespace
}  // namespace mlr

namespace mlr {
namespace {

// a sample given by name: converted to each channel's dtype, every check made before
// anything is written (what Python's Recording.append hands over as it is)
TEST(Recording, AppendsASampleByName) {
  testing::TempDir dir;
  const Schema schema({Channel::image("camera", 2, 3, 1), Channel::numeric("count", {2}, "int32"),
                       Channel::numeric("pose", {3}, "float32")});
  RecordingWriter w = RecordingWriter::create(dir.file("root"), schema, "named");
  const uint8_t pixels[6] = {1, 2, 3, 4, 5, 6};
  const double count[2] = {7, -8}, pose[3] = {0.5, 1.5, -2};
  const auto sample = [&](const double* c, const double* p) {
    Sample s;
    s.add("pose", ValueType::kF64, {3}, p);  // any order, any numeric type
    s.add("camera", ValueType::kU8, {2, 3}, pixels, true);  // one channel: height x width
    s.add("count", ValueType::kF64, {1, 2}, c);              // another shape of the same size
    return s;
  };
  EXPECT_EQ(w.append(sample(count, pose), 1.0), 0);
  const double fraction[2] = {1.5, 0}, huge[2] = {1e10, 0}, nan[3] = {0, std::nan(""), 0};
  const std::pair<Sample, std::string> bad[] = {
      {sample(fraction, pose), "'count': expected whole numbers in the range of int32, got 1.5 at position 0"},
      {sample(huge, pose), "'count': expected whole numbers in the range of int32, got 10000000000 at position 0"},
      {sample(count, nan), "'pose': expected finite values, got nan at position 1"},
  };
  for (const auto& [bad_sample, message] : bad) {
    const auto& s = bad_sample;  // captured by the lambda: not a structured binding (clang < 16)
    EXPECT_TRUE(testing::throws_with<std::invalid_argument>([&] { w.append(s, 2.0); }, message)) << message;
  }
  Sample missing;
  missing.add("pose", ValueType::kF64, {3}, pose);
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([&] { w.append(missing); }, "missing camera, count"));
  Sample extra = sample(count, pose);
  extra.add("speed", ValueType::kF64, {1}, pose);
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>(
      [&] { w.append(extra); }, "unknown channel 'speed': the recording has camera, count, pose"));
  Sample wide;
  wide.add("camera", ValueType::kU8, {2, 3, 3}, pixels, true);
  wide.add("count", ValueType::kF64, {2}, count);
  wide.add("pose", ValueType::kF64, {4}, pose);
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>(
      [&] { w.append(wide); }, "'camera': expected an image of shape (2, 3, 1), got (2, 3, 3)"));
  EXPECT_EQ(w.append(sample(count, pose), 3.0), 1);  // nothing was written in between
  w.close();
  const RecordingReader r = RecordingReader::open(w.path());
  ASSERT_EQ(r.size(), 2);
  EXPECT_EQ(r.numeric("count"), (std::vector<double>{7, -8, 7, -8}));
  EXPECT_EQ(r.numeric("pose")[4], 1.5);
  EXPECT_EQ(r.image("camera", 1).pixels, std::vector<uint8_t>(pixels, pixels + 6));
}

}  // namespace
}  // namespace mlr
