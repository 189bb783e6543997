// Recognition: find the stored sample most similar to a new input under the
// paper's four metrics, and hand back the command recorded with it.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "mlr/eigenspace.h"
#include "mlr/provenance.h"
#include "mlr/samples.h"

namespace mlr {

namespace detail {
class Projector;
class ScanStore;
}

/// The paper's four similarity measures between a query omega_q and a stored
/// omega_i (n coordinates each; Lambda the singular values):
///   kMsd  |omega_q - omega_i|                     minimise (Euclidean distance)
///   kSmsd |omega_q / Lambda - omega_i / Lambda|   minimise
///   kMncs cos(omega_q, omega_i)                   maximise (0 if either is zero)
///   kSmcs (omega_q / Lambda) . (omega_i / Lambda) maximise
/// Components with Lambda = 0 carry no weight in the scaled metrics.
enum class Metric { kMsd = 0, kSmsd = 1, kMncs = 2, kSmcs = 3 };
inline constexpr int kMetrics = 4;

const char* metric_name(Metric metric);
/// Parses "msd", "smsd", "mncs" or "smcs"; throws std::invalid_argument naming them.
Metric parse_metric(const std::string& name);
/// Whether larger scores are better (kMncs, kSmcs).
bool metric_maximises(Metric metric);

/// How recognize() picks one stored sample from the four metrics' choices.
struct ConsensusRule {
  enum class Kind {
    kVote,    ///< the index most metrics chose; a tie goes to the index of the
              ///< earliest metric in the order msd, smsd, mncs, smcs
    kAgree,   ///< every metric in `metrics` must choose the same index, else none
    kMetric,  ///< what `metric` chose
  };
  Kind kind = Kind::kVote;
  Metric metric = Metric::kMsd;                             ///< for kMetric
  std::vector<Metric> metrics = {Metric::kMsd, Metric::kMncs};  ///< for kAgree

  /// "vote", "agree" (msd and mncs, the seed author's stop rule), "agree:msd,smsd,..."
  /// or a metric name. Throws std::invalid_argument.
  static ConsensusRule parse(const std::string& text);
  std::string to_string() const;
};

/// How the scan stores the samples' coordinates. kFloat16 reads half the bytes per
/// coordinate, which is what a scan of a memory larger than the caches costs; the exact
/// re-rank (from the float coordinates kept beside it) gives the same answers either
/// way. kAuto: float16 once the float store would take 64 MB or more.
enum class ScanPrecision { kAuto = 0, kFloat32 = 1, kFloat16 = 2 };
/// "auto", "float32" or "float16".
const char* scan_precision_name(ScanPrecision precision);
/// Parses those names; throws std::invalid_argument naming them.
ScanPrecision parse_scan_precision(const std::string& name);

struct RecognizerOptions {
  ConsensusRule rule;
  /// novelty above this stops the robot (returns safe_output); infinity disables it.
  double novelty_threshold = 3.0;
  /// The command when no match is accepted; empty means zeros.
  std::vector<float> safe_output;
  /// The scan's storage (changing it rebuilds the scan's copy of the samples).
  ScanPrecision scan_precision = ScanPrecision::kAuto;
};

/// One metric's best stored sample for a query.
struct Match {
  int64_t index = -1;
  float score = 0;
};

/// Why recognize() gave the output it gave.
enum class Reason {
  kMatch,        ///< the rule chose a stored sample: its recorded command
  kNoAgreement,  ///< the rule chose no sample (an "agree" rule whose metrics differ): the safe command
  kNovel,        ///< the query's novelty is above the threshold: the safe command
};
/// "match", "no agreement" or "novel".
const char* reason_name(Reason reason);

/// recognize()'s answer for one query.
struct Recognition {
  std::array<Match, kMetrics> best;  ///< per metric, in the order of Metric
  int64_t consensus = -1;            ///< the chosen stored sample, or -1 for none
  int agreement = 0;                 ///< how many metrics chose `consensus`
  /// The query's distance from the eigenspace divided by the stored samples' own
  /// 99th percentile (NaN if the recognizer was built without those, or if that is
  /// within rounding of zero, 1e-4 of the samples' RMS spread: then the gate is off).
  float novelty = std::numeric_limits<float>::quiet_NaN();
  std::vector<float> output;  ///< the command recorded with `consensus`, or the safe command
  Reason reason = Reason::kMatch;
  Provenance provenance;  ///< of `consensus` (empty when there is none)
};

/// A memory of N stored samples (their eigenspace coordinates, the commands recorded
/// with them and where they came from) and the four-metric search over them.
/// All queries are const and safe to run from several threads at once.
class Recognizer {
 public:
  /// Stores samples given by their coordinates: projections is n x N (one column per
  /// sample: the bytes of a C-order (N, n) array), outputs m x N. residuals (N, or
  /// empty) are the samples' distances from the eigenspace, the reference for novelty.
  /// Throws std::invalid_argument for N = 0, mismatched counts or sizes, or NaN/Inf.
  Recognizer(std::shared_ptr<const Eigenspace> eigenspace, const Eigen::Ref<const Eigen::MatrixXf>& projections,
             const Eigen::Ref<const Eigen::MatrixXf>& outputs, std::vector<Provenance> provenance = {},
             Eigen::VectorXf residuals = {}, RecognizerOptions options = {});

