// Tests the Recognizer (recognizer.cpp, recognizer_file.cpp) against a brute-force double
// oracle: search, consensus rules, novelty, k-NN predict, errors, threads and the index file.
#include "mlr/recognizer.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <tuple>
#include <vector>

#include "archive.h"
#include "mlr/eigenspace.h"
#include "mlr/error.h"
#include "mlr/parallel.h"
#include "mlr/preprocess.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::Outcome;
using testing::outcome_of;
using testing::Rng;
using testing::throws_with;

constexpr Metric kAll[] = {Metric::kMsd, Metric::kSmsd, Metric::kMncs, Metric::kSmcs};
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kInfinity = std::numeric_limits<double>::infinity();

using testing::DefaultThreads;

// an eigenspace of d features (vector inputs) with singular values sigma
std::shared_ptr<const Eigenspace> make_eigenspace(int64_t d, const Eigen::VectorXd& sigma, uint64_t seed) {
  Rng rng(seed);
  Eigen::VectorXf mean(d);
  for (int64_t p = 0; p < d; ++p) mean[p] = static_cast<float>(rng.uniform(0, 255));
  const Eigen::MatrixXf components = testing::random_orthonormal(d, sigma.size(), rng).cast<float>();
  return std::make_shared<const Eigenspace>(mean, components, sigma, 100, 2 * sigma.squaredNorm() + 1,
                                            Preprocess::vector(d));
}

// n x count coordinates, N(0, 1) * scale
Eigen::MatrixXf random_coordinates(int64_t n, int64_t count, double scale, uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXf w(n, count);
  for (int64_t i = 0; i < w.size(); ++i) w.data()[i] = static_cast<float>(rng.normal() * scale);
  return w;
}

// outputs that name their sample: column i is (i, -i)
Eigen::MatrixXf numbered_outputs(int64_t count) {
  Eigen::MatrixXf out(2, count);
  for (int64_t i = 0; i < count; ++i) out.col(i) << static_cast<float>(i), -static_cast<float>(i);
  return out;
}

// The oracle: a stored sample's score as the paper defines it, in double, one sample
// at a time and in the definition's order of operations, so that equal samples tie
double oracle_score(Metric metric, const float* q, const float* w, const Eigen::VectorXd& lambda) {
  double distance2 = 0, scaled2 = 0, dot = 0, scaled_dot = 0, q2 = 0, w2 = 0;
  for (int64_t j = 0; j < lambda.size(); ++j) {
    const double qj = q[j], wj = w[j];
    // Lambda = 0 carries no weight in the scaled metrics
    const double weight = lambda[j] > 0 ? 1.0 / (lambda[j] * lambda[j]) : 0.0;
    distance2 += (qj - wj) * (qj - wj);
    scaled2 += (qj - wj) * (qj - wj) * weight;
    dot += qj * wj;
    scaled_dot += qj * weight * wj;
    q2 += qj * qj;
    w2 += wj * wj;
  }
  switch (metric) {
    case Metric::kMsd:
      return std::sqrt(distance2);
    case Metric::kSmsd:
      return std::sqrt(scaled2);
    case Metric::kMncs:
      return (q2 > 0 && w2 > 0) ? dot / (std::sqrt(w2) * std::sqrt(q2)) : 0.0;
    case Metric::kSmcs:
      return scaled_dot;
  }
  return 0;
}

struct Ranked {
  std::vector<int64_t> indices;
  std::vector<double> scores;
};

// the k best of the stored samples (columns of w), best first, ties to the lowest index
Ranked oracle_search(const Eigen::MatrixXf& w, const float* q, const Eigen::VectorXd& lambda, Metric metric,
                     int k) {
  std::vector<std::pair<double, int64_t>> all;
  for (int64_t i = 0; i < w.cols(); ++i)
    all.emplace_back(oracle_score(metric, q, w.col(i).data(), lambda), i);
  const bool maximise = metric_maximises(metric);
  std::partial_sort(all.begin(), all.begin() + k, all.end(), [maximise](const auto& a, const auto& b) {
    if (a.first != b.first) return maximise ? a.first > b.first : a.first < b.first;
    return a.second < b.second;
  });
  Ranked best;
  for (int i = 0; i < k; ++i) {
    best.indices.push_back(all[i].second);
    best.scores.push_back(all[i].first);
  }
  return best;
}

// search_projected of every query (columns of queries) equals the oracle under every
// metric: the same indices, scores to float rounding
void expect_search_matches_oracle(const Recognizer& r, const Eigen::MatrixXf& queries, int k) {
  const Eigen::VectorXd& lambda = r.eigenspace().singular_values();
  const int64_t m = queries.cols();
  for (Metric metric : kAll) {
    std::vector<int64_t> indices(m * k, -7);
    std::vector<float> scores(m * k);
    r.search_projected(queries.data(), m, k, metric, indices.data(), scores.data());
    for (int64_t q = 0; q < m; ++q) {
      const Ranked want = oracle_search(r.projections(), queries.col(q).data(), lambda, metric, k);
      for (int i = 0; i < k; ++i) {
        ASSERT_EQ(indices[q * k + i], want.indices[i])
            << metric_name(metric) << ", k " << k << ", query " << q << ", rank " << i;
        EXPECT_NEAR(scores[q * k + i], want.scores[i], 1e-5 * std::max(1.0, std::abs(want.scores[i])))
            << metric_name(metric) << ", query " << q << ", rank " << i;
      }
    }
  }
}

// the options of a recognizer whose scan stores half-precision coordinates
RecognizerOptions half_scan() {
  RecognizerOptions o;
  o.scan_precision = ScanPrecision::kFloat16;
  return o;
}

// the two stores the scan keeps: float and half coordinates (the answers are the same)
const RecognizerOptions kStores[] = {RecognizerOptions{}, half_scan()};

// samples w under both stores and every kernel level: search_projected of the queries
// equals the oracle for each k, and recognize_projected of the first query takes the
// oracle's best under each metric
void expect_ties_resolved_as_the_oracle(const std::shared_ptr<const Eigenspace>& e, const Eigen::MatrixXf& w,
                                        const Eigen::MatrixXf& queries, std::initializer_list<int> ks,
                                        const std::string& what) {
  const int n = static_cast<int>(w.rows());
  for (const RecognizerOptions& o : kStores) {
    const Recognizer r(e, w, numbered_outputs(w.cols()), {}, {}, o);
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", " + scan_precision_name(r.scan_storage()) + ", " + what);
      testing::ScopedIsa cap(isa);
      for (int k : ks) expect_search_matches_oracle(r, queries, k);
      const Recognition answer = r.recognize_projected(queries.col(0).data(), n);
      for (Metric metric : kAll) {
        EXPECT_EQ(answer.best[static_cast<int>(metric)].index,
                  oracle_search(w, queries.col(0).data(), e->singular_values(), metric, 1).indices[0])
            << metric_name(metric);
      }
    }
  }
}

// random coordinates, k = 1 and 5, on every kernel level; one singular value is 0
TEST(RecognizerSearch, MatchesOracleOnRandomData) {
  const Eigen::VectorXd sigma = (Eigen::VectorXd(8) << 400, 200, 100, 50, 25, 12, 6, 0).finished();
  const auto e = make_eigenspace(20, sigma, 1);
  const Eigen::MatrixXf w = random_coordinates(8, 700, 50, 2);
  const Recognizer r(e, w, numbered_outputs(700));
  const Eigen::MatrixXf queries = random_coordinates(8, 25, 50, 3);
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(testing::isa_label(isa));
    testing::ScopedIsa cap(isa);
    for (int k : {1, 5}) expect_search_matches_oracle(r, queries, k);
  }
  // k above the scan's limit scores every sample exactly
  expect_search_matches_oracle(r, queries.leftCols(3), 300);
}

// duplicated samples, zero vectors and a zero query: equal scores go to the lowest index
TEST(RecognizerSearch, DuplicatesZeroVectorsAndTies) {
  const Eigen::VectorXd sigma = testing::decaying(8, 100, 0.7);
  const auto e = make_eigenspace(20, sigma, 4);
  // small integers: 40 rows, all of them again, 7 a third time, 5 zeros, row 3 nine times
  Eigen::MatrixXf base = random_coordinates(8, 40, 3, 5).array().round();
  Eigen::MatrixXf w(8, 40 + 40 + 7 + 5 + 9);
  w << base, base, base.leftCols(7), Eigen::MatrixXf::Zero(8, 5), base.col(3).replicate(1, 9);
  for (const RecognizerOptions& o : kStores) {
    const Recognizer r(e, w, numbered_outputs(w.cols()), {}, {}, o);
    // stored rows, the zero vector, rounded and unrounded random points
    Eigen::MatrixXf queries(8, 10);
    queries << base.col(0), base.col(3), base.col(39), Eigen::VectorXf::Zero(8),
        random_coordinates(8, 3, 3, 6).array().round(), random_coordinates(8, 3, 3, 7);
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", " + scan_precision_name(r.scan_storage()));
      testing::ScopedIsa cap(isa);
      for (int k : {1, 5}) expect_search_matches_oracle(r, queries, k);
    }
    // the copies of row 3 come back in index order
    std::vector<int64_t> indices(5);
    std::vector<float> scores(5);
    r.search_projected(base.col(3).data(), 1, 5, Metric::kMsd, indices.data(), scores.data());
    EXPECT_EQ(indices, (std::vector<int64_t>{3, 43, 83, 92, 93}));
    EXPECT_EQ(scores, std::vector<float>(5, 0.0f));
    // a zero query has cosine 0 with everything: the first five samples
    const Eigen::VectorXf zero = Eigen::VectorXf::Zero(8);
    r.search_projected(zero.data(), 1, 5, Metric::kMncs, indices.data(), scores.data());
    EXPECT_EQ(indices, (std::vector<int64_t>{0, 1, 2, 3, 4}));
  }
}

