// Tests the checksummed container (archive.h) and CRC-32C (crc32c.h): known CRC
// vectors, round trips, and damaged bytes of every kind giving FormatError.
#include "archive.h"

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "crc32c.h"
#include "mlr/error.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::Outcome;
using testing::outcome_of;
using testing::Rng;
using testing::throws_with;

// CRC-32C check values: "123456789" (the catalogue's check value) and RFC 3720 B.4
TEST(Crc32c, KnownVectors) {
  std::vector<uint8_t> zeros(32, 0), ones(32, 0xFF), up(32), down(32);
  for (int i = 0; i < 32; ++i) {
    up[i] = static_cast<uint8_t>(i);
    down[i] = static_cast<uint8_t>(31 - i);
  }
  for (auto* crc : {&crc32c, &crc32c_portable}) {
    EXPECT_EQ(crc("123456789", 9, 0), 0xE3069283u);
    EXPECT_EQ(crc("", 0, 0), 0u);
    EXPECT_EQ(crc(zeros.data(), 32, 0), 0x8A9136AAu);
    EXPECT_EQ(crc(ones.data(), 32, 0), 0x62A8AB43u);
    EXPECT_EQ(crc(up.data(), 32, 0), 0x46DD794Eu);
    EXPECT_EQ(crc(down.data(), 32, 0), 0x113FDB5Cu);
  }
}

// the hardware path equals the table on random buffers of every small length and
// alignment, and a CRC continued over a split buffer equals the CRC of the whole
TEST(Crc32c, FastPathEqualsTable) {
  Rng rng(1);
  std::vector<uint8_t> buffer(1 << 20);
  for (auto& b : buffer) b = static_cast<uint8_t>(rng.bits());
  for (size_t offset = 0; offset < 8; ++offset) {
    for (size_t n = 0; n <= 300; ++n) {
      ASSERT_EQ(crc32c(buffer.data() + offset, n), crc32c_portable(buffer.data() + offset, n))
          << "offset " << offset << ", " << n << " bytes";
    }
  }
  EXPECT_EQ(crc32c(buffer.data(), buffer.size()), crc32c_portable(buffer.data(), buffer.size()));
  for (size_t split : {0, 1, 7, 8, 9, 1000, 65537}) {
    const uint32_t head = crc32c(buffer.data(), split);
    EXPECT_EQ(crc32c(buffer.data() + split, 100000 - split, head), crc32c(buffer.data(), 100000))
        << "split " << split;
    EXPECT_EQ(crc32c_portable(buffer.data() + split, 100000 - split, crc32c_portable(buffer.data(), split)),
              crc32c(buffer.data(), 100000));
  }
}

// an archive of every element type, 0 to 3 dimensions, an empty array and a text
// with a NUL in it
struct Sample {
  std::vector<uint8_t> u8 = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  std::vector<int32_t> i32 = {-1, 2, -3, 4, 2147483647};
  std::vector<int64_t> i64 = {-5, 6, 7, 8, 9, 10, 11, INT64_MIN};
  std::vector<float> f32 = {};
  std::vector<double> f64 = {1.5, -2.25, 1e300, 4.0, 5e-324, 6.0, 7.0};
  double scalar = 3.25;
  std::string text = std::string("h\xc3\xa9llo\0world", 12);

  ArchiveWriter writer(const std::string& kind = "TESTKIND") const {
    ArchiveWriter w(kind);
    w.add("bytes", DType::kU8, {3, 4}, u8.data());
    w.add("ints", DType::kI32, {5}, i32.data());
    w.add("longs", DType::kI64, {2, 2, 2}, i64.data());
    w.add("empty", DType::kF32, {0, 3}, f32.data());
    w.add("doubles.v-1_x", DType::kF64, {7}, f64.data());
    w.add("scalar", DType::kF64, {}, &scalar);
    w.add_text("note", text);
    return w;
  }
};

template <typename T>
std::vector<T> values_of(const ArchiveEntry& e) {
  std::vector<T> out(e.nbytes / sizeof(T));
  if (e.nbytes > 0) std::memcpy(out.data(), e.data, e.nbytes);
  return out;
}

