// Tests the model file (model_file.cpp): Eigenspace::serialize/deserialize and
// save/load round trips bit for bit; damaged, foreign and inconsistent files.
#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <limits>

#include "archive.h"
#include "mlr/eigenspace.h"
#include "mlr/error.h"
#include "mlr/learn.h"
#include "test_data.h"

namespace mlr {
namespace {

using detail::ArchiveWriter;
using detail::DType;
using testing::Outcome;
using testing::outcome_of;
using testing::Rng;
using testing::throws_with;

// a small model with an image transform, values that are not round in binary
Eigenspace small_model(uint64_t seed = 1) {
  Rng rng(seed);
  const int64_t d = 12, n = 3;
  Eigen::VectorXf mean(d);
  for (int64_t p = 0; p < d; ++p) mean[p] = static_cast<float>(rng.uniform(0, 255));
  const Eigen::MatrixXf comps = testing::random_orthonormal(d, n, rng).cast<float>();
  const Eigen::VectorXd sigma = (Eigen::VectorXd(3) << 1234.5678901234, 0.1 + 1e-13, 1e-300).finished();
  return Eigenspace(mean, comps, sigma, 77, sigma.squaredNorm() * (1 + 1e-9),
                    Preprocess::image(4, 9, 3, true, 3, 4));
}

void expect_same_bits(const Eigenspace& a, const Eigenspace& b) {
  ASSERT_EQ(a.n_features(), b.n_features());
  ASSERT_EQ(a.n_components(), b.n_components());
  EXPECT_EQ(std::memcmp(a.mean().data(), b.mean().data(), sizeof(float) * a.n_features()), 0);
  EXPECT_EQ(std::memcmp(a.components().data(), b.components().data(), sizeof(float) * a.components().size()),
            0);
  EXPECT_EQ(
      std::memcmp(a.singular_values().data(), b.singular_values().data(), sizeof(double) * a.n_components()),
      0);
  EXPECT_EQ(a.n_samples(), b.n_samples());
  const double ta = a.total_variance(), tb = b.total_variance();
  EXPECT_EQ(std::memcmp(&ta, &tb, sizeof(double)), 0);
  EXPECT_EQ(a.preprocess(), b.preprocess());
}

// serialize -> deserialize and save -> load give the same model, bit for bit, and
// serializing that again gives the same bytes
TEST(ModelFile, RoundTripIsBitExact) {
  const Eigenspace e = small_model();
  const std::string bytes = e.serialize();
  const Eigenspace back = Eigenspace::deserialize(bytes, "memory");
  expect_same_bits(e, back);
  EXPECT_EQ(back.serialize(), bytes);
  testing::TempDir dir;
  const std::string path = dir.file("model.mlr");
  e.save(path);
  EXPECT_EQ(testing::read_bytes(path), bytes);
  expect_same_bits(e, Eigenspace::load(path));
}

// a learned model round-trips too
TEST(ModelFile, LearnedModelRoundTrips) {
  const MatrixU8 x = testing::random_u8(50, 20, 2);
  LearnOptions o;
  o.n_components = 4;
  const Eigenspace e = learn(x, o);
  expect_same_bits(e, Eigenspace::deserialize(e.serialize(), "memory"));
}

// every truncation of a model's bytes is a FormatError naming the file
TEST(ModelFile, EveryTruncationIsAFormatError) {
  const std::string bytes = small_model().serialize();
  for (size_t n = 0; n < bytes.size(); ++n) {
    try {
      (void)Eigenspace::deserialize(bytes.substr(0, n), "cut.mlr");
      ADD_FAILURE() << n << " of " << bytes.size() << " bytes were accepted";
    } catch (const FormatError& e) {
      EXPECT_EQ(e.path(), "cut.mlr");
    } catch (const std::exception& e) {
      ADD_FAILURE() << n << " bytes: " << typeid(e).name() << ": " << e.what();
    }
  }
}

// a few thousand random single-byte changes are all FormatErrors
TEST(ModelFile, RandomByteFlipsAreFormatErrors) {
  const std::string bytes = small_model().serialize();
  Rng rng(3);
  for (int trial = 0; trial < 4000; ++trial) {
    std::string damaged = bytes;
    const size_t at = static_cast<size_t>(rng.integer(0, static_cast<int64_t>(bytes.size()) - 1));
    damaged[at] = static_cast<char>(damaged[at] ^ static_cast<char>(rng.integer(1, 255)));
    std::string message;
    ASSERT_EQ(outcome_of([&] { (void)Eigenspace::deserialize(damaged, "f"); }, &message),
              Outcome::kFormatError)
        << "byte " << at << ": " << message;
  }
}

// foreign files, a file of another kind, missing files and folders
TEST(ModelFile, ForeignAndMissingFiles) {
  testing::TempDir dir;
  const std::string path = dir.file("x");
  for (const std::string& foreign :
       {std::string(), std::string("{\"n_samples\": 3}"),
        std::string("\x89PNG\r\n\x1a\n") + std::string(200, 'x'), std::string(1000, '\0')}) {
    testing::write_bytes(path, foreign);
    EXPECT_TRUE(throws_with<FormatError>([&] { (void)Eigenspace::load(path); }, path + ": "))
        << foreign.size() << " bytes";
  }
  const double v = 1;
  ArchiveWriter other("MEMINDEX");
  other.add("mean", DType::kF64, {1}, &v);
  other.write(path);
  EXPECT_TRUE(throws_with<FormatError>([&] { (void)Eigenspace::load(path); },
                                       "holds 'MEMINDEX', expected 'EIGSPACE'"));
  try {
    (void)Eigenspace::load(dir.file("missing.mlr"));
    ADD_FAILURE() << "no exception";
  } catch (const IoError& e) {
    EXPECT_EQ(e.error_code(), ENOENT);
  }
  EXPECT_THROW((void)Eigenspace::load(dir.path().string()), FormatError);
  EXPECT_THROW(small_model().save(dir.file("no/such/folder/m.mlr")), IoError);
}

// A model archive with valid checksums whose parts disagree; each field can be
// replaced or left out.
struct Parts {
  std::string meta = R"({"n_samples":77,"total_variance":100.0})";
  std::string preprocess = R"({"kind":"vector","features":4})";
  std::vector<float> mean = {1, 2, 3, 4};
  std::vector<uint64_t> mean_shape = {4};
  DType mean_type = DType::kF32;
  std::vector<float> components = {1, 0, 0, 0, 0, 1, 0, 0};  // two components of 4
  std::vector<uint64_t> components_shape = {2, 4};
  std::vector<double> sigma = {5, 3};
  std::string skip;