  /// Stores raw samples (d values each), projecting them once.
  template <typename T>
  static Recognizer from_inputs(std::shared_ptr<const Eigenspace> eigenspace, SampleView<T> inputs,
                                const Eigen::Ref<const Eigen::MatrixXf>& outputs,
                                std::vector<Provenance> provenance = {}, RecognizerOptions options = {});

  int64_t size() const noexcept { return count_; }
  int64_t n_components() const noexcept { return dims_; }
  int64_t output_size() const noexcept { return outputs_.rows(); }
  const Eigenspace& eigenspace() const noexcept { return *eigenspace_; }
  std::shared_ptr<const Eigenspace> eigenspace_ptr() const noexcept { return eigenspace_; }
  const RecognizerOptions& options() const noexcept { return options_; }
  void set_options(RecognizerOptions options);
  /// n x N coordinates, m x N outputs, N provenance records.
  const Eigen::MatrixXf& projections() const noexcept { return projections_; }
  const Eigen::MatrixXf& outputs() const noexcept { return outputs_; }
  const std::vector<Provenance>& provenance() const noexcept { return provenance_; }
  const Eigen::VectorXf& residuals() const noexcept { return residuals_; }
  /// The novelty reference: the 99th percentile of the stored residuals (NaN if none,
  /// or if it is within rounding of zero).
  double novelty_reference() const noexcept { return novelty_reference_; }
  /// The precision the scan stores (options().scan_precision with kAuto resolved).
  ScanPrecision scan_storage() const noexcept;
  /// The bytes held for the stored samples: their float coordinates, the scan's copy,
  /// outputs and residuals (provenance not counted).
  int64_t memory_bytes() const noexcept;

  /// Recognises one raw input (d values). Throws std::invalid_argument for a wrong
  /// length or NaN/Inf.
  Recognition recognize(const uint8_t* x, int64_t length) const;
  Recognition recognize(const float* x, int64_t length) const;
  /// Recognises one query given by its coordinates (n values) and, optionally, its
  /// distance from the eigenspace (NaN: unknown, no novelty gate).
  Recognition recognize_projected(const float* omega, int64_t length,
                                  float residual = std::numeric_limits<float>::quiet_NaN()) const;

  /// The coordinates (m x n row-major) and, if residuals is not null, the distances
  /// from the eigenspace of m raw queries, by the projection recognition uses: nu in
  /// a feature-blocked copy, float products summed in double (it agrees with
  /// Eigenspace::project to about 1e-6 relative, and is the same for stored samples
  /// given as inputs and for queries).
  template <typename T>
  void project(SampleView<T> queries, float* omega, float* residuals) const;