void expect_sample(const ArchiveReader& r, const Sample& s) {
  EXPECT_EQ(r.version(), kArchiveVersion);
  EXPECT_TRUE(r.has("bytes"));
  EXPECT_FALSE(r.has("missing"));
  const ArchiveEntry& bytes = r.get("bytes", DType::kU8, 2);
  EXPECT_EQ(bytes.shape, (std::vector<uint64_t>{3, 4}));
  EXPECT_EQ(values_of<uint8_t>(bytes), s.u8);
  EXPECT_EQ(values_of<int32_t>(r.get("ints", DType::kI32, 1)), s.i32);
  const ArchiveEntry& longs = r.get("longs", DType::kI64, 3);
  EXPECT_EQ(longs.shape, (std::vector<uint64_t>{2, 2, 2}));
  EXPECT_EQ(values_of<int64_t>(longs), s.i64);
  EXPECT_EQ(r.get("empty", DType::kF32, 2).nbytes, 0u);
  EXPECT_EQ(values_of<double>(r.get("doubles.v-1_x", DType::kF64, 1)), s.f64);
  const ArchiveEntry& scalar = r.get("scalar", DType::kF64, 0);
  EXPECT_EQ(values_of<double>(scalar), std::vector<double>{s.scalar});
  EXPECT_EQ(r.text("note"), s.text);
}

// recomputes both checksums after an edit, so that the structural checks behind
// them are what the reader meets
std::string reseal(std::string bytes) {
  const uint32_t header = crc32c(bytes.data(), 60);
  std::memcpy(bytes.data() + 60, &header, 4);
  const uint32_t body = crc32c(bytes.data(), bytes.size() - 8);
  std::memcpy(bytes.data() + bytes.size() - 8, &body, 4);
  return bytes;
}

template <typename T>
std::string with(std::string bytes, size_t at, T value) {
  std::memcpy(bytes.data() + at, &value, sizeof(T));
  return bytes;
}

// bytes to an archive and back, in memory and through a file
TEST(Archive, RoundTrip) {
  const Sample s;
  const std::string bytes = s.writer().bytes();
  EXPECT_EQ(bytes.size() % 8, 0u);
  EXPECT_EQ(bytes.substr(bytes.size() - 4), "MLR.");
  expect_sample(ArchiveReader(bytes, "memory", "TESTKIND"), s);
  EXPECT_EQ(s.writer().bytes(), bytes) << "writing is deterministic";
  testing::TempDir dir;
  const std::string path = dir.file("sample.mlr");
  s.writer().write(path);
  EXPECT_EQ(testing::read_bytes(path), bytes);
  expect_sample(ArchiveReader::open(path, "TESTKIND"), s);
  // writing again replaces the file and leaves no temporary beside it
  s.writer().write(path);
  EXPECT_EQ(
      std::distance(std::filesystem::directory_iterator(dir.path()), std::filesystem::directory_iterator()),
      1);
}

TEST(Archive, WriterRejectsBadArguments) {
  const double v = 1;
  EXPECT_THROW(ArchiveWriter(""), std::invalid_argument);
  EXPECT_THROW(ArchiveWriter("NINECHARS"), std::invalid_argument);
  ArchiveWriter w("K");
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { w.add("", DType::kF64, {1}, &v); }, "bad entry name ''"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.add(std::string(24, 'a'), DType::kF64, {1}, &v); },
                                                 "bad entry name"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.add("a b", DType::kF64, {1}, &v); },
                                                 "bad entry name 'a b'"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { w.add("a/b", DType::kF64, {1}, &v); }, "bad entry name"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.add("four", DType::kF64, {1, 1, 1, 1}, &v); },
                                                 "too many dimensions"));
  w.add(std::string(23, 'a'), DType::kF64, {1}, &v);
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { w.add_text(std::string(23, 'a'), "x"); }, "duplicate entry"));
}