// a memory of identical samples answers the lowest indices under every metric
TEST(RecognizerSearch, IdenticalSamplesGiveTheLowestIndices) {
  const auto e = make_eigenspace(10, testing::decaying(4, 10, 0.5), 8);
  const Eigen::MatrixXf w = random_coordinates(4, 1, 2, 9).replicate(1, 300);
  for (const RecognizerOptions& o : kStores) {
    const Recognizer r(e, w, numbered_outputs(300), {}, {}, o);
    const Eigen::MatrixXf queries = random_coordinates(4, 4, 2, 10);
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", " + scan_precision_name(r.scan_storage()));
      testing::ScopedIsa cap(isa);
      for (Metric metric : kAll) {
        std::vector<int64_t> indices(4 * 5);
        std::vector<float> scores(4 * 5);
        r.search_projected(queries.data(), 4, 5, metric, indices.data(), scores.data());
        for (int q = 0; q < 4; ++q) {
          for (int i = 0; i < 5; ++i)
            EXPECT_EQ(indices[q * 5 + i], i) << metric_name(metric) << ", query " << q;
        }
      }
    }
  }
}

// one stored sample is everybody's best, with its exact score
TEST(RecognizerSearch, SingleSample) {
  const auto e = make_eigenspace(6, testing::decaying(3, 10, 0.5), 11);
  const Eigen::MatrixXf w = random_coordinates(3, 1, 4, 12);
  const Recognizer r(e, w, numbered_outputs(1));
  const Eigen::MatrixXf queries = random_coordinates(3, 3, 4, 13);
  for (Isa isa : supported_isas()) {
    testing::ScopedIsa cap(isa);
    expect_search_matches_oracle(r, queries, 1);
  }
  const Recognition answer = r.recognize_projected(queries.data(), 3);
  EXPECT_EQ(answer.consensus, 0);
  EXPECT_EQ(answer.agreement, 4);
}

// more than 4096 blocks of 16 samples: recognize() scans on several threads and
// merges their lists; it and search_projected still equal the oracle, ties included
TEST(RecognizerSearch, LargeMemoryTakesTheParallelPath) {
  DefaultThreads restore;
  set_num_threads(4);
  const int64_t count = 70000, n = 6;
  ASSERT_GT(count, 4096 * 16);
  const auto e = make_eigenspace(12, testing::decaying(n, 50, 0.6), 14);
  Eigen::MatrixXf w = random_coordinates(n, count, 10, 15);
  // three copies of one point, in different threads' chunks
  const Eigen::VectorXf target = random_coordinates(n, 1, 10, 16);
  for (int64_t i : {1000, 30000, 69999}) w.col(i) = target;
  for (const RecognizerOptions& o : kStores) {
    const Recognizer r(e, w, numbered_outputs(count), {}, {}, o);
    Eigen::MatrixXf queries(n, 6);
    queries << target, w.col(12345), w.col(69998), random_coordinates(n, 3, 10, 17);
    // the oracle's best five of each query under each metric
    std::vector<std::array<Ranked, 4>> want(queries.cols());
    for (int64_t q = 0; q < queries.cols(); ++q) {
      for (Metric metric : kAll) {
        want[q][static_cast<int>(metric)] =
            oracle_search(w, queries.col(q).data(), e->singular_values(), metric, 5);
      }
    }
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", " + scan_precision_name(r.scan_storage()));
      testing::ScopedIsa cap(isa);
      expect_search_matches_oracle(r, queries, 5);  // the queries as one batch
      for (int64_t q = 0; q < queries.cols(); ++q) {
        const Recognition answer = r.recognize_projected(queries.col(q).data(), n);
        for (Metric metric : kAll) {
          const Ranked& best = want[q][static_cast<int>(metric)];
          EXPECT_EQ(answer.best[static_cast<int>(metric)].index, best.indices[0])
              << metric_name(metric) << ", query " << q;
          // search_projected scans on its caller's thread: the same answer
          std::vector<int64_t> indices(5);
          std::vector<float> scores(5);
          r.search_projected(queries.col(q).data(), 1, 5, metric, indices.data(), scores.data());
          EXPECT_EQ(indices, best.indices) << metric_name(metric) << ", query " << q;
        }
      }
    }
    // the copies tie at distance 0: the lowest index wins
    const Recognition answer = r.recognize_projected(target.data(), n);
    EXPECT_EQ(answer.best[0].index, 1000);
    EXPECT_EQ(answer.best[1].index, 1000);
    EXPECT_EQ(answer.best[2].index, 1000);
  }
}

// A sample whose scan key is not finite in float (|omega / Lambda|^2 above FLT_MAX
// for a tiny Lambda, or |omega|^2 for a huge omega) must still be found: the exact
// re-rank in double knows it is the best
TEST(RecognizerSearch, SampleWhoseScanKeyOverflowsFloatIsStillFound) {
  // a Lambda of 1e-19 (the eigenspace accepts it): 25 / Lambda^2 overflows float
  const auto tiny = make_eigenspace(4, (Eigen::VectorXd(2) << 1, 1e-19).finished(), 18);
  Eigen::MatrixXf w(2, 3);
  w << 0, 0, 0, 5, 0.1f, -0.1f;
  const Recognizer r(tiny, w, numbered_outputs(3));
  const float query[2] = {0, 5};
  int64_t index = -1;
  float score = 0;
  r.search_projected(query, 1, 1, Metric::kSmsd, &index, &score);
  EXPECT_EQ(index, oracle_search(w, query, tiny->singular_values(), Metric::kSmsd, 1).indices[0]);
  EXPECT_EQ(index, 0) << "sample 0 is the query itself";
  // a coordinate of 2e19: |omega|^2 overflows float, while the distance is 0 in double
  const auto plain = make_eigenspace(3, (Eigen::VectorXd(1) << 1).finished(), 19);
  const Eigen::MatrixXf big = (Eigen::MatrixXf(1, 2) << 2e19f, 0).finished();
  const Recognizer huge(plain, big, numbered_outputs(2));
  const float far = 2e19f;
  huge.search_projected(&far, 1, 1, Metric::kMsd, &index, &score);
  EXPECT_EQ(index, 0) << "sample 0 is the query itself";
}

// the half-precision scan gives the oracle's answers: random data, k = 1 and 5, every
// batch size from 1 to 19 queries (batches of 8 and what is left), on every level
TEST(RecognizerHalfScan, MatchesOracleOnRandomDataInEveryBatchSize) {
  const Eigen::VectorXd sigma = (Eigen::VectorXd(8) << 400, 200, 100, 50, 25, 12, 6, 0).finished();
  const auto e = make_eigenspace(20, sigma, 1);
  const Eigen::MatrixXf w = random_coordinates(8, 700, 50, 2);
  const Recognizer r(e, w, numbered_outputs(700), {}, {}, half_scan());
  EXPECT_EQ(r.scan_storage(), ScanPrecision::kFloat16);
  const Eigen::MatrixXf queries = random_coordinates(8, 19, 50, 3);
  for (Isa isa : supported_isas()) {
    SCOPED_TRACE(testing::isa_label(isa));
    testing::ScopedIsa cap(isa);
    for (int k : {1, 5}) expect_search_matches_oracle(r, queries, k);
    for (int64_t m = 1; m <= 9; ++m) expect_search_matches_oracle(r, queries.leftCols(m), 3);
  }
  expect_search_matches_oracle(r, queries.leftCols(3), 300);
  // and the float store agrees, batch by batch
  const Recognizer f(e, w, numbered_outputs(700));
  EXPECT_EQ(f.scan_storage(), ScanPrecision::kFloat32);
  expect_search_matches_oracle(f, queries, 5);
}

// coordinates far outside the half range (1e15, 1e-15) and dimensions whose values
// span many orders of magnitude (the small ones fall below the half's normal range
// after the dimension's scale): the scaled store and its rounding bound still give
// the oracle's answers
TEST(RecognizerHalfScan, ValuesOutsideTheHalfRange) {
  const int n = 4;
  const auto e = make_eigenspace(10, (Eigen::VectorXd(n) << 50, 10, 2, 0.5).finished(), 60);
  Eigen::MatrixXf w = random_coordinates(n, 500, 1, 61);
  Rng rng(62);
  for (int64_t i = 0; i < w.cols(); ++i) {
    w(0, i) *= 1e15f;
    w(1, i) *= 1e-15f;
    w(2, i) *= static_cast<float>(std::pow(10.0, rng.uniform(-9, 6)));  // below 2^-24 of the largest
  }
  Eigen::MatrixXf queries(n, 12);
  queries << w.leftCols(4), random_coordinates(n, 8, 1, 63);
  for (int64_t q = 4; q < 12; ++q) {
    queries(0, q) *= 1e15f;
    queries(1, q) *= 1e-15f;
    queries(2, q) *= static_cast<float>(std::pow(10.0, rng.uniform(-9, 6)));
  }
  for (int dims : {n, 3}) {  // without the huge dimension too (a wide range within the third)
    const Eigen::MatrixXf stored = w.bottomRows(dims), asked = queries.bottomRows(dims);
    const auto space = dims == n ? e : make_eigenspace(10, (Eigen::VectorXd(3) << 10, 2, 0.5).finished(), 64);
    const Recognizer r(space, stored, numbered_outputs(stored.cols()), {}, {}, half_scan());
    for (Isa isa : supported_isas()) {
      SCOPED_TRACE(testing::isa_label(isa) + ", " + std::to_string(dims) + " dimensions");
      testing::ScopedIsa cap(isa);
      for (int k : {1, 4}) expect_search_matches_oracle(r, asked, k);
    }
  }
}

// data at 1e-17 (products below float's normal range) and 1e17 (keys near float's
// top, out of the scan's range: every sample is scored), 500 samples, both stores
TEST(RecognizerHalfScan, DataAtTheEdgesOfFloat) {
  const int n = 5;
  const auto e = make_eigenspace(10, testing::decaying(n, 20, 0.7), 72);
  for (double scale : {1e-17, 1e17}) {
    const Eigen::MatrixXf w = random_coordinates(n, 500, scale, 73);
    Eigen::MatrixXf queries(n, 8);
    queries << w.leftCols(3), random_coordinates(n, 5, scale, 74);
    for (RecognizerOptions o : {half_scan(), RecognizerOptions{}}) {
      const Recognizer r(e, w, numbered_outputs(w.cols()), {}, {}, o);
      for (Isa isa : supported_isas()) {
        SCOPED_TRACE(testing::isa_label(isa) + ", " + scan_precision_name(r.scan_storage()) + ", scale " +
                     std::to_string(scale));
        testing::ScopedIsa cap(isa);
        for (int k : {1, 3}) expect_search_matches_oracle(r, queries, k);
      }
    }
  }
}