  /// The k best stored samples under `metric` for each of m queries given by their
  /// coordinates (omega: m x n row-major); indices and scores are m x k row-major,
  /// best first, ties to the lowest index. Throws std::invalid_argument for k outside
  /// [1, N].
  void search_projected(const float* omega, int64_t m, int k, Metric metric, int64_t* indices,
                        float* scores) const;
  /// The same for raw queries.
  template <typename T>
  void search(SampleView<T> queries, int k, Metric metric, int64_t* indices, float* scores) const;

  /// k-NN commands: the average of the k best samples' outputs, uniformly or with
  /// softmax weights exp(-|score - best| / (temperature * |best|)): the temperature is
  /// relative to the nearest neighbour's score, so a neighbour (1 + T) times as far
  /// as the nearest weighs 1/e of it in any units (when the best score is 0, the
  /// largest gap among the k is the scale). out is m x output_size() row-major.
  ///
  /// kLocalLinear: locally weighted linear regression (Atkeson, Moore and Schaal
  /// 1997). The outputs of the k best samples are fitted as a linear function of their
  /// coordinates minus the query's, each weighted by max(0, 1 - d^2 / d_k^2) + 1e-3 (d
  /// the Euclidean distance in the eigenspace, d_k the k-th one), with a ridge of
  /// `temperature` times the mean weighted squared distance on the slopes (not on the
  /// intercept); the intercept, the fit's value at the query, is the command. It
  /// interpolates a feedback law where copying a neighbour's command copies its
  /// error too.
  enum class Weights { kUniform, kSoftmax, kLocalLinear };
  void predict_projected(const float* omega, int64_t m, int k, Metric metric, Weights weights,
                         double temperature, float* out) const;

  /// The memory index file (a "RECOGIDX" container, docs/file-format.md). The
  /// eigenspace is not in it: load() takes it and checks that it fits.
  void save(const std::string& path) const;
  static Recognizer load(const std::string& path, std::shared_ptr<const Eigenspace> eigenspace);
  std::string serialize() const;
  static Recognizer deserialize(const std::string& bytes, const std::string& name,
                                std::shared_ptr<const Eigenspace> eigenspace);

 private:
  // predict_projected's kLocalLinear fit of each query's k neighbours (indices m x k)
  void local_linear(const float* omega, int64_t m, int k, const int64_t* indices, double ridge, float* out) const;
  Recognition decide(const float* omega, float residual) const;
  void build_index();
  void build_scan();
  // the k best samples for each metric whose bit is set; results[metric], best first
  void search_one(const float* omega, int k, unsigned metrics,
                  std::array<std::vector<Match>, kMetrics>& results) const;
  // up to detail::kMaxScanVectors queries under one metric in one pass over the store
  void search_batch(const float* omega, int64_t m, int k, Metric metric, int64_t* indices, float* scores) const;

  std::shared_ptr<const Eigenspace> eigenspace_;
  int64_t count_ = 0, dims_ = 0;
  Eigen::MatrixXf projections_;  // n x N
  Eigen::MatrixXf outputs_;      // m x N
  std::vector<Provenance> provenance_;
  Eigen::VectorXf residuals_;
  double novelty_reference_ = std::numeric_limits<double>::quiet_NaN();
  RecognizerOptions options_;
  // the scan's copy of the samples (float or half coordinates, blocked, with norms)
  std::shared_ptr<const detail::ScanStore> scan_;
  Eigen::VectorXd inverse_lambda2_;  // 1 / Lambda^2, 0 where Lambda is 0
  std::shared_ptr<const detail::Projector> projector_;  // the queries' fast projection
  uint32_t eigenspace_fingerprint_ = 0;
};

/// A checksum of an eigenspace's mean, components and singular values: what a
/// memory index records so that it is never used with another eigenspace.
uint32_t eigenspace_fingerprint(const Eigenspace& e);

}  // namespace mlr
