// Tests LiveModel: queries from several threads while another swaps models in, each
// answer from one whole model (preprocessing, eigenspace, memory index, watch); the
// swap's refusals; a model in use outliving its swap. scripts/sanitize.sh runs it
// under ThreadSanitizer too (SANITIZE=thread).
#include "mlr/live_model.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "mlr/sample.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::Rng;
using testing::throws_with;

constexpr int64_t kD = 12, kN = 3, kCount = 40;

// a model reading "state" (kD floats) and watching "ir" (2 floats); its outputs name
// the model (`id`) and the stored sample, its eigenspace and memory are its own
std::shared_ptr<const Model> make_model(int id, int64_t d = kD) {
  Rng rng(100 + id);
  Eigen::VectorXf mean(d);
  for (int64_t p = 0; p < d; ++p) mean[p] = static_cast<float>(rng.uniform(-1, 1));
  const Eigen::MatrixXf components = testing::random_orthonormal(d, kN, rng).cast<float>();
  auto e = std::make_shared<const Eigenspace>(mean, components, Eigen::Vector3d(9, 4, 1), kCount, 200,
                                              Preprocess::vector(d, "state"));
  Eigen::MatrixXf w(kN, kCount), outputs(2, kCount), watched(2, kCount);
  for (int64_t j = 0; j < kCount; ++j) {
    for (int64_t k = 0; k < kN; ++k) w(k, j) = static_cast<float>(rng.uniform(-3, 3));
    outputs(0, j) = static_cast<float>(id);
    outputs(1, j) = static_cast<float>(j);
    watched(0, j) = static_cast<float>(rng.uniform(0, 5));
    watched(1, j) = static_cast<float>(id);
  }
  RecognizerOptions options;
  options.novelty_threshold = std::numeric_limits<double>::infinity();
  auto r = std::make_shared<Recognizer>(e, w, outputs, std::vector<Provenance>{}, Eigen::VectorXf{}, options);
  auto model = std::make_shared<Model>(r, "{\"id\": " + std::to_string(id) + "}");
  model->set_watch(std::make_shared<const Watch>(std::vector<Watch::Channel>{{"ir", 2}}, watched,
                                                 Eigen::Vector2f(1, 1), 2.0));
  return model;
}

struct Query {
  std::vector<float> state, ir;
  Sample sample() const {
    Sample s;
    s.add("state", ValueType::kF32, {kD}, state.data());
    s.add("ir", ValueType::kF32, {2}, ir.data());
    return s;
  }
};

Query random_query(Rng& rng) {
  Query q{std::vector<float>(kD), std::vector<float>(2)};
  for (float& v : q.state) v = static_cast<float>(rng.uniform(-3, 3));
  for (float& v : q.ir) v = static_cast<float>(rng.uniform(0, 5));
  return q;
}

TEST(LiveModel, EveryAnswerComesFromOneWholeModelWhileAnotherThreadSwaps) {
  constexpr int kModels = 5, kReaders = 4, kQueries = 400;
  std::vector<std::shared_ptr<const Model>> models;
  for (int id = 0; id < kModels; ++id) models.push_back(make_model(id));
  LiveModel live(models[0]);
  std::atomic<bool> done{false};
  std::atomic<int64_t> swaps{0};
  std::thread swapper([&] {
    while (!done.load()) {
      const uint64_t g = live.generation() + 1;
      EXPECT_EQ(live.swap(models[g % kModels]), g);  // the only swapper: generations count up by one
      swaps.fetch_add(1);
      std::this_thread::yield();
    }
  });
  std::vector<std::thread> readers;
  std::atomic<int64_t> wrong{0}, seen_generations{0};
  for (int t = 0; t < kReaders; ++t) {
    readers.emplace_back([&, t] {
      Rng rng(7 + t);
      uint64_t last = 0;
      for (int i = 0; i < kQueries; ++i) {
        const Query q = random_query(rng);
        const Sample s = q.sample();
        const LiveModel::Answer a = live.recognize(s);
        if (a.generation < last || a.model != models[a.generation % kModels]) wrong.fetch_add(1);  // a later query never sees an older model
        if (a.generation != last) seen_generations.fetch_add(1);
        last = a.generation;
        // the oracle: the same query answered by the model of that generation alone
        const Model& m = *models[a.generation % kModels];
        const Recognition expected = m.recognizer().recognize(q.state.data(), kD);
        const Watch::Verdict verdict = m.watch()->judge(s, expected.consensus);
        const bool same = a.recognition.consensus == expected.consensus && a.recognition.output == expected.output &&
                          a.recognition.output[0] == static_cast<float>(a.generation % kModels) &&
                          a.verdict.has_value() && a.verdict->discrepancy == verdict.discrepancy &&
                          a.verdict->value == verdict.value;
        if (!same) wrong.fetch_add(1);
      }
    });
  }
  for (auto& r : readers) r.join();
  done.store(true);
  swapper.join();
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_GT(swaps.load(), 0);
  EXPECT_EQ(live.generation(), static_cast<uint64_t>(swaps.load()));
  EXPECT_GT(seen_generations.load(), 0);  // the readers did see swaps happen
}

TEST(LiveModel, ASnapshotOutlivesItsSwap) {
  LiveModel live(make_model(0));
  LiveModel::Snapshot held = live.snapshot();
  std::weak_ptr<const Model> weak = held.model;
  live.swap(make_model(1));
  ASSERT_FALSE(weak.expired());  // a query under way keeps the model it took
  Rng rng(3);
  const Query q = random_query(rng);
  EXPECT_EQ(held.model->recognizer().recognize(q.state.data(), kD).output[0], 0.f);
  EXPECT_EQ(live.recognize(q.state.data(), kD).recognition.output[0], 1.f);
  held = {};
  EXPECT_TRUE(weak.expired());  // and lets it go when done
}

TEST(LiveModel, RefusesANullModelOrOneReadingOtherInputs) {
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { LiveModel live(nullptr); }, "expected a model"));
  LiveModel live(make_model(0));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { live.swap(nullptr); }, "expected a model"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { live.swap(make_model(1, kD + 1)); },
                                                 "the new model reads state 13, the current one state 12"));
  EXPECT_EQ(live.generation(), 0u);  // the current model stays
  EXPECT_EQ(live.snapshot().model->card(), R"({"id":0})");
  EXPECT_EQ(LiveModel::reads(*make_model(0)), "state 12");
}

TEST(LiveModel, AnObservationThatDoesNotFitIsRefusedAsByThePreprocessing) {
  LiveModel live(make_model(0));
  Sample s;
  const std::vector<float> short_state(kD - 1, 0.f);
  s.add("state", ValueType::kF32, {kD - 1}, short_state.data());
  EXPECT_THROW(live.recognize(s), std::invalid_argument);
  const std::vector<float> x(kD - 1, 0.f);
  EXPECT_THROW(live.recognize(x.data(), kD - 1), std::invalid_argument);
}

}  // namespace
}  // namespace mlr