// near ties finer than a half can tell apart (samples on a sphere around the query,
// radii differing by 1e-6): the first list cannot prove its answer, a second scan
// collects the band of samples that could still win and, past kMaxCandidates of them,
// every sample is scored; the answer is the oracle's
TEST(RecognizerHalfScan, NearTiesWidenTheCandidatesUntilProven) {
  const int n = 6;
  const auto e = make_eigenspace(12, testing::decaying(n, 20, 0.8), 65);
  const Eigen::VectorXf centre = random_coordinates(n, 1, 100, 66);
  const Eigen::MatrixXf directions = random_coordinates(n, 6000, 1, 67);
  // the first 200 a hair apart in radius and the rest clearly further (a wider list
  // proves it), or all 6000 a hair apart (more than the widest list: every sample scored)
  for (int64_t tied : {200, 6000}) {
    Eigen::MatrixXf w(n, 6000);
    for (int64_t i = 0; i < w.cols(); ++i) {
      const double radius = i < tied ? 1.0 + 1e-6 * static_cast<double>((i * 37) % 200) : 3.0;
      w.col(i) = centre + directions.col(i).normalized() * static_cast<float>(radius);
    }
    expect_ties_resolved_as_the_oracle(e, w, centre, {1, 10, 150}, std::to_string(tied) + " tied");
  }
}

// a robot that stood still recorded the same frame thousands of times: exact copies
// tie under every metric, so the first list proves nothing and the band holds them
// all (3000: one more scan) or more than a band may (5000: every sample scored); the
// lowest index wins, as the oracle says
TEST(RecognizerSearch, ThousandsOfCopiesOfOneFrame) {
  const int n = 8;
  const auto e = make_eigenspace(16, testing::decaying(n, 50, 0.8), 71);
  const Eigen::MatrixXf others = random_coordinates(n, 1500, 10, 72);
  const Eigen::VectorXf frame = random_coordinates(n, 1, 10, 73);
  for (int64_t copies : {3000, 5000}) {
    Eigen::MatrixXf w(n, others.cols() + copies);
    w.leftCols(700) = others.leftCols(700);
    for (int64_t i = 0; i < copies; ++i) w.col(700 + i) = frame;
    w.rightCols(800) = others.rightCols(800);
    Eigen::MatrixXf queries(n, 3);
    queries.col(0) = frame;
    queries.col(1) = frame + 0.01f * others.col(0);
    queries.col(2) = others.col(5);
    expect_ties_resolved_as_the_oracle(e, w, queries, {1, 10}, std::to_string(copies) + " copies");
  }
}

// the precision: auto resolves by the float store's size; changing it rebuilds the
// scan with the same answers and a smaller footprint; the index file keeps it
TEST(RecognizerHalfScan, PrecisionIsAnOptionThatTheFileKeeps) {
  const auto e = make_eigenspace(20, testing::decaying(8, 100, 0.7), 68);
  const Eigen::MatrixXf w = random_coordinates(8, 3000, 10, 69);
  Recognizer r(e, w, numbered_outputs(3000));
  EXPECT_EQ(r.options().scan_precision, ScanPrecision::kAuto);
  EXPECT_EQ(r.scan_storage(), ScanPrecision::kFloat32) << "3000 samples of 8: far below 64 MB";
  const int64_t float_bytes = r.memory_bytes();
  const Eigen::MatrixXf queries = random_coordinates(8, 10, 10, 70);
  std::vector<int64_t> before(30), after(30);
  std::vector<float> scores(30);
  r.search_projected(queries.data(), 10, 3, Metric::kMncs, before.data(), scores.data());
  RecognizerOptions o = r.options();
  o.scan_precision = ScanPrecision::kFloat16;
  r.set_options(o);
  EXPECT_EQ(r.scan_storage(), ScanPrecision::kFloat16);
  // the float store held (8 + 3) floats a sample, the half one 8 halves and 3 floats
  EXPECT_EQ(float_bytes - r.memory_bytes(), 3008 * 8 * 2);
  r.search_projected(queries.data(), 10, 3, Metric::kMncs, after.data(), scores.data());
  EXPECT_EQ(before, after);
  const Recognizer back = Recognizer::deserialize(r.serialize(), "memory", e);
  EXPECT_EQ(back.options().scan_precision, ScanPrecision::kFloat16);
  EXPECT_EQ(back.scan_storage(), ScanPrecision::kFloat16);
  for (ScanPrecision p : {ScanPrecision::kAuto, ScanPrecision::kFloat32, ScanPrecision::kFloat16}) {
    EXPECT_EQ(parse_scan_precision(scan_precision_name(p)), p);
  }
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { parse_scan_precision("float64"); },
                                                 "expected auto, float32 or float16"));
  // a large memory chooses halves
  const Recognizer big(e, random_coordinates(8, 1600000, 1, 71), Eigen::MatrixXf::Zero(1, 1600000));
  EXPECT_EQ(big.scan_storage(), ScanPrecision::kFloat16) << "1.6 M samples of 8: 70 MB of floats";
}

// A memory where the four metrics often disagree: 6 samples in 3 dimensions whose
// singular values differ a lot, and 400 queries
struct Disagreeing {
  std::shared_ptr<const Eigenspace> e = make_eigenspace(8, (Eigen::VectorXd(3) << 4, 1, 0.25).finished(), 20);
  Eigen::MatrixXf w = random_coordinates(3, 6, 1, 21);
  Eigen::MatrixXf queries = random_coordinates(3, 400, 1, 22);
  std::vector<Provenance> provenance;

  Disagreeing() {
    for (int64_t i = 0; i < 6; ++i) provenance.push_back({"rec" + std::to_string(i % 2), 10 * i, 0.25 * i});
  }
  Recognizer recognizer(const std::string& rule, std::vector<float> safe = {-1, -2}) const {
    RecognizerOptions o;
    o.rule = ConsensusRule::parse(rule);
    o.safe_output = std::move(safe);
    return Recognizer(e, w, numbered_outputs(6), provenance, {}, o);
  }
  // the oracle's choice of each metric for query q
  std::array<int64_t, 4> best(int64_t q) const {
    std::array<int64_t, 4> out;
    for (Metric m : kAll)
      out[static_cast<int>(m)] =
          oracle_search(w, queries.col(q).data(), e->singular_values(), m, 1).indices[0];
    return out;
  }
};

// what a rule must choose from the four metrics' choices, written out independently
int64_t expected_choice(const std::string& rule, const std::array<int64_t, 4>& best) {
  if (rule == "vote") {
    // most votes; among equals the index that the earliest metric chose
    int64_t choice = -1;
    int most = 0;
    for (int m = 0; m < 4; ++m) {
      const int votes = static_cast<int>(std::count(best.begin(), best.end(), best[m]));
      if (votes > most) {
        most = votes;
        choice = best[m];
      }
    }
    return choice;
  }
  if (rule.rfind("agree", 0) == 0) {
    std::vector<Metric> metrics = {Metric::kMsd, Metric::kMncs};
    if (rule != "agree") metrics = ConsensusRule::parse(rule).metrics;
    for (Metric m : metrics) {
      if (best[static_cast<int>(m)] != best[static_cast<int>(metrics[0])]) return -1;
    }
    return best[static_cast<int>(metrics[0])];
  }
  return best[static_cast<int>(parse_metric(rule))];
}

void expect_answer(const Recognition& got, const Disagreeing& d, const std::array<int64_t, 4>& best,
                   int64_t choice, const std::vector<float>& safe) {
  for (int m = 0; m < 4; ++m) EXPECT_EQ(got.best[m].index, best[m]) << "metric " << m;
  ASSERT_EQ(got.consensus, choice);
  EXPECT_TRUE(std::isnan(got.novelty)) << "no residuals, no novelty";
  if (choice < 0) {
    EXPECT_EQ(got.reason, Reason::kNoAgreement);
    EXPECT_EQ(got.agreement, 0);
    EXPECT_EQ(got.output, safe);
    EXPECT_EQ(got.provenance.recording, "");
    EXPECT_EQ(got.provenance.index, -1);
  } else {
    EXPECT_EQ(got.reason, Reason::kMatch);
    EXPECT_EQ(got.agreement, static_cast<int>(std::count(best.begin(), best.end(), choice)));
    EXPECT_EQ(got.output, (std::vector<float>{static_cast<float>(choice), -static_cast<float>(choice)}));
    EXPECT_EQ(got.provenance.recording, d.provenance[choice].recording);
    EXPECT_EQ(got.provenance.index, d.provenance[choice].index);
    EXPECT_EQ(got.provenance.time_stamp, d.provenance[choice].time_stamp);
  }
}

// vote, agree (msd and mncs, and listed metrics) and single-metric rules choose as
// written, with the recorded command and provenance, or the safe command when none is chosen
TEST(RecognizerRecognize, RulesChooseFromTheFourMetrics) {
  const Disagreeing d;
  const std::vector<std::string> rules = {
      "vote", "agree", "agree:msd,smsd,mncs,smcs", "agree:smcs", "agree:smsd,mncs", "msd", "smsd",
      "mncs", "smcs"};
  // how often the queries produce each pattern of votes, so that the cases we mean to
  // test do occur: [0] a 2-2 tie, [1] four different choices, [2] disagreement of msd and mncs
  std::array<int, 3> seen = {0, 0, 0};
  for (int64_t q = 0; q < d.queries.cols(); ++q) {
    const auto best = d.best(q);
    std::vector<int64_t> distinct(best.begin(), best.end());
    std::sort(distinct.begin(), distinct.end());
    distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
    const int first_votes = static_cast<int>(std::count(best.begin(), best.end(), best[0]));
    seen[0] += distinct.size() == 2 && first_votes == 2;
    seen[1] += distinct.size() == 4;
    seen[2] += best[0] != best[2];
  }
  ASSERT_GT(seen[0], 0) << "no 2-2 tie among the queries";
  ASSERT_GT(seen[1], 0) << "no query where all four metrics differ";
  ASSERT_GT(seen[2], 0) << "no query where msd and mncs differ";
  for (const std::string& rule : rules) {
    SCOPED_TRACE("rule " + rule);
    const Recognizer r = d.recognizer(rule);
    for (int64_t q = 0; q < d.queries.cols(); ++q) {
      SCOPED_TRACE("query " + std::to_string(q));
      const auto best = d.best(q);
      expect_answer(r.recognize_projected(d.queries.col(q).data(), 3), d, best, expected_choice(rule, best),
                    {-1, -2});
    }
  }
}

