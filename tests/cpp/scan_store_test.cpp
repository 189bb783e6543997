// Tests the scan's store (scan_store.h): every key a scan gives, in either precision,
// from one query or a batch of vectors, on every level, is within key_bound() of the
// exact key computed in double, for data of ordinary and extreme ranges (below float's
// normal range too), and data near float's top are out of range. That bound is what
// lets the Recognizer's re-rank prove its answers.
#include "scan_store.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "mlr/cpu.h"
#include "test_data.h"

namespace mlr::detail {
namespace {

using testing::isa_label;
using testing::Rng;

// the exact key of sample i (the float coordinates, in double) under metric m
double exact_key(const Eigen::MatrixXf& w, const Eigen::VectorXd& inverse_lambda2, const std::vector<double>& q,
                 int metric, int64_t i) {
  double n2 = 0, s2 = 0, a = 0, s = 0;
  for (int64_t j = 0; j < w.rows(); ++j) {
    const double x = w(j, i);
    n2 += x * x;
    s2 += x * x * inverse_lambda2[j];
    a += q[j] * x;
    s += q[j] * inverse_lambda2[j] * x;
  }
  switch (metric) {
    case 0: return n2 - 2 * a;
    case 1: return s2 - 2 * s;
    case 2: return n2 > 0 ? -a / std::sqrt(n2) : 0.0;
    default: return -s;
  }
}

struct Case {
  std::string name;
  Eigen::MatrixXf w;
  Eigen::VectorXd inverse_lambda2;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  Rng rng(5);
  const int n = 7;
  Eigen::VectorXd il2(n);
  for (int j = 0; j < n; ++j) il2[j] = 1.0 / std::pow(rng.uniform(0.1, 300), 2);
  il2[n - 1] = 0;  // a Lambda = 0 dimension
  auto fill = [&](double scale_of_row(int, Rng&)) {
    Eigen::MatrixXf w(n, 300);
    for (int64_t i = 0; i < w.cols(); ++i) {
      for (int j = 0; j < n; ++j) w(j, i) = static_cast<float>(rng.normal() * scale_of_row(j, rng));
    }
    return w;
  };
  out.push_back({"ordinary", fill([](int, Rng&) { return 40.0; }), il2});
  out.push_back({"rows of very different scales", fill([](int j, Rng&) { return std::pow(10.0, 3 * j - 9); }), il2});
  out.push_back({"each value its own scale", fill([](int, Rng& r) { return std::pow(10.0, r.uniform(-8, 7)); }), il2});
  // below float's normal range (products of 1e-40) and near its top (|w|^2 of 1e40)
  out.push_back({"tiny", fill([](int, Rng&) { return 1e-20; }), il2});
  out.push_back({"huge", fill([](int, Rng&) { return 1e20; }), il2});
  Case zeros{"zero samples and rows", fill([](int, Rng&) { return 3.0; }), il2};
  zeros.w.row(2).setZero();
  zeros.w.col(7).setZero();
  zeros.w.col(100).setZero();
  out.push_back(zeros);
  return out;
}

TEST(ScanStore, EveryKeyIsWithinTheBoundOfTheExactOne) {
  Rng rng(9);
  for (const Case& c : cases()) {
    const int n = static_cast<int>(c.w.rows());
    const int64_t count = c.w.cols();
    for (ScanPrecision precision : {ScanPrecision::kFloat32, ScanPrecision::kFloat16}) {
      const ScanStore store(c.w, c.inverse_lambda2, precision);
      ASSERT_EQ(store.precision(), precision);
      for (int trial = 0; trial < 4; ++trial) {
        // a query like the samples, or a stored sample itself
        std::vector<double> q(n), q2(n);
        for (int j = 0; j < n; ++j) {
          q[j] = trial == 0 ? c.w(j, 3) : static_cast<double>(c.w(j, rng.integer(0, count - 1))) * rng.uniform(-2, 2);
          q2[j] = q[j] * c.inverse_lambda2[j];
        }
        double norm = 0, scaled = 0;
        for (int j = 0; j < n; ++j) {
          norm += q[j] * q[j];
          scaled += q[j] * q2[j];
        }
        norm = std::sqrt(norm);
        scaled = std::sqrt(scaled);
        for (Isa isa : supported_isas()) {
          testing::ScopedIsa cap(isa);
          const std::string what = c.name + ", " + scan_precision_name(precision) + ", " + isa_label(isa) +
                                   ", trial " + std::to_string(trial);
          // one query, all four metrics, every sample kept
          std::vector<TopK> lists(4, TopK(static_cast<int>(count)));
          store.scan_query(q.data(), q2.data(), 0xF, lists.data());
          // and the batch form: both vectors, each metric once
          std::vector<TopK> batch(4, TopK(static_cast<int>(count)));
          const double* vectors[2] = {q.data(), q2.data()};
          ScanTarget targets[4];
          for (int m = 0; m < 4; ++m) targets[m] = {m % 2, m, &batch[m]};
          store.scan_vectors(vectors, 2, targets, 4, batch.data(), 4);
          // out of float's range the bound promises nothing, and says so
          if (!store.in_range(q.data(), q2.data(), norm, scaled)) {
            EXPECT_EQ(c.name, "huge") << what << ": only the huge data leave float's range";
            continue;
          }
          EXPECT_NE(c.name, "huge") << what;
          for (int m = 0; m < 4; ++m) {
            const double bound = store.key_bound(m, norm, scaled);
            for (const auto* list : {&lists[m], &batch[m]}) {
              ASSERT_EQ(list->size(), count) << what;
              for (const auto& e : list->entries()) {
                const double exact = exact_key(c.w, c.inverse_lambda2, q, m, e.index);
                ASSERT_LE(std::abs(static_cast<double>(e.key) - exact), bound)
                    << what << ", metric " << m << ", sample " << e.index << ": key " << e.key << ", exact " << exact;
              }
            }
          }
        }
      }
    }
  }
}

// the half store holds a sample in n halves and the norms in 3 floats; floats hold
// n + 3 floats
TEST(ScanStore, BytesOfEachPrecision) {
  const Eigen::MatrixXf w = Eigen::MatrixXf::Ones(10, 40);  // 3 blocks of 16
  const Eigen::VectorXd il2 = Eigen::VectorXd::Ones(10);
  EXPECT_EQ(ScanStore(w, il2, ScanPrecision::kFloat32).bytes(), 48 * 13 * 4);
  EXPECT_EQ(ScanStore(w, il2, ScanPrecision::kFloat16).bytes(), 48 * (10 * 2 + 3 * 4));
  EXPECT_EQ(ScanStore(w, il2, ScanPrecision::kAuto).precision(), ScanPrecision::kFloat32);
  EXPECT_EQ(ScanStore::resolve(ScanPrecision::kAuto, 2000000, 10), ScanPrecision::kFloat16);
  EXPECT_EQ(ScanStore::resolve(ScanPrecision::kFloat32, 2000000, 10), ScanPrecision::kFloat32);
}

}  // namespace
}  // namespace mlr::detail