  std::string bytes() const {
    ArchiveWriter w("EIGSPACE");
    if (skip != "meta") w.add_text("meta", meta);
    if (skip != "preprocess") w.add_text("preprocess", preprocess);
    if (skip != "mean") w.add("mean", mean_type, mean_shape, mean.data());
    if (skip != "components") w.add("components", DType::kF32, components_shape, components.data());
    if (skip != "singular_values") w.add("singular_values", DType::kF64, {sigma.size()}, sigma.data());
    return w.bytes();
  }
};

TEST(ModelFile, InconsistentContentsAreFormatErrors) {
  EXPECT_NO_THROW((void)Eigenspace::deserialize(Parts().bytes(), "ok"));
  struct Case {
    Parts parts;
    std::string problem;
  };
  std::vector<Case> cases;
  auto add = [&](auto edit, const std::string& problem) {
    Parts p;
    edit(p);
    cases.push_back({p, problem});
  };
  add([](Parts& p) { p.meta = "not json"; }, "bad metadata");
  add([](Parts& p) { p.meta = R"({"total_variance":1})"; }, "bad metadata");
  add([](Parts& p) { p.meta = R"({"n_samples":"many","total_variance":1})"; }, "bad metadata");
  add([](Parts& p) { p.meta = R"([1,2])"; }, "bad metadata");
  add([](Parts& p) { p.meta = std::string(100, '[') + std::string(100, ']'); }, "bad metadata");
  add([](Parts& p) { p.preprocess = R"({"kind":"tensor"})"; }, "bad preprocessing");
  add([](Parts& p) { p.preprocess = ""; }, "bad preprocessing");
  add([](Parts& p) { p.skip = "meta"; }, "entry 'meta' is missing");
  add([](Parts& p) { p.skip = "mean"; }, "entry 'mean' is missing");
  add([](Parts& p) { p.skip = "singular_values"; }, "entry 'singular_values' is missing");
  add([](Parts& p) { p.mean_type = DType::kU8; },
      "entry 'mean' is uint8 with 1 dimensions, expected float32 with 1");
  add([](Parts& p) { p.mean_shape = {2, 2}; }, "entry 'mean' is float32 with 2 dimensions");
  add([](Parts& p) { p.components_shape = {8}; }, "entry 'components' is float32 with 1 dimensions");
  add([](Parts& p) { p.components_shape = {4, 2}; }, "inconsistent shapes");
  add([](Parts& p) { p.sigma = {5}; }, "inconsistent shapes");
  add([](Parts& p) { p.sigma = {3, 5}; }, "inconsistent model (Eigenspace: singular values must decrease)");
  add([](Parts& p) { p.components[1] = std::numeric_limits<float>::quiet_NaN(); }, "inconsistent model");
  add([](Parts& p) { p.meta = R"({"n_samples":0,"total_variance":100.0})"; }, "inconsistent model");
  add([](Parts& p) { p.meta = R"({"n_samples":77,"total_variance":1.0})"; }, "inconsistent model");
  add([](Parts& p) { p.preprocess = R"({"kind":"vector","features":5})"; }, "inconsistent model");
  add(
      [](Parts& p) {
        p.mean_shape = {0};
        p.components_shape = {2, 0};
      },
      "an empty model (2 components of 0 features)");
  for (const Case& c : cases) {
    EXPECT_TRUE(throws_with<FormatError>([&] { (void)Eigenspace::deserialize(c.parts.bytes(), "model.mlr"); },
                                         "model.mlr: " + c.problem))
        << c.problem;
  }
}

}  // namespace
}  // namespace mlr