// the reader names what is wrong
TEST(Archive, ReaderRejectsForeignShortAndWrongKind) {
  const std::string bytes = Sample().writer().bytes();
  for (size_t n : {0, 1, 8, 64, 71}) {
    EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader(bytes.substr(0, n), "f", "TESTKIND"); },
                                         "f: truncated: " + std::to_string(n) + " bytes"));
  }
  const std::string text =
      "hello world, this is certainly not an archive but it is long enough to be read as one";
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader(text, "f", "TESTKIND"); },
                                       "not an mlr file (it starts with \"hello wo\")"));
  std::string png = "\x89PNG\r\n\x1a\n" + std::string(100, '\0');
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader(png, "f", "TESTKIND"); },
                                       "it starts with \"\\x89PNG\\x0d\\x0a\\x1a\\x0a\""));
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader(bytes, "f", "OTHER"); },
                                       "holds 'TESTKIND', expected 'OTHER'"));
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader(bytes + "x", "f", "TESTKIND"); },
                                       "unexpected bytes after its end"));
  const ArchiveReader r(bytes, "f", "TESTKIND");
  EXPECT_TRUE(throws_with<FormatError>([&] { r.get("bytes", DType::kF32, 2); },
                                       "entry 'bytes' is uint8 with 2 dimensions, expected float32 with 2"));
  EXPECT_TRUE(throws_with<FormatError>([&] { r.get("bytes", DType::kU8, 1); }, "expected uint8 with 1"));
  EXPECT_TRUE(
      throws_with<FormatError>([&] { r.get("nothing", DType::kU8, 1); }, "entry 'nothing' is missing"));
  EXPECT_TRUE(throws_with<FormatError>([&] { r.text("ints"); }, "entry 'ints' is int32"));
}

// every prefix of a valid archive is a FormatError, and so is every single-byte
// change (both checksums cover every byte)
TEST(Archive, EveryTruncationAndByteFlipIsAFormatError) {
  const std::string bytes = Sample().writer().bytes();
  for (size_t n = 0; n < bytes.size(); ++n) {
    std::string message;
    ASSERT_EQ(outcome_of([&] { ArchiveReader(bytes.substr(0, n), "f", "TESTKIND"); }, &message),
              Outcome::kFormatError)
        << n << " of " << bytes.size() << " bytes: " << message;
  }
  Rng rng(2);
  for (size_t at = 0; at < bytes.size(); ++at) {
    std::string damaged = bytes;
    damaged[at] = static_cast<char>(damaged[at] ^ static_cast<char>(rng.integer(1, 255)));
    std::string message;
    ASSERT_EQ(outcome_of([&] { ArchiveReader(damaged, "f", "TESTKIND"); }, &message), Outcome::kFormatError)
        << "byte " << at << ": " << message;
  }
}

// structural damage behind valid checksums: each inconsistency is caught by name
TEST(Archive, ResealedStructuralDamageIsAFormatError) {
  const std::string bytes = Sample().writer().bytes();
  const size_t entry0 = kArchiveHeaderBytes, entry1 = entry0 + kArchiveEntryBytes;
  struct Case {
    std::string bytes;
    std::string problem;
  };
  const Case cases[] = {
      {with<uint32_t>(bytes, 16, 0), "format version 0 is not supported"},
      {with<uint32_t>(bytes, 16, 2), "format version 2 is not supported"},
      {with<uint32_t>(bytes, 20, 1000000), "the directory does not fit the file"},
      {with<uint64_t>(bytes, 32, 128), "the directory does not fit the file"},
      {with<char>(bytes, entry0, '\0'), "entry 0 has a bad name"},
      {with<char>(bytes, entry0 + 1, ' '), "entry 0 has a bad name"},
      {with<uint64_t>(with<uint64_t>(with<uint64_t>(bytes, entry0, 0x6161616161616161ULL), entry0 + 8,
                                     0x6161616161616161ULL),
                      entry0 + 16, 0x6161616161616161ULL),
       "entry 0 has a bad name"},  // 24 characters, no terminating NUL
      {with<uint64_t>(with<uint64_t>(bytes, entry1, 0x7365747962ULL), entry1 + 8, 0),
       "entry 'bytes' appears twice"},
      {with<uint8_t>(bytes, entry0 + 24, 0), "entry 'bytes' has an unknown type"},
      {with<uint8_t>(bytes, entry0 + 24, 7), "entry 'bytes' has an unknown type"},
      {with<uint8_t>(bytes, entry0 + 25, 4), "entry 'bytes' has 4 dimensions"},
      {with<uint64_t>(bytes, entry0 + 32, uint64_t{1} << 40), "entry 'bytes' is larger than the file"},
      {with<uint64_t>(with<uint64_t>(bytes, entry0 + 32, 30), entry0 + 40, 30),
       "entry 'bytes' is larger than the file"},
      {with<uint64_t>(bytes, entry0 + 40, 200),
       "entry 'bytes' lies outside the file"},  // 3 x 200 from its offset
      {with<uint64_t>(bytes, entry0 + 56, 1), "entry 'bytes' lies outside the file"},
      {with<uint64_t>(bytes, entry0 + 56, 64), "entry 'bytes' lies outside the file"},
      {with<uint64_t>(bytes, entry0 + 56, bytes.size() + 64 * 10), "entry 'bytes' lies outside the file"},
      {with<uint64_t>(bytes, entry0 + 56, UINT64_MAX - 63), "entry 'bytes' lies outside the file"},
      {with<uint64_t>(bytes, 24, bytes.size() + 8), "truncated: the header says"},
  };
  for (const Case& c : cases) {
    EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader(reseal(c.bytes), "f", "TESTKIND"); }, c.problem))
        << c.problem;
  }
}