// a 2-2 tie goes to the earliest metric's index (msd, smsd, mncs, smcs), whichever
// pair of metrics it is in
TEST(RecognizerRecognize, VoteTieGoesToTheEarliestMetric) {
  const Disagreeing d;
  const Recognizer r = d.recognizer("vote");
  int ties = 0;
  for (int64_t q = 0; q < d.queries.cols(); ++q) {
    const auto best = d.best(q);
    const int64_t first = best[0];
    if (std::count(best.begin(), best.end(), first) != 2) continue;
    const int64_t other = *std::find_if(best.begin(), best.end(), [&](int64_t i) { return i != first; });
    if (std::count(best.begin(), best.end(), other) != 2) continue;
    ++ties;
    const Recognition answer = r.recognize_projected(d.queries.col(q).data(), 3);
    EXPECT_EQ(answer.consensus, first) << "query " << q << ": msd's choice wins the tie";
    EXPECT_EQ(answer.agreement, 2);
  }
  EXPECT_GT(ties, 0);
}

// the rule's text round-trips, and "agree" is msd and mncs
TEST(RecognizerRecognize, RuleTextRoundTrips) {
  EXPECT_EQ(ConsensusRule::parse("agree").to_string(), "agree:msd,mncs");
  EXPECT_EQ(ConsensusRule().to_string(), "vote");
  for (const char* text :
       {"vote", "agree:msd,mncs", "agree:smcs", "agree:msd,smsd,mncs,smcs", "msd", "smsd", "mncs", "smcs"}) {
    EXPECT_EQ(ConsensusRule::parse(text).to_string(), text);
  }
  const ConsensusRule smsd = ConsensusRule::parse("smsd");
  EXPECT_EQ(smsd.kind, ConsensusRule::Kind::kMetric);
  EXPECT_EQ(smsd.metric, Metric::kSmsd);
  EXPECT_FALSE(metric_maximises(Metric::kMsd));
  EXPECT_FALSE(metric_maximises(Metric::kSmsd));
  EXPECT_TRUE(metric_maximises(Metric::kMncs));
  EXPECT_TRUE(metric_maximises(Metric::kSmcs));
}

// an empty safe output means zeros
TEST(RecognizerRecognize, DisagreementWithoutSafeOutputGivesZeros) {
  const Disagreeing d;
  const Recognizer r = d.recognizer("agree:msd,smsd,mncs,smcs", {});
  int none = 0;
  for (int64_t q = 0; q < d.queries.cols(); ++q) {
    const auto best = d.best(q);
    if (expected_choice("agree:msd,smsd,mncs,smcs", best) >= 0) continue;
    ++none;
    expect_answer(r.recognize_projected(d.queries.col(q).data(), 3), d, best, -1, {0, 0});
  }
  EXPECT_GT(none, 0);
}

// novelty = residual / the 99th percentile of the stored residuals; above the
// threshold the answer is the safe command, still naming the sample it matched
TEST(RecognizerRecognize, NoveltyGate) {
  const auto e = make_eigenspace(10, testing::decaying(3, 10, 0.5), 23);
  const int64_t count = 200;
  const Eigen::MatrixXf w = random_coordinates(3, count, 2, 24);
  // residuals 1..197, then 198 twice, then an outlier: every usual definition of the
  // 99th percentile (nearest rank, interpolation) gives 198
  std::vector<float> values;
  for (int v = 1; v <= 197; ++v) values.push_back(static_cast<float>(v));
  values.insert(values.end(), {198, 198, 1000});
  Rng rng(25);
  for (size_t i = values.size() - 1; i > 0; --i) std::swap(values[i], values[rng.integer(0, i)]);
  const Eigen::VectorXf residuals = Eigen::Map<Eigen::VectorXf>(values.data(), count);
  std::vector<Provenance> provenance(count);
  for (int64_t i = 0; i < count; ++i) provenance[i] = {"run", i, 0.1 * i};
  RecognizerOptions o;
  o.novelty_threshold = 3.0;
  o.safe_output = {7, 8};
  const Recognizer r(e, w, numbered_outputs(count), provenance, residuals, o);
  EXPECT_EQ(r.novelty_reference(), 198.0);
  const float* query = w.col(17).data();  // stored sample 17 itself
  // below the threshold: a match
  Recognition answer = r.recognize_projected(query, 3, 99.0f);
  EXPECT_FLOAT_EQ(answer.novelty, 0.5f);
  EXPECT_EQ(answer.reason, Reason::kMatch);
  EXPECT_EQ(answer.consensus, 17);
  EXPECT_EQ(answer.output, (std::vector<float>{17, -17}));
  // exactly at the threshold is not above it
  answer = r.recognize_projected(query, 3, 594.0f);
  EXPECT_FLOAT_EQ(answer.novelty, 3.0f);
  EXPECT_EQ(answer.reason, Reason::kMatch);
  // above: novel, the safe command, and the match still reported
  answer = r.recognize_projected(query, 3, 1000.0f);
  EXPECT_FLOAT_EQ(answer.novelty, 1000.0f / 198.0f);
  EXPECT_EQ(answer.reason, Reason::kNovel);
  EXPECT_EQ(answer.output, (std::vector<float>{7, 8}));
  EXPECT_EQ(answer.consensus, 17);
  EXPECT_EQ(answer.provenance.recording, "run");
  EXPECT_EQ(answer.provenance.index, 17);
  // an unknown residual has no novelty and passes
  answer = r.recognize_projected(query, 3);
  EXPECT_TRUE(std::isnan(answer.novelty));
  EXPECT_EQ(answer.reason, Reason::kMatch);
  // an infinite threshold turns the gate off
  Recognizer open = r;
  o.novelty_threshold = kInfinity;
  open.set_options(o);
  answer = open.recognize_projected(query, 3, 1e6f);
  EXPECT_FLOAT_EQ(answer.novelty, 1e6f / 198.0f);
  EXPECT_EQ(answer.reason, Reason::kMatch);
  // without stored residuals there is no reference and no novelty
  const Recognizer blind(e, w, numbered_outputs(count), provenance, {}, o);
  EXPECT_TRUE(std::isnan(blind.novelty_reference()));
  EXPECT_TRUE(std::isnan(blind.recognize_projected(query, 3, 1e6f).novelty));
}

// only NaN means "unknown": a query infinitely far from the eigenspace is novel, and
// so is a finite raw input so large that its distance overflows float
TEST(RecognizerRecognize, InfiniteResidualIsNovel) {
  const auto e = make_eigenspace(6, testing::decaying(3, 10, 0.5), 49);
  const Eigen::MatrixXf w = random_coordinates(3, 20, 2, 50);
  const Recognizer r(e, w, numbered_outputs(20), {}, Eigen::VectorXf::Ones(20));
  ASSERT_EQ(r.options().novelty_threshold, 3.0);
  Recognition answer = r.recognize_projected(w.col(0).data(), 3, std::numeric_limits<float>::infinity());
  EXPECT_EQ(answer.reason, Reason::kNovel) << "novelty " << answer.novelty;
  EXPECT_EQ(answer.output, std::vector<float>(2, 0.0f));
  const std::vector<float> huge(6, 1e20f);
  answer = r.recognize(huge.data(), 6);
  EXPECT_EQ(answer.reason, Reason::kNovel) << "novelty " << answer.novelty;
  EXPECT_EQ(answer.output, std::vector<float>(2, 0.0f));
}

// the reference is the 99th percentile by rank: the ceil(0.99 N)-th smallest
TEST(RecognizerRecognize, NoveltyReferenceIsThe99thPercentile) {
  const auto e = make_eigenspace(10, testing::decaying(3, 10, 0.5), 26);
  // N and the ceil(0.99 N)-th smallest of 1..N
  const std::pair<int64_t, float> cases[] = {{1, 1}, {7, 7}, {100, 99}, {1000, 990}};
  for (const auto& [count, expected] : cases) {
    const Eigen::MatrixXf w = random_coordinates(3, count, 2, 27);
    // residuals are a shuffle of 1..count
    std::vector<float> values(count);
    std::iota(values.begin(), values.end(), 1.0f);
    Rng rng(28);
    for (size_t i = values.size() - 1; i > 0; --i) std::swap(values[i], values[rng.integer(0, i)]);
    const Recognizer r(e, w, numbered_outputs(count), {}, Eigen::Map<Eigen::VectorXf>(values.data(), count));
    EXPECT_EQ(r.novelty_reference(), expected) << count << " samples";
  }
}

