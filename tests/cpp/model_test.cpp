// Tests the one-file model (Model: card, eigenspace and memory index), the layout of
// three files it replaces, and Sample's rule for which channel a transform reads.
#include "mlr/model.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "mlr/error.h"
#include "mlr/sample.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::Rng;
using testing::TempDir;
using testing::throws_with;

std::shared_ptr<Recognizer> small_recognizer(uint64_t seed) {
  Rng rng(seed);
  const int64_t d = 12, n = 3, count = 40;
  Eigen::VectorXf mean(d);
  for (int64_t p = 0; p < d; ++p) mean[p] = static_cast<float>(rng.uniform(0, 1));
  const Eigen::MatrixXf components = testing::random_orthonormal(d, n, rng).cast<float>();
  auto e = std::make_shared<const Eigenspace>(mean, components, Eigen::Vector3d(9, 4, 1), count, 200,
                                              Preprocess::vector(d, "state"));
  Eigen::MatrixXf w(n, count), outputs(2, count);
  for (int64_t j = 0; j < count; ++j) {
    for (int64_t k = 0; k < n; ++k) w(k, j) = static_cast<float>(rng.uniform(-3, 3));
    outputs(0, j) = static_cast<float>(j);
    outputs(1, j) = static_cast<float>(-j);
  }
  std::vector<Provenance> provenance;
  for (int64_t j = 0; j < count; ++j) provenance.push_back({"rec-" + std::to_string(j / 10), j % 10, 0.1 * j});
  return std::make_shared<Recognizer>(e, w, outputs, provenance);
}

TEST(Model, SavesAndLoadsOneFile) {
  TempDir dir;
  const Model model(small_recognizer(1), R"({"task": "route", "env": "x", "inputs": [1, 2]})");
  EXPECT_EQ(model.card(), R"({"env":"x","inputs":[1,2],"task":"route"})");  // compact, keys sorted
  EXPECT_EQ(model.card_string("task"), "route");
  EXPECT_EQ(model.card_string("inputs"), "");
  const std::string path = (dir.path() / "m.mlr").string();
  model.save(path);
  EXPECT_EQ(Model::file_kind(path), "model");
  const Model back = Model::load(path);
  EXPECT_EQ(back.card(), model.card());
  EXPECT_EQ(back.eigenspace().serialize(), model.eigenspace().serialize());
  EXPECT_EQ(back.recognizer().serialize(), model.recognizer().serialize());
  const float query[3] = {0.5f, -1, 2};
  const Recognition a = model.recognizer().recognize_projected(query, 3), b = back.recognizer().recognize_projected(query, 3);
  EXPECT_EQ(a.consensus, b.consensus);
  EXPECT_EQ(b.provenance.recording, model.recognizer().provenance()[a.consensus].recording);
}

TEST(Model, LoadsTheThreeFileLayout) {
  TempDir dir;
  const auto r = small_recognizer(2);
  const std::string path = (dir.path() / "model.mlr").string();
  r->eigenspace().save(path);
  EXPECT_EQ(Model::file_kind(path), "eigenspace");
  EXPECT_TRUE(throws_with<FormatError>([&] { Model::load(path); }, "model.idx"));  // the index is missing
  r->save((dir.path() / "model.idx").string());
  const Model without_card = Model::load(path);
  EXPECT_EQ(without_card.card(), "{}");
  EXPECT_EQ(without_card.recognizer().size(), r->size());
  std::ofstream((dir.path() / "model.json").string()) << R"({"task": "pallet"})";
  EXPECT_EQ(Model::load(path).card_string("task"), "pallet");
  std::ofstream((dir.path() / "model.json").string()) << "[1, 2";
  EXPECT_TRUE(throws_with<FormatError>([&] { Model::load(path); }, "model.json"));
}

// forklift models of the three-file layout read the camera as "image": it is "camera" now
TEST(Model, OldForkliftModelsReadTheCameraByItsName) {
  TempDir dir;
  const auto r = small_recognizer(5);
  const Eigenspace& e = r->eigenspace();
  const Eigenspace old(e.mean(), e.components(), e.singular_values(), e.n_samples(), e.total_variance(),
                       Preprocess::fused({Preprocess::image_part("image", 2, 2, 3, false)}));
  const std::string path = dir.file("model.mlr");
  old.save(path);
  r->save(dir.file("model.idx"));  // an index is bound to the arrays, not to the transform's names
  std::ofstream(dir.file("model.json")) << R"({"env": "mlr/Forklift-v0"})";
  EXPECT_EQ(Model::load(path).eigenspace().preprocess().parts()[0].channel, "camera");
  std::ofstream(dir.file("model.json")) << R"({"env": "Other-v0"})";
  EXPECT_EQ(Model::load(path).eigenspace().preprocess().parts()[0].channel, "image");
}

TEST(Model, BadCardsAndFiles) {
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Model(small_recognizer(3), "[1]"); }, "a JSON object"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Model(small_recognizer(3), "{"); }, "not valid JSON"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Model(nullptr); }, "expected a recognizer"));
  TempDir dir;
  const std::string path = (dir.path() / "m.mlr").string();
  const Model model(small_recognizer(4));
  model.save(path);
  const std::string bytes = model.serialize();
  // every truncation is a FormatError, never a crash
  for (size_t cut = 0; cut < bytes.size(); cut += 97) {
    std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(cut));
    EXPECT_THROW(Model::load(path), FormatError) << cut;
  }
  // an index file is not a model
  small_recognizer(4)->save(path);
  EXPECT_EQ(Model::file_kind(path), "memory index");
  EXPECT_TRUE(throws_with<FormatError>([&] { Model::load(path); }, "expected a model"));
}

TEST(Sample, OneRuleForWhichChannelAPartReads) {
  const uint8_t pixels[2 * 3 * 3] = {};
  const float ir[4] = {1, 2, 3, 4};
  const double pose[3] = {0.5, 1.5, -1};
  Sample s;
  s.add_image("camera", 2, 3, 3, pixels);
  s.add("ir", ValueType::kF32, {4}, ir);
  EXPECT_EQ(s.channel_for("", true).name, "camera");  // the only image
  EXPECT_EQ(s.channel_for("", false).name, "ir");     // the only numeric channel
  EXPECT_EQ(s.channel_for("ir", false).name, "ir");
  s.add("pose", ValueType::kF64, {3}, pose);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { s.channel_for("", false); }, "several numeric channels"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { s.channel_for("fork", false); },
                                                 "expected channel 'fork', the sample has camera, ir, pose"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { s.add("ir", ValueType::kF32, {4}, ir); }, "given twice"));
  // a fused transform reads each channel by name, standardised column by column
  const Preprocess fused = Preprocess::fused({Preprocess::vector_part("pose", 3, {1, 2, 4}, 0.5, {0.5, 0, 1}),
                                              Preprocess::vector_part("ir", 4, {0.5})});
  float out[7];
  EXPECT_FALSE(fused.outputs_uint8(s));
  fused.apply(s, out);
  const float expected[7] = {0, 1.5, -4, 0.5, 1, 1.5, 2};
  for (int k = 0; k < 7; ++k) EXPECT_FLOAT_EQ(out[k], expected[k]) << k;
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Preprocess::vector_part("ir", 4, {1, 2}); }, "expected one scale or 4, got 2"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Preprocess::fused({Preprocess::vector_part("ir", 3)}).apply(s, out); },
                                                 "channel 'ir': expected 3 values, got 4 float32 values"));
}

}  // namespace
}  // namespace mlr