// random damage to the header and directory behind valid checksums: the reader
// either accepts the bytes or throws FormatError, never anything else, and every
// byte of an accepted entry can be read
TEST(Archive, ResealedRandomDamageNeverCrashes) {
  const std::string bytes = Sample().writer().bytes();
  const size_t directory_end = kArchiveHeaderBytes + 7 * kArchiveEntryBytes;
  const std::vector<std::pair<std::string, std::pair<DType, int>>> names = {
      {"bytes", {DType::kU8, 2}},  {"ints", {DType::kI32, 1}},   {"longs", {DType::kI64, 3}},
      {"empty", {DType::kF32, 2}}, {"scalar", {DType::kF64, 0}}, {"note", {DType::kText, 1}}};
  Rng rng(3);
  int accepted = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string damaged = bytes;
    const int edits = static_cast<int>(rng.integer(1, 3));
    for (int e = 0; e < edits; ++e) {
      const size_t at = static_cast<size_t>(rng.integer(16, static_cast<int64_t>(directory_end) - 1));
      if (at >= 60 && at < 64) continue;  // the header checksum is recomputed anyway
      damaged[at] = static_cast<char>(rng.bits());
    }
    damaged = reseal(damaged);
    std::string message;
    const Outcome o = outcome_of(
        [&] {
          const ArchiveReader r(damaged, "f", "TESTKIND");
          for (const auto& [name, type] : names) {
            if (!r.has(name)) continue;
            try {
              const ArchiveEntry& e = r.get(name, type.first, type.second);
              // reading every byte of an entry must stay in bounds (AddressSanitizer would see it)
              uint64_t sum = 0;
              for (uint64_t i = 0; i < e.nbytes; ++i) sum += e.data[i];
              (void)sum;
            } catch (const FormatError&) {
            }
          }
        },
        &message);
    ASSERT_NE(o, Outcome::kOtherError) << "trial " << trial << ": " << message;
    accepted += o == Outcome::kAccepted;
  }
  EXPECT_LT(accepted, 3000) << "the damage was caught at least sometimes";
}

// files: missing (IoError), a folder, a header whose size disagrees with the file
TEST(Archive, OpenChecksTheFile) {
  testing::TempDir dir;
  try {
    ArchiveReader::open(dir.file("missing.mlr"), "TESTKIND");
    ADD_FAILURE() << "no exception";
  } catch (const IoError& e) {
    EXPECT_EQ(e.error_code(), ENOENT);
    EXPECT_EQ(e.path(), dir.file("missing.mlr"));
  }
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader::open(dir.path().string(), "TESTKIND"); },
                                       "not a regular file"));
  const std::string bytes = Sample().writer().bytes();
  const std::string path = dir.file("cut.mlr");
  testing::write_bytes(path, bytes.substr(0, bytes.size() - 100));
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader::open(path, "TESTKIND"); },
                                       "truncated: the header says " + std::to_string(bytes.size()) +
                                           " bytes, the file has " + std::to_string(bytes.size() - 100)));
  testing::write_bytes(path, bytes.substr(0, 40));
  EXPECT_TRUE(
      throws_with<FormatError>([&] { ArchiveReader::open(path, "TESTKIND"); }, "truncated: 40 bytes"));
  testing::write_bytes(path, bytes + "trailing");
  EXPECT_TRUE(throws_with<FormatError>([&] { ArchiveReader::open(path, "TESTKIND"); },
                                       "8 unexpected bytes after its end"));
  // a header that claims an enormous file is refused before anything that size is allocated
  testing::write_bytes(path, reseal(with<uint64_t>(bytes, 24, uint64_t{1} << 50)));
  EXPECT_TRUE(
      throws_with<FormatError>([&] { ArchiveReader::open(path, "TESTKIND"); }, "truncated: the header says"));
  EXPECT_THROW(Sample().writer().write(dir.file("no/such/folder/x.mlr")), IoError);
}

}  // namespace
}  // namespace mlr::detail