// from_inputs projects raw samples (uint8, float, columns further apart than d) once,
// as queries are projected: Recognizer::project gives the same bits, the eigenspace's
// own projection agrees to about 1e-6, and a stored input is recognised as itself
TEST(RecognizerInputs, FromInputsProjectsAsQueriesAre) {
  const int64_t d = 30, count = 50;
  const auto e = make_eigenspace(d, testing::decaying(5, 2000, 0.6), 29);
  const Eigen::MatrixXf outputs = numbered_outputs(count);
  const MatrixU8 x8 = testing::random_u8(d, count, 30);
  const Eigen::MatrixXf wide = testing::random_f32(d + 3, count, 31, 0, 255);
  const Eigen::MatrixXf xf = wide.topRows(d);
  const SampleView<uint8_t> view8 = SampleView<uint8_t>::from(x8);
  const SampleView<float> viewf{wide.data(), count, d, d + 3};
  const Recognizer from_u8 = Recognizer::from_inputs(e, view8, outputs);
  const Recognizer from_f32 = Recognizer::from_inputs(e, viewf, outputs);
  EXPECT_EQ(from_u8.size(), count);
  EXPECT_EQ(from_u8.n_components(), 5);
  EXPECT_EQ(from_u8.output_size(), 2);
  Eigen::MatrixXf omega(5, count);
  Eigen::VectorXf residuals(count);
  from_u8.project(view8, omega.data(), residuals.data());
  EXPECT_EQ(from_u8.projections(), omega);
  EXPECT_EQ(from_u8.residuals(), residuals);
  from_f32.project(viewf, omega.data(), residuals.data());
  EXPECT_EQ(from_f32.projections(), omega);
  EXPECT_EQ(from_f32.residuals(), residuals);
  // against the eigenspace, to 1e-6 of each sample's distance from the mean
  const Eigen::MatrixXf centred8 = x8.cast<float>().colwise() - e->mean(),
                        centredf = xf.colwise() - e->mean();
  const Eigen::MatrixXf plain8 = e->project(x8), plainf = e->project(xf);
  const Eigen::VectorXf error8 = e->reconstruction_error(x8), errorf = e->reconstruction_error(xf);
  for (int64_t j = 0; j < count; ++j) {
    const double scale8 = centred8.col(j).norm(), scalef = centredf.col(j).norm();
    for (int64_t k = 0; k < 5; ++k) {
      EXPECT_NEAR(from_u8.projections()(k, j), plain8(k, j), 1e-6 * scale8) << "sample " << j;
      EXPECT_NEAR(from_f32.projections()(k, j), plainf(k, j), 1e-6 * scalef) << "sample " << j;
    }
    EXPECT_NEAR(from_u8.residuals()[j], error8[j], 1e-6 * scale8) << "sample " << j;
    EXPECT_NEAR(from_f32.residuals()[j], errorf[j], 1e-6 * scalef) << "sample " << j;
  }
  for (int64_t j = 0; j < count; ++j) {
    const Recognition a = from_u8.recognize(x8.col(j).data(), d);
    EXPECT_EQ(a.consensus, j);
    EXPECT_EQ(a.best[0].index, j);
    EXPECT_EQ(a.best[0].score, 0.0f) << "the query projects to its stored coordinates";
    EXPECT_EQ(a.reason, Reason::kMatch);
    EXPECT_FLOAT_EQ(a.novelty, static_cast<float>(from_u8.residuals()[j] / from_u8.novelty_reference()));
    const Eigen::VectorXf xj = xf.col(j);
    const Recognition b = from_f32.recognize(xj.data(), d);
    EXPECT_EQ(b.consensus, j);
    EXPECT_EQ(b.best[0].score, 0.0f);
    EXPECT_EQ(b.output, (std::vector<float>{static_cast<float>(j), -static_cast<float>(j)}));
  }
  // raw queries search like their coordinates
  std::vector<int64_t> raw(count * 3), projected(count * 3);
  std::vector<float> raw_scores(count * 3), projected_scores(count * 3);
  from_f32.project(view8, omega.data(), nullptr);
  for (Metric metric : kAll) {
    from_f32.search(view8, 3, metric, raw.data(), raw_scores.data());
    from_f32.search_projected(omega.data(), count, 3, metric, projected.data(), projected_scores.data());
    EXPECT_EQ(raw, projected) << metric_name(metric);
    EXPECT_EQ(raw_scores, projected_scores) << metric_name(metric);
  }
}

// k-NN commands: the plain mean of the k best outputs, or softmax weights by score
TEST(RecognizerPredict, UniformAndSoftmaxByHand) {
  // one coordinate, Lambda 1: samples at 0, 1, 3 and 6; the query at 0.9 is 0.1 from
  // sample 1, 0.9 from sample 0 and 2.1 from sample 2
  const auto line = make_eigenspace(3, (Eigen::VectorXd(1) << 1).finished(), 32);
  const Eigen::MatrixXf w = (Eigen::MatrixXf(1, 4) << 0, 1, 3, 6).finished();
  const Eigen::MatrixXf outputs = (Eigen::MatrixXf(2, 4) << 10, 20, 30, 40, 1, 2, 3, 4).finished();
  const Recognizer r(line, w, outputs);
  const float query = 0.9f;
  float out[2];
  r.predict_projected(&query, 1, 3, Metric::kMsd, Recognizer::Weights::kUniform, 1.0, out);
  EXPECT_FLOAT_EQ(out[0], (20 + 10 + 30) / 3.0f);
  EXPECT_FLOAT_EQ(out[1], (2 + 1 + 3) / 3.0f);
  // distances: weight exp(-(distance - best) / T)
  const double t = 0.5;
  // relative to the nearest distance, 0.1
  const double w1 = 1, w0 = std::exp(-(0.9 - 0.1) / (t * 0.1)), w2 = std::exp(-(2.1 - 0.1) / (t * 0.1));
  r.predict_projected(&query, 1, 3, Metric::kMsd, Recognizer::Weights::kSoftmax, t, out);
  EXPECT_NEAR(out[0], (w1 * 20 + w0 * 10 + w2 * 30) / (w1 + w0 + w2), 1e-5);
  EXPECT_NEAR(out[1], (w1 * 2 + w0 * 1 + w2 * 3) / (w1 + w0 + w2), 1e-6);
  // k = 1 is the best sample's output
  r.predict_projected(&query, 1, 1, Metric::kMsd, Recognizer::Weights::kSoftmax, t, out);
  EXPECT_EQ(out[0], 20);
  // similarities: Lambda (2, 1), query (1, 1); smcs of (2, 0), (0, 1), (1, 1), (-1, 0)
  // is 0.5, 1, 1.25, -0.25, so the best two are samples 2 and 1
  const auto plane = make_eigenspace(4, (Eigen::VectorXd(2) << 2, 1).finished(), 33);
  const Eigen::MatrixXf w2d = (Eigen::MatrixXf(2, 4) << 2, 0, 1, -1, 0, 1, 1, 0).finished();
  const Recognizer s(plane, w2d, outputs);
  const float q2[2] = {1, 1};
  s.predict_projected(q2, 1, 2, Metric::kSmcs, Recognizer::Weights::kUniform, 1.0, out);
  EXPECT_FLOAT_EQ(out[0], (30 + 20) / 2.0f);
  // weight exp(-(best - similarity) / (T |best|))
  const double a = 1, b = std::exp(-(1.25 - 1.0) / (0.2 * 1.25));
  s.predict_projected(q2, 1, 2, Metric::kSmcs, Recognizer::Weights::kSoftmax, 0.2, out);
  EXPECT_NEAR(out[0], (a * 30 + b * 20) / (a + b), 1e-5);
  EXPECT_NEAR(out[1], (a * 3 + b * 2) / (a + b), 1e-6);
  // several queries at once, one row each
  const float queries[4] = {1, 1, -1, 0};
  float rows[4];
  s.predict_projected(queries, 2, 1, Metric::kSmcs, Recognizer::Weights::kUniform, 1.0, rows);
  EXPECT_EQ(rows[0], 30);
  EXPECT_EQ(rows[2], 40);
  EXPECT_EQ(rows[3], 4);
}

// locally weighted linear regression gives a linear law of the coordinates back at
// the query, between the samples and beyond them, where the mean of the neighbours
// does not
TEST(RecognizerPredict, LocalLinearInterpolatesALinearLaw) {
  const auto line = make_eigenspace(3, (Eigen::VectorXd(1) << 1).finished(), 36);
  const Eigen::MatrixXf w = (Eigen::MatrixXf(1, 5) << 0, 1, 3, 6, 7).finished();
  Eigen::MatrixXf outputs(2, 5);
  for (int j = 0; j < 5; ++j) outputs.col(j) << 2 * w(0, j) + 1, -w(0, j);
  const Recognizer r(line, w, outputs);
  for (float query : {0.9f, 2.0f, 6.5f, 8.0f}) {
    float out[2];
    r.predict_projected(&query, 1, 4, Metric::kMsd, Recognizer::Weights::kLocalLinear, 1e-6, out);
    EXPECT_NEAR(out[0], 2 * query + 1, 1e-3) << query;
    EXPECT_NEAR(out[1], -query, 1e-3) << query;
    r.predict_projected(&query, 1, 4, Metric::kMsd, Recognizer::Weights::kUniform, 1.0, out);
    EXPECT_GT(std::abs(out[0] - (2 * query + 1)), 0.5) << query;
  }
  const float query = 2.0f;
  float out[2];
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { r.predict_projected(&query, 1, 4, Metric::kMsd, Recognizer::Weights::kLocalLinear, 0.0, out); },
      "expected a local linear ridge > 0, got 0"));
}

