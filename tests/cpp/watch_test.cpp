// The watch: the largest discrepancy of a sample's watched values with a stored
// sample's, over its reference; the checks on what it is built from and judges; its
// archive inside a model file, and a damaged one refused.
#include "mlr/watch.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "mlr/error.h"
#include "mlr/model.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::TempDir;
using testing::throws_with;

// two channels: ir (3 values) and fork (1), four stored samples
Watch small_watch(double threshold = 10, int steps = 1, double clearance = std::numeric_limits<double>::infinity()) {
  Eigen::MatrixXf values(4, 4);
  values << 5, 5, 1, 2,  //
      4, 4, 4, 4,        //
      3, 2, 1, 0,        //
      0, 0.1f, 0.2f, 0.3f;
  return Watch({{"ir", 3}, {"fork", 1}}, values, Eigen::Vector4f(0.5f, 1, 0.25f, 0.01f), threshold, steps,
               clearance);
}

TEST(Watch, JudgesTheLargestDiscrepancyOverItsReference) {
  const Watch w = small_watch();
  const float ir[3] = {2.0f, 4.0f, 2.2f};  // against sample 1: 3/0.5, 0, 0.2/0.25
  const float fork[1] = {0.1f};
  Sample s;
  s.add("ir", ValueType::kF32, {3}, ir);
  s.add("fork", ValueType::kF32, {1}, fork);
  const Watch::Verdict v = w.judge(s, 1);
  EXPECT_NEAR(v.discrepancy, 6.0f, 1e-5);
  EXPECT_EQ(v.value, 0);
  EXPECT_EQ(w.value_name(v.value), "ir[0]");
  EXPECT_EQ(v.reading, 2.0f);
  EXPECT_FALSE(w.alarms(v));
  const Watch::Verdict far = w.judge(s, 3);  // fork off by 0.2 / 0.01 = 20
  EXPECT_NEAR(far.discrepancy, 20.0f, 1e-3);
  EXPECT_EQ(w.value_name(far.value), "fork[0]");
  EXPECT_TRUE(w.alarms(far));
  EXPECT_FALSE(small_watch(std::numeric_limits<double>::infinity()).alarms(far));
  // the clearance: the value furthest off (fork, reading 0.1) is near only below it
  EXPECT_EQ(far.reading, 0.1f);
  EXPECT_TRUE(w.near(far));  // no clearance: near wherever
  EXPECT_TRUE(small_watch(10, 1, 0.15).near(far));
  EXPECT_FALSE(small_watch(10, 1, 0.1).near(far));
  EXPECT_FALSE(small_watch(10, 1, -std::numeric_limits<double>::infinity()).near(far));
}

TEST(Watch, RefusesWhatItCannotJudge) {
  const Watch w = small_watch();
  const float ir[3] = {1, 2, 3}, two[2] = {1, 2}, fork[1] = {0}, bad[1] = {NAN};
  Sample missing;
  missing.add("ir", ValueType::kF32, {3}, ir);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.judge(missing, 0); }, "no channel 'fork' to watch"));
  Sample small;
  small.add("ir", ValueType::kF32, {2}, two);
  small.add("fork", ValueType::kF32, {1}, fork);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.judge(small, 0); }, "expected 3 values"));
  Sample nan;
  nan.add("ir", ValueType::kF32, {3}, ir);
  nan.add("fork", ValueType::kF32, {1}, bad);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.judge(nan, 0); }, "expected finite values"));
  Sample fine;
  fine.add("ir", ValueType::kF32, {3}, ir);
  fine.add("fork", ValueType::kF32, {1}, fork);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.judge(fine, 4); }, "expected a stored sample in [0, 4)"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { w.judge(fine, -1); }, "got -1"));
  // and what it is built from
  const Eigen::MatrixXf v = Eigen::MatrixXf::Zero(4, 2);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Watch({}, v, Eigen::Vector4f::Ones(), 1); }, "at least one channel"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 2}, {"ir", 2}}, v, Eigen::Vector4f::Ones(), 1); }, "named twice"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 3}}, v, Eigen::Vector3f::Ones(), 1); }, "expected 3 values per stored sample"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 4}}, v, Eigen::Vector4f(1, 0, 1, 1), 1); }, "positive finite references"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 4}}, v, Eigen::Vector4f::Ones(), 0); }, "threshold > 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 4}}, v, Eigen::Vector4f::Ones(), 1, 0); }, "expected steps in [1, 1000], got 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 4}}, v, Eigen::Vector4f::Ones(), 1, 1, NAN); }, "expected a clearance"));
  Eigen::MatrixXf infinite = v;
  infinite(1, 1) = INFINITY;
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Watch({{"ir", 4}}, infinite, Eigen::Vector4f::Ones(), 1); }, "must be finite"));
}

std::shared_ptr<Recognizer> recognizer_of(int64_t count) {
  Eigen::VectorXf mean = Eigen::VectorXf::Zero(2);
  Eigen::MatrixXf components = Eigen::MatrixXf::Identity(2, 2);
  auto e = std::make_shared<const Eigenspace>(mean, components, Eigen::Vector2d(2, 1), count, 5,
                                              Preprocess::vector(2, "state"));
  Eigen::MatrixXf w = Eigen::MatrixXf::Random(2, count), outputs = Eigen::MatrixXf::Zero(1, count);
  return std::make_shared<Recognizer>(e, w, outputs);
}

TEST(Watch, TravelsInTheModelFileAndADamagedOneIsRefused) {
  TempDir dir;
  Model model(recognizer_of(4), "{}");
  EXPECT_EQ(model.watch(), nullptr);
  model.set_watch(std::make_shared<const Watch>(small_watch(7.5, 3, 1.25)));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] {
        Model other(recognizer_of(5), "{}");
        other.set_watch(std::make_shared<const Watch>(small_watch()));
      },
      "the watch holds 4 stored samples, the memory index 5"));
  const std::string path = (dir.path() / "w.mlr").string();
  model.save(path);
  const Model back = Model::load(path);
  ASSERT_NE(back.watch(), nullptr);
  EXPECT_EQ(back.watch()->channels(), model.watch()->channels());
  EXPECT_EQ(back.watch()->values(), model.watch()->values());
  EXPECT_EQ(back.watch()->reference(), model.watch()->reference());
  EXPECT_EQ(back.watch()->threshold(), 7.5);
  EXPECT_EQ(back.watch()->steps(), 3);
  EXPECT_EQ(back.watch()->clearance(), 1.25);
  model.set_watch(nullptr);
  EXPECT_EQ(Model::deserialize(model.serialize(), "m").watch(), nullptr);
  const Watch infinite = small_watch(std::numeric_limits<double>::infinity());
  EXPECT_TRUE(std::isinf(Watch::deserialize(infinite.serialize(), "w").threshold()));
  EXPECT_TRUE(std::isinf(Watch::deserialize(infinite.serialize(), "w").clearance()));
  const Watch never = small_watch(10, 1, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(Watch::deserialize(never.serialize(), "w").clearance(), -std::numeric_limits<double>::infinity());
  // a watch archive with its values cut short or its metadata broken: FormatError
  std::string bytes = small_watch().serialize();
  EXPECT_THROW(Watch::deserialize(bytes.substr(0, bytes.size() - 20), "cut"), FormatError);
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x5A;
  EXPECT_THROW(Watch::deserialize(flipped, "flipped"), FormatError);
  EXPECT_THROW(Watch::deserialize("MLRWATCH", "short"), FormatError);
}

}  // namespace
}  // namespace mlr