// every bad argument is a std::invalid_argument that says what was expected and what came
TEST(RecognizerErrors, BadArgumentsNameWhatWasExpected) {
  const auto e = make_eigenspace(6, testing::decaying(3, 10, 0.5), 34);
  const Eigen::MatrixXf w = random_coordinates(3, 5, 1, 35);
  const Eigen::MatrixXf outputs = numbered_outputs(5);
  const float inf = std::numeric_limits<float>::infinity();
  using E = std::invalid_argument;
  // the constructor
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(nullptr, w, outputs); },
                             "Recognizer: expected an eigenspace, got none"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, Eigen::MatrixXf(3, 0), Eigen::MatrixXf(2, 0)); },
                             "Recognizer: expected at least 1 stored sample, got an empty memory"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, Eigen::MatrixXf::Zero(4, 5), outputs); },
                             "expected projections of 3 components, got 4"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, numbered_outputs(4)); },
                             "expected one output per stored sample (5), got 4"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, Eigen::MatrixXf(0, 5)); },
                             "expected outputs of at least 1 value per sample, got 0"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, outputs, std::vector<Provenance>(2)); },
                             "expected one provenance record per stored sample (5), got 2"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, outputs, {}, Eigen::VectorXf::Ones(6)); },
                             "expected one residual per stored sample (5), got 6"));
  Eigen::MatrixXf bad_w = w;
  bad_w(1, 2) = kNaN;
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, bad_w, outputs); },
                             "Recognizer: projections: expected finite values, got nan at position 7"));
  Eigen::MatrixXf bad_outputs = outputs;
  bad_outputs(0, 1) = inf;
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, bad_outputs); },
                             "outputs: expected finite values, got inf at position 2"));
  Eigen::VectorXf bad_residuals = Eigen::VectorXf::Ones(5);
  bad_residuals[4] = -inf;
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, outputs, {}, bad_residuals); },
                             "residuals: expected finite values, got -inf at position 4"));
  // options, in the constructor and in set_options
  RecognizerOptions o;
  o.safe_output = {1, 2, 3};
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer(e, w, outputs, {}, {}, o); },
                             "expected a safe output of 2 values, got 3"));
  Recognizer r(e, w, outputs);
  EXPECT_TRUE(throws_with<E>([&] { r.set_options(o); }, "expected a safe output of 2 values, got 3"));
  o = {};
  o.novelty_threshold = -1;
  EXPECT_TRUE(throws_with<E>([&] { r.set_options(o); },
                             "expected a novelty threshold >= 0 (infinity disables it), got -1"));
  o.novelty_threshold = std::nan("");
  EXPECT_TRUE(throws_with<E>([&] { r.set_options(o); }, "expected a novelty threshold >= 0"));
  o = {};
  o.rule.kind = ConsensusRule::Kind::kAgree;
  o.rule.metrics.clear();
  EXPECT_TRUE(throws_with<E>([&] { r.set_options(o); }, "the 'agree' rule needs at least one metric"));
  EXPECT_EQ(r.options().rule.to_string(), "vote") << "a rejected option changes nothing";
  // metric and rule names
  EXPECT_TRUE(throws_with<E>([] { (void)parse_metric("l2"); },
                             "unknown metric 'l2': expected msd, smsd, mncs or smcs"));
  EXPECT_TRUE(throws_with<E>([] { (void)ConsensusRule::parse("agree:"); },
                             "rule 'agree:' needs at least one metric"));
  EXPECT_TRUE(
      throws_with<E>([] { (void)ConsensusRule::parse("agree:msd,cosine"); }, "unknown metric 'cosine'"));
  EXPECT_TRUE(throws_with<E>([] { (void)ConsensusRule::parse("Vote"); },
                             "unknown rule 'Vote': expected vote, agree, agree:METRIC,... or a metric"));
  // from_inputs
  const MatrixU8 x = testing::random_u8(6, 5, 36);
  const auto view = SampleView<uint8_t>::from(x);
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer::from_inputs(nullptr, view, outputs); },
                             "Recognizer: expected an eigenspace, got none"));
  EXPECT_TRUE(throws_with<E>(
      [&] { (void)Recognizer::from_inputs(e, SampleView<uint8_t>{x.data(), 0, 6, 6}, outputs); },
      "expected at least 1 stored sample, got an empty memory"));
  EXPECT_TRUE(throws_with<E>(
      [&] { (void)Recognizer::from_inputs(e, SampleView<uint8_t>{x.data(), 5, 5, 6}, outputs); },
      "expected inputs of 6 features, got 5"));
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer::from_inputs(e, view, numbered_outputs(3)); },
                             "expected one output per input (5), got 3"));
  Eigen::MatrixXf xf = x.cast<float>();
  xf(2, 3) = kNaN;
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer::from_inputs(e, SampleView<float>::from(xf), outputs); },
                             "inputs: expected finite values, got nan at position 2"));
  // queries
  const float omega[4] = {0, 1, 2, 3};
  EXPECT_TRUE(throws_with<E>([&] { (void)r.recognize_projected(omega, 4); },
                             "expected a query of 3 coordinates, got 4"));
  const float bad_omega[3] = {0, inf, 1};
  EXPECT_TRUE(throws_with<E>([&] { (void)r.recognize_projected(bad_omega, 3); },
                             "query: expected finite values, got inf at position 1"));
  EXPECT_TRUE(throws_with<E>([&] { (void)r.recognize(x.data(), 5); },
                             "Recognizer: expected a query of 6 values, got 5"));
  EXPECT_TRUE(
      throws_with<E>([&] { (void)r.recognize(xf.col(0).data(), 7); }, "expected a query of 6 values, got 7"));
  EXPECT_TRUE(throws_with<E>([&] { (void)r.recognize(xf.col(3).data(), 6); },
                             "query: expected finite values, got nan"));
  int64_t indices[12];
  float scores[12];
  for (int k : {0, 6, -1}) {
    EXPECT_TRUE(throws_with<E>([&] { r.search_projected(omega, 1, k, Metric::kMsd, indices, scores); },
                               "expected k in [1, 5] (the stored samples), got " + std::to_string(k)));
  }
  const float bad_queries[6] = {0, 1, 2, 3, kNaN, 5};
  EXPECT_TRUE(throws_with<E>([&] { r.search_projected(bad_queries, 2, 1, Metric::kMsd, indices, scores); },
                             "queries: expected finite values, got nan at position 4"));
  EXPECT_TRUE(throws_with<E>(
      [&] { r.search(SampleView<uint8_t>{x.data(), 2, 5, 6}, 1, Metric::kMsd, indices, scores); },
      "expected queries of 6 values, got 5"));
  EXPECT_TRUE(throws_with<E>([&] { r.search(SampleView<float>::from(xf), 1, Metric::kMsd, indices, scores); },
                             "queries: expected finite values, got nan"));
  float projected[15];
  EXPECT_TRUE(throws_with<E>([&] { r.project(SampleView<uint8_t>{x.data(), 2, 5, 6}, projected, nullptr); },
                             "Recognizer: expected queries of 6 values, got 5"));
  EXPECT_TRUE(throws_with<E>([&] { r.project(SampleView<float>::from(xf), projected, nullptr); },
                             "queries: expected finite values, got nan at position 2"));
  // predict
  float out[4];
  for (double t : {0.0, -1.0, std::nan(""), kInfinity}) {
    EXPECT_TRUE(throws_with<E>(
        [&] { r.predict_projected(omega, 1, 2, Metric::kMsd, Recognizer::Weights::kSoftmax, t, out); },
        "expected a softmax temperature > 0, got"))
        << "temperature " << t;
  }
  for (int k : {0, 6}) {
    EXPECT_TRUE(throws_with<E>(
        [&] { r.predict_projected(omega, 1, k, Metric::kMsd, Recognizer::Weights::kUniform, 1.0, out); },
        "expected k in [1, 5] (the stored samples), got " + std::to_string(k)));
  }
  // loading needs an eigenspace
  EXPECT_TRUE(throws_with<E>([&] { (void)Recognizer::deserialize(r.serialize(), "m.idx", nullptr); },
                             "Recognizer.load: expected an eigenspace, got none"));
}

// a negative k is a bad argument like any k outside [1, N], for predict as for search
TEST(RecognizerErrors, PredictWithNegativeKIsAnInvalidArgument) {
  const auto e = make_eigenspace(6, testing::decaying(3, 10, 0.5), 51);
  const Recognizer r(e, random_coordinates(3, 5, 1, 52), numbered_outputs(5));
  const float omega[3] = {0, 1, 2};
  float out[2];
  for (auto weights : {Recognizer::Weights::kUniform, Recognizer::Weights::kSoftmax}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>(
        [&] { r.predict_projected(omega, 1, -1, Metric::kMsd, weights, 1.0, out); },
        "expected k in [1, 5] (the stored samples), got -1"));
  }
}

// the safe command goes to the robot: NaN or infinity in it is refused as in the
// outputs (a NaN would also be saved as null, and the file could not be read back)
TEST(RecognizerErrors, NonFiniteSafeOutputIsRefused) {
  const auto e = make_eigenspace(6, testing::decaying(3, 10, 0.5), 53);
  const Eigen::MatrixXf w = random_coordinates(3, 5, 1, 54);
  RecognizerOptions o;
  o.safe_output = {kNaN, 0};
  EXPECT_THROW((void)Recognizer(e, w, numbered_outputs(5), {}, {}, o), std::invalid_argument);
  Recognizer r(e, w, numbered_outputs(5));
  o.safe_output = {0, std::numeric_limits<float>::infinity()};
  EXPECT_THROW(r.set_options(o), std::invalid_argument);
}

// 4 threads of 1000 queries each get the answers one thread gets
TEST(RecognizerThreads, ConcurrentQueriesGiveTheSameAnswers) {
  const auto e = make_eigenspace(16, testing::decaying(8, 100, 0.7), 37);
  const int64_t count = 3000, queries = 1000;
  const Eigen::MatrixXf w = random_coordinates(8, count, 10, 38);
  std::vector<Provenance> provenance(count);
  const char* names[] = {"a", "b", "c", "d", "e"};
  for (int64_t i = 0; i < count; ++i) provenance[i] = {names[i % 5], i, 0.01 * i};
  Eigen::VectorXf residuals(count);
  Rng rng(39);
  for (int64_t i = 0; i < count; ++i) residuals[i] = static_cast<float>(rng.uniform(0, 10));
  const Recognizer r(e, w, numbered_outputs(count), provenance, residuals);
  const Eigen::MatrixXf q = random_coordinates(8, queries, 10, 40);
  // residuals up to 40: some queries are novel
  std::vector<float> query_residuals(queries);
  for (float& v : query_residuals) v = static_cast<float>(rng.uniform(0, 40));
  struct Answer {
    Recognition recognition;
    std::array<int64_t, 3> indices;
  };
  auto answer = [&](int64_t i) {
    Answer a;
    a.recognition = r.recognize_projected(q.col(i).data(), 8, query_residuals[i]);
    std::array<float, 3> scores;
    r.search_projected(q.col(i).data(), 1, 3, kAll[i % 4], a.indices.data(), scores.data());
    return a;
  };
  std::vector<Answer> alone(queries);
  for (int64_t i = 0; i < queries; ++i) alone[i] = answer(i);
  std::vector<std::vector<Answer>> together(4, std::vector<Answer>(queries));
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      // each thread goes through the queries from a different place
      for (int64_t s = 0; s < queries; ++s) {
        const int64_t i = (s + 250 * t) % queries;
        together[t][i] = answer(i);
      }
    });
  }
  for (auto& thread : threads) thread.join();
  int novel = 0;
  for (int64_t i = 0; i < queries; ++i) novel += alone[i].recognition.reason == Reason::kNovel;
  EXPECT_GT(novel, 0);
  for (int t = 0; t < 4; ++t) {
    for (int64_t i = 0; i < queries; ++i) {
      const Recognition &a = alone[i].recognition, &b = together[t][i].recognition;
      for (int m = 0; m < 4; ++m) {
        ASSERT_EQ(b.best[m].index, a.best[m].index) << "thread " << t << ", query " << i;
        ASSERT_EQ(b.best[m].score, a.best[m].score) << "thread " << t << ", query " << i;
      }
      ASSERT_EQ(b.consensus, a.consensus);
      ASSERT_EQ(b.agreement, a.agreement);
      ASSERT_EQ(b.novelty, a.novelty);
      ASSERT_EQ(b.reason, a.reason);
      ASSERT_EQ(b.output, a.output);
      ASSERT_EQ(b.provenance.recording, a.provenance.recording);
      ASSERT_EQ(together[t][i].indices, alone[i].indices) << "thread " << t << ", query " << i;
    }
  }
}

// threads that recognise on a large memory compete for the thread pool; those that
// do not get it scan alone, with the same answers
TEST(RecognizerThreads, ConcurrentQueriesOnALargeMemory) {
  DefaultThreads restore;
  set_num_threads(4);
  const auto e = make_eigenspace(10, testing::decaying(4, 30, 0.6), 41);
  const int64_t count = 70000;
  const Recognizer r(e, random_coordinates(4, count, 5, 42), numbered_outputs(count));
  const Eigen::MatrixXf q = random_coordinates(4, 12, 5, 43);
  std::vector<Recognition> alone;
  for (int64_t i = 0; i < q.cols(); ++i) alone.push_back(r.recognize_projected(q.col(i).data(), 4));
  std::vector<std::vector<Recognition>> together(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int64_t i = 0; i < q.cols(); ++i) together[t].push_back(r.recognize_projected(q.col(i).data(), 4));
    });
  }
  for (auto& thread : threads) thread.join();
  for (int t = 0; t < 4; ++t) {
    for (int64_t i = 0; i < q.cols(); ++i) {
      for (int m = 0; m < 4; ++m) EXPECT_EQ(together[t][i].best[m].index, alone[i].best[m].index);
      EXPECT_EQ(together[t][i].consensus, alone[i].consensus);
    }
  }
}

// a small memory index with everything in it: options, provenance, residuals
Recognizer small_memory(std::shared_ptr<const Eigenspace> e) {
  const Eigen::MatrixXf w = random_coordinates(3, 5, 2, 44);
  std::vector<Provenance> provenance = {{"2024-01-01T10:00", 0, 0.0},
                                        {"2024-01-01T10:00", 1, 0.1},
                                        {"other", 7, std::numeric_limits<double>::quiet_NaN()},
                                        {"", 3, -2.5},
                                        {"2024-01-01T10:00", 1 << 20, 1e9}};
  const Eigen::VectorXf residuals = (Eigen::VectorXf(5) << 0.5f, 1.25f, 3, 0, 2).finished();
  RecognizerOptions o;
  o.rule = ConsensusRule::parse("agree:msd,smsd");
  o.novelty_threshold = 2.5;
  o.safe_output = {0, -1};
  return Recognizer(std::move(e), w, numbered_outputs(5), provenance, residuals, o);
}

std::shared_ptr<const Eigenspace> small_eigenspace(uint64_t seed = 45) {
  return make_eigenspace(6, (Eigen::VectorXd(3) << 30, 2.5, 0.125).finished(), seed);
}

void expect_same_memory(const Recognizer& a, const Recognizer& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.n_components(), b.n_components());
  ASSERT_EQ(a.output_size(), b.output_size());
  EXPECT_EQ(
      std::memcmp(a.projections().data(), b.projections().data(), sizeof(float) * a.projections().size()), 0);
  EXPECT_EQ(std::memcmp(a.outputs().data(), b.outputs().data(), sizeof(float) * a.outputs().size()), 0);
  ASSERT_EQ(a.residuals().size(), b.residuals().size());
  EXPECT_EQ(a.residuals(), b.residuals());
  EXPECT_EQ(a.novelty_reference() == b.novelty_reference() ||
                (std::isnan(a.novelty_reference()) && std::isnan(b.novelty_reference())),
            true);
  ASSERT_EQ(a.provenance().size(), b.provenance().size());
  for (size_t i = 0; i < a.provenance().size(); ++i) {
    EXPECT_EQ(a.provenance()[i].recording, b.provenance()[i].recording) << "sample " << i;
    EXPECT_EQ(a.provenance()[i].index, b.provenance()[i].index) << "sample " << i;
    const double ta = a.provenance()[i].time_stamp, tb = b.provenance()[i].time_stamp;
    EXPECT_EQ(std::memcmp(&ta, &tb, sizeof ta), 0) << "sample " << i;
  }
  EXPECT_EQ(a.options().rule.to_string(), b.options().rule.to_string());
  EXPECT_EQ(a.options().novelty_threshold, b.options().novelty_threshold);
  EXPECT_EQ(a.options().safe_output, b.options().safe_output);
}

// serialize -> deserialize and save -> load keep everything, and serialize again to
// the same bytes; a disabled gate and an index without provenance or residuals too
TEST(RecognizerFile, RoundTrip) {
  const auto e = small_eigenspace();
  const Recognizer r = small_memory(e);
  const std::string bytes = r.serialize();
  const Recognizer back = Recognizer::deserialize(bytes, "memory", e);
  expect_same_memory(r, back);
  EXPECT_EQ(back.serialize(), bytes);
  EXPECT_EQ(back.eigenspace_ptr(), e);
  testing::TempDir dir;
  const std::string path = dir.file("memory.idx");
  r.save(path);
  EXPECT_EQ(testing::read_bytes(path), bytes);
  const Recognizer loaded = Recognizer::load(path, e);
  expect_same_memory(r, loaded);
  // the same answers as the original
  const float query[3] = {0.5f, -1, 2};
  const Recognition a = r.recognize_projected(query, 3, 2.0f), b = loaded.recognize_projected(query, 3, 2.0f);
  EXPECT_EQ(a.consensus, b.consensus);
  EXPECT_EQ(a.novelty, b.novelty);
  EXPECT_EQ(a.output, b.output);
  // an infinite threshold (null in the file), no provenance, no residuals
  RecognizerOptions o;
  o.novelty_threshold = kInfinity;
  const Recognizer plain(e, r.projections(), r.outputs(), {}, {}, o);
  const Recognizer plain_back = Recognizer::deserialize(plain.serialize(), "plain", e);
  expect_same_memory(plain, plain_back);
  EXPECT_EQ(plain_back.options().novelty_threshold, kInfinity);
  EXPECT_TRUE(plain_back.provenance().empty());
  EXPECT_EQ(plain_back.residuals().size(), 0);
}

// a recording name is any string, as file names are: it survives the file
TEST(RecognizerFile, RecordingNamesThatAreNotUtf8RoundTrip) {
  const auto e = small_eigenspace();
  const Recognizer r(e, random_coordinates(3, 2, 1, 46), numbered_outputs(2),
                     {{"run\xff\xfe", 0, 0.0}, {"caf\xe9", 1, 1.0}});
  std::string bytes;
  ASSERT_NO_THROW(bytes = r.serialize());
  const Recognizer back = Recognizer::deserialize(bytes, "memory", e);
  EXPECT_EQ(back.provenance()[0].recording, "run\xff\xfe");
  EXPECT_EQ(back.provenance()[1].recording, "caf\xe9");
}

// the samples' copies of their recording's name are bounded by the file: one 256 KiB
// name shared by 200 samples stores once (about 270 KB) but would copy to 51 MB
TEST(RecognizerFile, RecordingNamesCopiedToEverySampleAreBoundedByTheFile) {
  const auto e = small_eigenspace();
  const int64_t count = 200;
  std::vector<Provenance> provenance(count, Provenance{std::string(256 << 10, 'r'), 0, 0.0});
  for (int64_t i = 0; i < count; ++i) provenance[i].index = i;
  const Recognizer long_names(e, random_coordinates(3, count, 1, 47), numbered_outputs(count), provenance);
  // writing it is refused, as reading it would be
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { (void)long_names.serialize(); },
                                                 "recording names come to 52428800 bytes, more than 16 times"));
  // a file made by hand with them: the names are stored once, under 300 KB
  std::vector<Provenance> first_only = provenance;
  for (int64_t i = 1; i < count; ++i) first_only[i].recording = "r";
  std::string bytes = Recognizer(e, random_coordinates(3, count, 1, 47), numbered_outputs(count), first_only)
                          .serialize();
  // the same file but every sample names recording 0: its "recording" entry rewritten
  {
    const Recognizer back = Recognizer::deserialize(bytes, "memory", e);
    ASSERT_EQ(back.provenance()[1].recording, "r");
  }
  {
    const detail::ArchiveReader r(bytes, "memory", "RECOGIDX");
    detail::ArchiveWriter w("RECOGIDX");
    w.add_text("meta", r.text("meta"));
    const std::vector<int32_t> all_first(count, 0);
    for (const auto& [name, dtype, ndim] : {std::tuple{"recording_names", detail::DType::kU8, 1},
                                            {"recording_lengths", detail::DType::kI64, 1},
                                            {"projections", detail::DType::kF32, 2},
                                            {"outputs", detail::DType::kF32, 2},
                                            {"residuals", detail::DType::kF32, 1},
                                            {"recording", detail::DType::kI32, 1},
                                            {"sample_index", detail::DType::kI64, 1},
                                            {"time_stamp", detail::DType::kF64, 1}}) {
      const detail::ArchiveEntry& entry = r.get(name, dtype, ndim);
      w.add(name, dtype, entry.shape, std::string(name) == "recording" ? static_cast<const void*>(all_first.data())
                                                                          : static_cast<const void*>(entry.data));
    }
    bytes = w.bytes();
  }
  EXPECT_LT(bytes.size(), 300u << 10);
  EXPECT_TRUE(throws_with<FormatError>([&] { (void)Recognizer::deserialize(bytes, "memory", e); },
                                       "recording names come to 52428800 bytes, more than 16 times the file's"));
  // names as long as mlr's labels, in every sample: well inside the bound
  for (Provenance& p : provenance) p.recording = std::string(128, 'r');
  const Recognizer ok(e, random_coordinates(3, count, 1, 47), numbered_outputs(count), provenance);
  EXPECT_EQ(Recognizer::deserialize(ok.serialize(), "memory", e).provenance()[7].recording, std::string(128, 'r'));
}

// every truncation of an index's bytes is a FormatError naming the file
TEST(RecognizerFile, EveryTruncationIsAFormatError) {
  const auto e = small_eigenspace();
  const std::string bytes = small_memory(e).serialize();
  for (size_t n = 0; n < bytes.size(); ++n) {
    try {
      (void)Recognizer::deserialize(bytes.substr(0, n), "cut.idx", e);
      ADD_FAILURE() << n << " of " << bytes.size() << " bytes were accepted";
    } catch (const FormatError& error) {
      EXPECT_EQ(error.path(), "cut.idx");
    } catch (const std::exception& error) {
      ADD_FAILURE() << n << " bytes: " << typeid(error).name() << ": " << error.what();
    }
  }
}

// a few thousand random single-byte changes are all FormatErrors
TEST(RecognizerFile, RandomByteFlipsAreFormatErrors) {
  const auto e = small_eigenspace();
  const std::string bytes = small_memory(e).serialize();
  Rng rng(47);
  for (int trial = 0; trial < 4000; ++trial) {
    std::string damaged = bytes;
    const size_t at = static_cast<size_t>(rng.integer(0, static_cast<int64_t>(bytes.size()) - 1));
    damaged[at] = static_cast<char>(damaged[at] ^ static_cast<char>(rng.integer(1, 255)));
    std::string message;
    ASSERT_EQ(outcome_of([&] { (void)Recognizer::deserialize(damaged, "f", e); }, &message),
              Outcome::kFormatError)
        << "byte " << at << ": " << message;
  }
}

// A memory index with valid checksums whose parts disagree; each part can be
// replaced or left out. Two samples of 3 components with one output each.
struct IndexParts {
  std::shared_ptr<const Eigenspace> e = small_eigenspace();
  std::string n_samples = "2";
  std::string options = R"({"rule":"vote","safe_output":[],"novelty_threshold":3.0})";
  std::string meta;  // replaces the one made of the fields above
  std::string name_bytes = "a";             // the recording names' bytes
  std::vector<int64_t> name_lengths = {1};  // and their lengths
  std::vector<float> projections = {1, 2, 3, 4, 5, 6};
  std::vector<uint64_t> projections_shape = {2, 3};
  std::vector<float> outputs = {1, 2};
  std::vector<float> residuals = {0.5f, 1};
  std::vector<uint64_t> residuals_shape = {2};
  std::vector<int32_t> recording = {0, 0};
  std::vector<int64_t> sample_index = {0, 1};
  std::vector<double> time_stamp = {0, 1};
  std::string skip;

  std::string bytes() const {
    const std::string made =
        R"({"n_samples":)" + n_samples + R"(,"n_components":3,"output_size":1,"eigenspace_fingerprint":)" +
        std::to_string(eigenspace_fingerprint(*e)) + R"(,"has_provenance":true,"options":)" + options + "}";
    detail::ArchiveWriter w("RECOGIDX");
    if (skip != "meta") w.add_text("meta", meta.empty() ? made : meta);
    if (skip != "recording_names") w.add("recording_names", detail::DType::kU8, {name_bytes.size()}, name_bytes.data());
    if (skip != "recording_lengths") {
      w.add("recording_lengths", detail::DType::kI64, {name_lengths.size()}, name_lengths.data());
    }
    if (skip != "projections")
      w.add("projections", detail::DType::kF32, projections_shape, projections.data());
    if (skip != "outputs") w.add("outputs", detail::DType::kF32, {2, 1}, outputs.data());
    if (skip != "residuals") w.add("residuals", detail::DType::kF32, residuals_shape, residuals.data());
    if (skip != "recording") w.add("recording", detail::DType::kI32, {2}, recording.data());
    if (skip != "sample_index") w.add("sample_index", detail::DType::kI64, {2}, sample_index.data());
    if (skip != "time_stamp") w.add("time_stamp", detail::DType::kF64, {2}, time_stamp.data());
    return w.bytes();
  }
};

TEST(RecognizerFile, InconsistentContentsAreFormatErrors) {
  const IndexParts good;
  const Recognizer r = Recognizer::deserialize(good.bytes(), "ok", good.e);
  EXPECT_EQ(r.size(), 2);
  EXPECT_EQ(r.provenance()[1].recording, "a");
  struct Case {
    IndexParts parts;
    std::string problem;
  };
  std::vector<Case> cases;
  auto add = [&](auto edit, const std::string& problem) {
    IndexParts p;
    edit(p);
    cases.push_back({p, problem});
  };
  add([](IndexParts& p) { p.meta = "not json"; }, "bad metadata");
  add([](IndexParts& p) { p.meta = R"({"n_components":3})"; }, "bad metadata");
  add([](IndexParts& p) { p.meta = std::string(100, '[') + std::string(100, ']'); }, "bad metadata");
  add([](IndexParts& p) { p.n_samples = R"("two")"; }, "bad metadata");
  add([](IndexParts& p) { p.options = R"({"rule":"bogus","safe_output":[],"novelty_threshold":3.0})"; },
      "bad metadata (unknown rule 'bogus'");
  add([](IndexParts& p) { p.options = R"({"rule":"vote","safe_output":[null],"novelty_threshold":3.0})"; },
      "bad metadata");
  add([](IndexParts& p) { p.options = R"({"rule":"vote","safe_output":[],"novelty_threshold":"high"})"; },
      "bad metadata");
  add([](IndexParts& p) { p.name_lengths = {5}; }, "the recording names do not fit their 1 bytes");
  add([](IndexParts& p) { p.name_lengths = {-1}; }, "the recording names do not fit their 1 bytes");
  add([](IndexParts& p) { p.name_lengths = {0}; }, "the recording names do not fill their bytes");
  add([](IndexParts& p) { p.skip = "recording_names"; }, "entry 'recording_names' is missing");
  add([](IndexParts& p) { p.skip = "meta"; }, "entry 'meta' is missing");
  add([](IndexParts& p) { p.skip = "outputs"; }, "entry 'outputs' is missing");
  add([](IndexParts& p) { p.skip = "time_stamp"; }, "entry 'time_stamp' is missing");
  add([](IndexParts& p) { p.projections_shape = {3, 2}; }, "inconsistent shapes");
  add([](IndexParts& p) { p.n_samples = "0"; }, "inconsistent shapes");
  add([](IndexParts& p) { p.n_samples = "-2"; }, "bad metadata ('n_samples' must be a whole number in [0, ");
  add([](IndexParts& p) { p.n_samples = "2.5"; }, "bad metadata ('n_samples' must be a whole number in [0, ");
  add([](IndexParts& p) { p.n_samples = "1e300"; }, "bad metadata ('n_samples' must be a whole number in [0, ");
  add(
      [](IndexParts& p) {
        p.residuals = {1};
        p.residuals_shape = {1};
      },
      "inconsistent shapes");
  add([](IndexParts& p) { p.recording = {0, 5}; }, "sample 1 names recording 5 of 1");
  add([](IndexParts& p) { p.recording = {-1, 0}; }, "sample 0 names recording -1 of 1");
  add([](IndexParts& p) { p.projections[4] = std::numeric_limits<float>::quiet_NaN(); },
      "inconsistent memory index (Recognizer: projections: expected finite values");
  add([](IndexParts& p) { p.residuals[0] = std::numeric_limits<float>::infinity(); },
      "inconsistent memory index");
  add([](IndexParts& p) { p.options = R"({"rule":"vote","safe_output":[1,2],"novelty_threshold":3.0})"; },
      "inconsistent memory index (Recognizer: expected a safe output of 1 values, got 2)");
  add([](IndexParts& p) { p.options = R"({"rule":"vote","safe_output":[],"novelty_threshold":-1})"; },
      "inconsistent memory index");
  for (const Case& c : cases) {
    EXPECT_TRUE(throws_with<FormatError>(
        [&] { (void)Recognizer::deserialize(c.parts.bytes(), "m.idx", c.parts.e); }, "m.idx: " + c.problem))
        << c.problem;
  }
}

// an index belongs to one eigenspace: another one (other values, or another number
// of components) is refused with std::invalid_argument, from bytes and from a file
TEST(RecognizerFile, AnotherEigenspaceIsRefused) {
  const Recognizer r = small_memory(small_eigenspace(45));
  const std::string bytes = r.serialize();
  const auto other_values = small_eigenspace(48);
  const auto other_size = make_eigenspace(6, testing::decaying(4, 30, 0.5), 45);
  for (const auto& other : {other_values, other_size}) {
    EXPECT_TRUE(
        throws_with<std::invalid_argument>([&] { (void)Recognizer::deserialize(bytes, "m.idx", other); },
                                           "m.idx: this memory index was built with another eigenspace"));
  }
  // the same values in another object are the same eigenspace
  EXPECT_NO_THROW((void)Recognizer::deserialize(bytes, "m.idx", small_eigenspace(45)));
  EXPECT_EQ(eigenspace_fingerprint(*small_eigenspace(45)), eigenspace_fingerprint(*small_eigenspace(45)));
  EXPECT_NE(eigenspace_fingerprint(*small_eigenspace(45)), eigenspace_fingerprint(*other_values));
  testing::TempDir dir;
  const std::string path = dir.file("m.idx");
  r.save(path);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { (void)Recognizer::load(path, other_values); },
                                                 "built with another eigenspace"));
}

}  // namespace
}  // namespace mlr
