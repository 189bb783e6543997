// The Recognizer: its index of stored samples, the four-metric search (an
// approximate one-pass scan, then an exact re-rank in double with a proven margin),
// the consensus rules and the novelty gate.
#include "mlr/recognizer.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <functional>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "aligned_buffer.h"
#include "crc32c.h"
#include "kernels/scan_kernels.h"
#include "parallel_for.h"
#include "projector.h"
#include "scan_store.h"

namespace mlr {

namespace {

// candidates beyond k that the scan keeps at first: every sample that beats a list's
// worst is an insertion, about (k + kSlack) ln(N / (k + kSlack)) a metric, and on a
// memory of thousands these cost as much as the scan (4 against 16: half the
// insertions, recognition 1.3-1.6 times faster on the soak's 4,004 samples, and none
// of the soak's queries needed a second scan)
constexpr int kSlack = 4;
constexpr int kMaxCandidates = 4096;   // a band of more samples than this is scored whole, exactly
constexpr int kMaxScanK = 256;         // above this, search scores every sample exactly

[[noreturn]] void bad(const std::string& message) { throw std::invalid_argument("Recognizer: " + message); }

template <typename T>
void check_finite(const T* x, int64_t n, const char* what) {
  if constexpr (std::is_floating_point_v<T>) {
    for (int64_t i = 0; i < n; ++i) {
      if (!std::isfinite(x[i])) {
        std::ostringstream msg;
        msg << what << ": expected finite values, got " << x[i] << " at position " << i;
        bad(msg.str());
      }
    }
  }
}

}  // namespace

uint32_t eigenspace_fingerprint(const Eigenspace& e) {
  uint32_t crc = detail::crc32c(e.mean().data(), e.mean().size() * sizeof(float));
  crc = detail::crc32c(e.components().data(), e.components().size() * sizeof(float), crc);
  return detail::crc32c(e.singular_values().data(), e.singular_values().size() * sizeof(double), crc);
}

const char* reason_name(Reason reason) {
  switch (reason) {
    case Reason::kMatch: return "match";
    case Reason::kNoAgreement: return "no agreement";
    case Reason::kNovel: return "novel";
  }
  return "unknown";
}

const char* scan_precision_name(ScanPrecision precision) {
  switch (precision) {
    case ScanPrecision::kAuto: return "auto";
    case ScanPrecision::kFloat32: return "float32";
    case ScanPrecision::kFloat16: return "float16";
  }
  return "unknown";
}

ScanPrecision parse_scan_precision(const std::string& name) {
  for (ScanPrecision p : {ScanPrecision::kAuto, ScanPrecision::kFloat32, ScanPrecision::kFloat16}) {
    if (name == scan_precision_name(p)) return p;
  }
  throw std::invalid_argument("unknown scan precision '" + name + "': expected auto, float32 or float16");
}

const char* metric_name(Metric metric) {
  switch (metric) {
    case Metric::kMsd: return "msd";
    case Metric::kSmsd: return "smsd";
    case Metric::kMncs: return "mncs";
    case Metric::kSmcs: return "smcs";
  }
  return "unknown";
}

Metric parse_metric(const std::string& name) {
  for (int m = 0; m < kMetrics; ++m) {
    if (name == metric_name(static_cast<Metric>(m))) return static_cast<Metric>(m);
  }
  throw std::invalid_argument("unknown metric '" + name + "': expected msd, smsd, mncs or smcs");
}

bool metric_maximises(Metric metric) { return metric == Metric::kMncs || metric == Metric::kSmcs; }

ConsensusRule ConsensusRule::parse(const std::string& text) {
  ConsensusRule rule;
  if (text == "vote") return rule;
  if (text == "agree") {
    rule.kind = Kind::kAgree;
    return rule;
  }
  if (text.rfind("agree:", 0) == 0) {
    rule.kind = Kind::kAgree;
    rule.metrics.clear();
    std::stringstream names(text.substr(6));
    std::string name;
    while (std::getline(names, name, ',')) rule.metrics.push_back(parse_metric(name));
    if (rule.metrics.empty()) throw std::invalid_argument("rule 'agree:' needs at least one metric");
    return rule;
  }
  try {
    rule.kind = Kind::kMetric;
    rule.metric = parse_metric(text);
    return rule;
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("unknown rule '" + text +
                                "': expected vote, agree, agree:METRIC,... or a metric (msd, smsd, mncs, smcs)");
  }
}

std::string ConsensusRule::to_string() const {
  switch (kind) {
    case Kind::kVote: return "vote";
    case Kind::kMetric: return metric_name(metric);
    case Kind::kAgree: {
      std::string out = "agree:";
      for (size_t i = 0; i < metrics.size(); ++i) {
        if (i > 0) out.push_back(',');
        out.append(metric_name(metrics[i]));
      }
      return out;
    }
  }
  return "vote";
}

Recognizer::Recognizer(std::shared_ptr<const Eigenspace> eigenspace,
                       const Eigen::Ref<const Eigen::MatrixXf>& projections,
                       const Eigen::Ref<const Eigen::MatrixXf>& outputs, std::vector<Provenance> provenance,
                       Eigen::VectorXf residuals, RecognizerOptions options)
    : eigenspace_(std::move(eigenspace)),
      count_(projections.cols()),
      dims_(projections.rows()),
      projections_(projections),
      outputs_(outputs),
      provenance_(std::move(provenance)),
      residuals_(std::move(residuals)) {
  if (!eigenspace_) bad("expected an eigenspace, got none");
  if (count_ == 0) bad("expected at least 1 stored sample, got an empty memory");
  if (dims_ != eigenspace_->n_components()) {
    bad("expected projections of " + std::to_string(eigenspace_->n_components()) + " components, got " +
        std::to_string(dims_));
  }
  if (outputs_.cols() != count_) {
    bad("expected one output per stored sample (" + std::to_string(count_) + "), got " +
        std::to_string(outputs_.cols()));
  }
  if (outputs_.rows() == 0) bad("expected outputs of at least 1 value per sample, got 0");
  if (!provenance_.empty() && static_cast<int64_t>(provenance_.size()) != count_) {
    bad("expected one provenance record per stored sample (" + std::to_string(count_) + "), got " +
        std::to_string(provenance_.size()));
  }
  if (residuals_.size() != 0 && residuals_.size() != count_) {
    bad("expected one residual per stored sample (" + std::to_string(count_) + "), got " +
        std::to_string(residuals_.size()));
  }
  check_finite(projections_.data(), projections_.size(), "projections");
  check_finite(outputs_.data(), outputs_.size(), "outputs");
  check_finite(residuals_.data(), residuals_.size(), "residuals");
  set_options(std::move(options));
  build_index();
}

void Recognizer::set_options(RecognizerOptions options) {
  if (!options.safe_output.empty() && static_cast<int64_t>(options.safe_output.size()) != outputs_.rows()) {
    bad("expected a safe output of " + std::to_string(outputs_.rows()) + " values, got " +
        std::to_string(options.safe_output.size()));
  }
  for (float v : options.safe_output) {
    if (!std::isfinite(v)) bad("expected a finite safe output, got " + std::to_string(v));
  }
  if (std::isnan(options.novelty_threshold) || options.novelty_threshold < 0) {
    bad("expected a novelty threshold >= 0 (infinity disables it), got " +
        std::to_string(options.novelty_threshold));
  }
  if (options.rule.kind == ConsensusRule::Kind::kAgree && options.rule.metrics.empty()) {
    bad("the 'agree' rule needs at least one metric");
  }
  const bool rebuild = scan_ && options.scan_precision != options_.scan_precision;
  options_ = std::move(options);
  if (rebuild) build_scan();
}

void Recognizer::build_scan() {
  scan_ = std::make_shared<detail::ScanStore>(projections_, inverse_lambda2_, options_.scan_precision);
}

ScanPrecision Recognizer::scan_storage() const noexcept { return scan_->precision(); }

int64_t Recognizer::memory_bytes() const noexcept {
  return scan_->bytes() + static_cast<int64_t>((projections_.size() + outputs_.size() + residuals_.size()) * sizeof(float));
}

void Recognizer::build_index() {
  const int n = static_cast<int>(dims_);
  const Eigen::VectorXd& lambda = eigenspace_->singular_values();
  inverse_lambda2_.resize(n);
  for (int j = 0; j < n; ++j) inverse_lambda2_[j] = lambda[j] > 0 ? 1.0 / (lambda[j] * lambda[j]) : 0.0;
  eigenspace_fingerprint_ = eigenspace_fingerprint(*eigenspace_);
  projector_ = std::make_shared<detail::Projector>(*eigenspace_);
  build_scan();
  if (residuals_.size() == count_) {
    std::vector<float> sorted(residuals_.data(), residuals_.data() + count_);
    const size_t at = static_cast<size_t>(std::ceil(0.99 * static_cast<double>(count_))) - 1;
    std::nth_element(sorted.begin(), sorted.begin() + at, sorted.end());
    novelty_reference_ = sorted[at];
    // residuals within rounding of zero (an eigenspace that holds the samples whole, as
    // for a few standardised state values) are no reference: the gate is off
    const double spread = std::sqrt(eigenspace_->total_variance() / static_cast<double>(eigenspace_->n_samples()));
    if (novelty_reference_ <= 1e-4 * spread) novelty_reference_ = std::numeric_limits<double>::quiet_NaN();
  }
}

template <typename T>
Recognizer Recognizer::from_inputs(std::shared_ptr<const Eigenspace> eigenspace, SampleView<T> inputs,
                                   const Eigen::Ref<const Eigen::MatrixXf>& outputs,
                                   std::vector<Provenance> provenance, RecognizerOptions options) {
  if (!eigenspace) bad("expected an eigenspace, got none");
  if (inputs.samples == 0) bad("expected at least 1 stored sample, got an empty memory");
  if (inputs.features != eigenspace->n_features()) {
    bad("expected inputs of " + std::to_string(eigenspace->n_features()) + " features, got " +
        std::to_string(inputs.features));
  }
  if (outputs.cols() != inputs.samples) {
    bad("expected one output per input (" + std::to_string(inputs.samples) + "), got " +
        std::to_string(outputs.cols()));
  }
  for (int64_t j = 0; j < inputs.samples; ++j) check_finite(inputs.sample(j), inputs.features, "inputs");
  // the same projection as the queries' (see projector.h), so that both sides agree
  Eigen::MatrixXf projections(eigenspace->n_components(), inputs.samples);
  Eigen::VectorXf residuals(inputs.samples);
  detail::Projector(*eigenspace).project(inputs, projections.data(), residuals.data());
  return Recognizer(std::move(eigenspace), projections, outputs, std::move(provenance), std::move(residuals),
                    std::move(options));
}

template Recognizer Recognizer::from_inputs(std::shared_ptr<const Eigenspace>, SampleView<uint8_t>,
                                            const Eigen::Ref<const Eigen::MatrixXf>&, std::vector<Provenance>,
                                            RecognizerOptions);
template Recognizer Recognizer::from_inputs(std::shared_ptr<const Eigenspace>, SampleView<float>,
                                            const Eigen::Ref<const Eigen::MatrixXf>&, std::vector<Provenance>,
                                            RecognizerOptions);

namespace {

// Everything the search needs about one query, in double.
struct Query {
  std::vector<double> q, q2;  // omega and omega / Lambda^2
  double norm = 0, scaled_norm = 0;  // |omega|, |omega / Lambda|
};

Query make_query(const float* omega, int n, const Eigen::VectorXd& inverse_lambda2) {
  Query query;
  query.q.resize(n);
  query.q2.resize(n);
  double n2 = 0, s2 = 0;
  for (int j = 0; j < n; ++j) {
    query.q[j] = omega[j];
    query.q2[j] = omega[j] * inverse_lambda2[j];
    n2 += query.q[j] * query.q[j];
    s2 += query.q[j] * query.q2[j];
  }
  query.norm = std::sqrt(n2);
  query.scaled_norm = std::sqrt(s2);
  return query;
}

}  // namespace

// The exact score of stored sample i, in double, as the oracle defines it.
static double exact_score(Metric metric, const Query& query, const Eigen::MatrixXf& projections,
                          const Eigen::VectorXd& inverse_lambda2, int64_t i) {
  const int64_t n = projections.rows();
  const float* w = projections.data() + i * n;
  double sum = 0, norm2 = 0;
  switch (metric) {
    case Metric::kMsd:
      for (int64_t j = 0; j < n; ++j) sum += (query.q[j] - w[j]) * (query.q[j] - w[j]);
      return std::sqrt(sum);
    case Metric::kSmsd:
      for (int64_t j = 0; j < n; ++j) sum += (query.q[j] - w[j]) * (query.q[j] - w[j]) * inverse_lambda2[j];
      return std::sqrt(sum);
    case Metric::kMncs:
      for (int64_t j = 0; j < n; ++j) {
        sum += query.q[j] * w[j];
        norm2 += static_cast<double>(w[j]) * w[j];
      }
      return (norm2 > 0 && query.norm > 0) ? sum / (std::sqrt(norm2) * query.norm) : 0.0;
    case Metric::kSmcs:
      for (int64_t j = 0; j < n; ++j) sum += query.q2[j] * w[j];
      return sum;
  }
  return 0;
}

namespace {

using Scored = std::vector<std::pair<double, int64_t>>;

// Sorts (score, index) best first, ties to the lowest index.
void sort_matches(Scored& v, bool maximise) {
  std::sort(v.begin(), v.end(), [maximise](const auto& a, const auto& b) {
    if (a.first != b.first) return maximise ? a.first > b.first : a.first < b.first;
    return a.second < b.second;
  });
}

// An exact score in the scan's key terms (see ScanFunction): the key less the
// query's constant part.
double key_of(Metric metric, double score, const Query& query) {
  switch (metric) {
    case Metric::kMsd: return score * score - query.norm * query.norm;
    case Metric::kSmsd: return score * score - query.scaled_norm * query.scaled_norm;
    case Metric::kMncs: return -score * query.norm;
    case Metric::kSmcs: return -score;
  }
  return 0;
}

// Every stored sample scored exactly; the k best, sorted.
void score_all(Metric metric, const Query& query, int k, const Eigen::MatrixXf& projections,
               const Eigen::VectorXd& inverse_lambda2, Scored& exact) {
  const int64_t count = projections.cols();
  exact.clear();
  exact.reserve(count);
  for (int64_t i = 0; i < count; ++i) exact.emplace_back(exact_score(metric, query, projections, inverse_lambda2, i), i);
  const bool maximise = metric_maximises(metric);
  std::partial_sort(exact.begin(), exact.begin() + k, exact.end(), [maximise](const auto& a, const auto& b) {
    if (a.first != b.first) return maximise ? a.first > b.first : a.first < b.first;
    return a.second < b.second;
  });
}

}  // namespace

// The scan's candidates scored exactly, into `exact` (sorted); true when that proves
// the k best: a sample left out had a scan key at or above the list's worst(), so it
// could only beat the k-th if that key came within the scan's rounding bound (twice:
// both keys round) of the k-th exact key.
// `provable`: the query is ScanStore::in_range (else the bound does not hold).
static bool rerank(Metric metric, const Query& query, bool provable, int k, const detail::TopK& list,
                   const Eigen::MatrixXf& projections, const Eigen::VectorXd& inverse_lambda2,
                   const detail::ScanStore& store, Scored& exact) {
  exact.clear();
  for (const auto& e : list.entries()) {
    exact.emplace_back(exact_score(metric, query, projections, inverse_lambda2, e.index), e.index);
  }
  sort_matches(exact, metric_maximises(metric));
  const double edge = list.worst();
  if (list.size() == projections.cols() || (edge == std::numeric_limits<double>::infinity() && list.size() >= k)) {
    return true;  // every sample is in it, or every one left out had an infinite key: none (the list is not full)
  }
  // keys out of float's range (an overflowed or NaN one is kept as +infinity) prove nothing
  if (!provable || !std::isfinite(edge) || list.size() < k) return false;
  const double kth_key = key_of(metric, exact[k - 1].first, query);
  const double bound = store.key_bound(static_cast<int>(metric), query.norm, query.scaled_norm);
  return edge - 2 * bound > kth_key;
}

// The ceiling for a second scan of a metric whose first list did not prove the k best:
// the least float whose key, less the rounding bound twice, is still above the k-th
// exact key found, so that the second list's worst() proves it; infinity when the keys
// leave float's range.
static float band_ceiling(Metric metric, const Query& query, int k, const Scored& exact,
                          const detail::ScanStore& store) {
  const double kth_key = key_of(metric, exact[k - 1].first, query);
  const double bound = store.key_bound(static_cast<int>(metric), query.norm, query.scaled_norm);
  const double top = kth_key + 2 * bound;
  if (!std::isfinite(top) || std::fabs(top) > 0x1p100) return std::numeric_limits<float>::infinity();
  float ceiling = static_cast<float>(top);
  while (!(static_cast<double>(ceiling) - 2 * bound > kth_key)) {
    ceiling = std::nextafter(ceiling, std::numeric_limits<float>::infinity());
  }
  return ceiling;
}

void Recognizer::search_one(const float* omega, int k, unsigned metrics,
                            std::array<std::vector<Match>, kMetrics>& results) const {
  const Query query = make_query(omega, static_cast<int>(dims_), inverse_lambda2_);
  std::array<Scored, kMetrics> exact;
  // each metric's scan keeps k + kSlack candidates; a list that does not prove the k
  // best (near ties) is scanned again for every sample of the band that could still
  // win, up to kMaxCandidates of them; past that, for large k, and for a query whose
  // keys leave float's range (the scan's lists would prove nothing), every sample is
  // scored exactly
  const bool provable = scan_->in_range(query.q.data(), query.q2.data(), query.norm, query.scaled_norm);
  unsigned pending = k <= kMaxScanK && provable ? metrics : 0u, score_every = metrics & ~pending;
  std::array<float, kMetrics> ceilings;
  ceilings.fill(std::numeric_limits<float>::infinity());
  for (int pass = 0; pass < 2 && pending != 0; ++pass) {
    const int c = static_cast<int>(std::min<int64_t>(count_, pass == 0 ? k + kSlack : kMaxCandidates));
    std::array<detail::TopK, kMetrics> lists = {detail::TopK(c, ceilings[0]), detail::TopK(c, ceilings[1]),
                                                detail::TopK(c, ceilings[2]), detail::TopK(c, ceilings[3])};
    scan_->scan_query(query.q.data(), query.q2.data(), pending, lists.data());
    unsigned unproven = 0;
    for (int m = 0; m < kMetrics; ++m) {
      if (!(pending & (1u << m))) continue;
      const Metric metric = static_cast<Metric>(m);
      if (rerank(metric, query, provable, k, lists[m], projections_, inverse_lambda2_, *scan_, exact[m])) continue;
      unproven |= 1u << m;
      if (pass == 0 && static_cast<int>(exact[m].size()) >= k) {
        ceilings[m] = band_ceiling(metric, query, k, exact[m], *scan_);
      }
      if (ceilings[m] == std::numeric_limits<float>::infinity()) score_every |= 1u << m;  // no band to scan
    }
    pending = unproven & ~score_every;
    if (pass == 1) score_every |= pending;
  }
  for (int m = 0; m < kMetrics; ++m) {
    if (score_every & (1u << m)) score_all(static_cast<Metric>(m), query, k, projections_, inverse_lambda2_, exact[m]);
  }
  for (int m = 0; m < kMetrics; ++m) {
    if (!(metrics & (1u << m))) continue;
    results[m].clear();
    for (int i = 0; i < k; ++i) results[m].push_back(Match{exact[m][i].second, static_cast<float>(exact[m][i].first)});
  }
}

void Recognizer::search_batch(const float* omega, int64_t m, int k, Metric metric, int64_t* indices,
                              float* scores) const {
  const int n = static_cast<int>(dims_);
  const bool scaled = metric == Metric::kSmsd || metric == Metric::kSmcs;  // their dot product is with omega / Lambda^2
  const int capacity = static_cast<int>(std::min<int64_t>(count_, k + kSlack));
  std::vector<Query> queries;
  std::vector<detail::TopK> lists(m, detail::TopK(capacity));
  const double* vectors[detail::kMaxScanVectors];
  detail::ScanTarget targets[detail::kMaxScanVectors];
  for (int64_t v = 0; v < m; ++v) queries.push_back(make_query(omega + v * n, n, inverse_lambda2_));
  for (int64_t v = 0; v < m; ++v) {
    vectors[v] = scaled ? queries[v].q2.data() : queries[v].q.data();
    targets[v] = detail::ScanTarget{static_cast<int>(v), static_cast<int>(metric), &lists[v]};
  }
  scan_->scan_vectors(vectors, static_cast<int>(m), targets, static_cast<int>(m), lists.data(), static_cast<int>(m));
  Scored exact;
  std::array<std::vector<Match>, kMetrics> results;
  for (int64_t v = 0; v < m; ++v) {
    const Query& query = queries[v];
    const bool provable = scan_->in_range(query.q.data(), query.q2.data(), query.norm, query.scaled_norm);
    if (rerank(metric, query, provable, k, lists[v], projections_, inverse_lambda2_, *scan_, exact)) {
      for (int i = 0; i < k; ++i) {
        indices[v * k + i] = exact[i].second;
        scores[v * k + i] = static_cast<float>(exact[i].first);
      }
    } else {  // near ties: this query alone, with its wider lists
      search_one(omega + v * n, k, 1u << static_cast<int>(metric), results);
      for (int i = 0; i < k; ++i) {
        indices[v * k + i] = results[static_cast<int>(metric)][i].index;
        scores[v * k + i] = results[static_cast<int>(metric)][i].score;
      }
    }
  }
}

Recognition Recognizer::decide(const float* omega, float residual) const {
  std::array<std::vector<Match>, kMetrics> results;
  search_one(omega, 1, 0xF, results);
  Recognition out;
  for (int m = 0; m < kMetrics; ++m) out.best[m] = results[m][0];
  const ConsensusRule& rule = options_.rule;
  switch (rule.kind) {
    case ConsensusRule::Kind::kVote: {
      // most votes; a tie goes to the index of the earliest metric
      int best_votes = 0;
      for (int m = 0; m < kMetrics; ++m) {
        int votes = 0;
        for (int o = 0; o < kMetrics; ++o) votes += out.best[o].index == out.best[m].index;
        if (votes > best_votes) {
          best_votes = votes;
          out.consensus = out.best[m].index;
        }
      }
      break;
    }
    case ConsensusRule::Kind::kAgree: {
      out.consensus = out.best[static_cast<int>(rule.metrics[0])].index;
      for (Metric m : rule.metrics) {
        if (out.best[static_cast<int>(m)].index != out.consensus) out.consensus = -1;
      }
      break;
    }
    case ConsensusRule::Kind::kMetric: out.consensus = out.best[static_cast<int>(rule.metric)].index; break;
  }
  if (out.consensus >= 0) {
    for (int m = 0; m < kMetrics; ++m) out.agreement += out.best[m].index == out.consensus;
  }
  if (!std::isnan(residual) && std::isfinite(novelty_reference_) && novelty_reference_ > 0) {
    out.novelty = static_cast<float>(residual / novelty_reference_);
  }
  const bool novel = !std::isnan(out.novelty) && out.novelty > options_.novelty_threshold;
  if (out.consensus < 0) {
    out.reason = Reason::kNoAgreement;
  } else if (novel) {
    out.reason = Reason::kNovel;
  } else {
    out.reason = Reason::kMatch;
  }
  if (out.reason == Reason::kMatch) {
    const float* o = outputs_.data() + out.consensus * outputs_.rows();
    out.output.assign(o, o + outputs_.rows());
  } else if (!options_.safe_output.empty()) {
    out.output = options_.safe_output;
  } else {
    out.output.assign(outputs_.rows(), 0.0f);
  }
  if (out.consensus >= 0 && !provenance_.empty()) out.provenance = provenance_[out.consensus];
  return out;
}

Recognition Recognizer::recognize_projected(const float* omega, int64_t length, float residual) const {
  if (length != dims_) {
    bad("expected a query of " + std::to_string(dims_) + " coordinates, got " + std::to_string(length));
  }
  check_finite(omega, length, "query");
  return decide(omega, residual);
}

template <typename T>
static Recognition recognize_raw(const Recognizer& r, const detail::Projector& projector, const T* x,
                                 int64_t length, const std::function<Recognition(const float*, float)>& decide) {
  if (length != projector.n_features()) {
    throw std::invalid_argument("Recognizer: expected a query of " + std::to_string(projector.n_features()) +
                                " values, got " + std::to_string(length));
  }
  check_finite(x, length, "query");
  std::vector<float> omega(r.n_components());
  float residual = 0;
  projector.project(x, omega.data(), &residual);
  for (float w : omega) {
    if (!std::isfinite(w)) {
      throw std::invalid_argument("Recognizer: the query's values are too large: its coordinates overflow float");
    }
  }
  return decide(omega.data(), residual);
}

Recognition Recognizer::recognize(const uint8_t* x, int64_t length) const {
  return recognize_raw<uint8_t>(*this, *projector_, x, length, [this](const float* o, float res) { return decide(o, res); });
}

Recognition Recognizer::recognize(const float* x, int64_t length) const {
  return recognize_raw<float>(*this, *projector_, x, length, [this](const float* o, float res) { return decide(o, res); });
}

void Recognizer::search_projected(const float* omega, int64_t m, int k, Metric metric, int64_t* indices,
                                  float* scores) const {
  if (k < 1 || k > count_) {
    bad("expected k in [1, " + std::to_string(count_) + "] (the stored samples), got " + std::to_string(k));
  }
  check_finite(omega, m * dims_, "queries");
  const unsigned bit = 1u << static_cast<int>(metric);
  if (k > kMaxScanK) {  // every sample scored for each query: split the queries over the threads
    detail::parallel_for(m, 1, [&](int64_t begin, int64_t end, int) {
      std::array<std::vector<Match>, kMetrics> results;
      for (int64_t q = begin; q < end; ++q) {
        search_one(omega + q * dims_, k, bit, results);
        for (int i = 0; i < k; ++i) {
          indices[q * k + i] = results[static_cast<int>(metric)][i].index;
          scores[q * k + i] = results[static_cast<int>(metric)][i].score;
        }
      }
    });
    return;
  }
  // batches of queries share a pass over the store; with fewer batches than threads
  // each batch's scan splits the store over the threads instead
  const int64_t batches = (m + detail::kMaxScanVectors - 1) / detail::kMaxScanVectors;
  const auto run = [&](int64_t begin, int64_t end, int) {
    for (int64_t b = begin; b < end; ++b) {
      const int64_t first = b * detail::kMaxScanVectors, size = std::min<int64_t>(detail::kMaxScanVectors, m - first);
      search_batch(omega + first * dims_, size, k, metric, indices + first * k, scores + first * k);
    }
  };
  if (batches >= detail::team_size()) {
    detail::parallel_for(batches, 1, run);
  } else {
    run(0, batches, 0);
  }
}

template <typename T>
void Recognizer::search(SampleView<T> queries, int k, Metric metric, int64_t* indices, float* scores) const {
  if (queries.features != eigenspace_->n_features()) {
    bad("expected queries of " + std::to_string(eigenspace_->n_features()) + " values, got " +
        std::to_string(queries.features));
  }
  for (int64_t j = 0; j < queries.samples; ++j) check_finite(queries.sample(j), queries.features, "queries");
  std::vector<float> omega(queries.samples * dims_);
  projector_->project(queries, omega.data(), nullptr);
  search_projected(omega.data(), queries.samples, k, metric, indices, scores);
}

template void Recognizer::search(SampleView<uint8_t>, int, Metric, int64_t*, float*) const;

template <typename T>
void Recognizer::project(SampleView<T> queries, float* omega, float* residuals) const {
  if (queries.features != eigenspace_->n_features()) {
    bad("expected queries of " + std::to_string(eigenspace_->n_features()) + " values, got " +
        std::to_string(queries.features));
  }
  for (int64_t j = 0; j < queries.samples; ++j) check_finite(queries.sample(j), queries.features, "queries");
  projector_->project(queries, omega, residuals);
}

template void Recognizer::project(SampleView<uint8_t>, float*, float*) const;
template void Recognizer::project(SampleView<float>, float*, float*) const;
template void Recognizer::search(SampleView<float>, int, Metric, int64_t*, float*) const;

void Recognizer::predict_projected(const float* omega, int64_t m, int k, Metric metric, Weights weights,
                                   double temperature, float* out) const {
  if (k < 1 || k > count_) {
    bad("expected k in [1, " + std::to_string(count_) + "] (the stored samples), got " + std::to_string(k));
  }
  if (weights == Weights::kSoftmax && !(temperature > 0 && std::isfinite(temperature))) {
    bad("expected a softmax temperature > 0, got " + std::to_string(temperature));
  }
  if (weights == Weights::kLocalLinear && !(temperature > 0 && std::isfinite(temperature))) {
    bad("expected a local linear ridge > 0, got " + std::to_string(temperature));
  }
  std::vector<int64_t> indices(m * k);
  std::vector<float> scores(m * k);
  search_projected(omega, m, k, metric, indices.data(), scores.data());
  const int64_t out_dim = outputs_.rows();
  if (weights == Weights::kLocalLinear) {
    local_linear(omega, m, k, indices.data(), temperature, out);
    return;
  }
  for (int64_t q = 0; q < m; ++q) {
    std::vector<double> w(k, 1.0);
    if (weights == Weights::kSoftmax) {
      // relative to the data's scale: exp(-|score - best| / (T |best|)), so that a
      // neighbour (1 + T) times as far as the nearest gets weight 1/e whatever the
      // units; the best neighbour has weight 1, so nothing overflows
      const double best = scores[q * k];
      double scale = std::abs(best);
      if (!(scale > 0)) {
        for (int i = 0; i < k; ++i) scale = std::max(scale, std::abs(scores[q * k + i] - best));
      }
      if (!(scale > 0)) scale = 1;
      for (int i = 0; i < k; ++i) {
        const double s = scores[q * k + i];
        w[i] = std::exp(-std::abs(s - best) / (temperature * scale));
      }
    }
    double total = 0;
    for (double v : w) total += v;
    for (int64_t c = 0; c < out_dim; ++c) {
      double sum = 0;
      for (int i = 0; i < k; ++i) sum += w[i] * outputs_(c, indices[q * k + i]);
      out[q * out_dim + c] = static_cast<float>(sum / total);
    }
  }
}

void Recognizer::local_linear(const float* omega, int64_t m, int k, const int64_t* indices, double ridge,
                              float* out) const {
  const int64_t n = projections_.rows(), out_dim = outputs_.rows();
  Eigen::MatrixXd X(k, n + 1), Y(k, out_dim);
  for (int64_t q = 0; q < m; ++q) {
    const Eigen::Map<const Eigen::VectorXf> query(omega + q * n, n);
    Eigen::VectorXd d2(k);
    for (int i = 0; i < k; ++i) {
      const int64_t j = indices[q * k + i];
      X.row(i).head(n) = (projections_.col(j) - query).cast<double>().transpose();
      X(i, n) = 1.0;
      d2[i] = X.row(i).head(n).squaredNorm();
      Y.row(i) = outputs_.col(j).cast<double>().transpose();
    }
    const double widest = d2.maxCoeff() > 0 ? d2.maxCoeff() : 1.0;
    const Eigen::VectorXd w = ((1.0 - d2.array() / widest).max(0.0) + 1e-3).matrix();
    const Eigen::MatrixXd WX = w.asDiagonal() * X, WY = w.asDiagonal() * Y;
    Eigen::MatrixXd A = WX.transpose() * WX;
    const double scale = WX.leftCols(n).squaredNorm() / k;
    A.diagonal().head(n).array() += ridge * (scale > 0 ? scale : 1.0);
    A(n, n) += 1e-12;
    const Eigen::MatrixXd beta = A.ldlt().solve(WX.transpose() * WY);
    for (int64_t c = 0; c < out_dim; ++c) {
      const double v = beta(n, c);
      // a degenerate fit falls back to the weighted mean of the neighbours
      out[q * out_dim + c] = static_cast<float>(std::isfinite(v) ? v : (w.transpose() * Y.col(c))(0) / w.sum());
    }
  }
}

}  // namespace mlr
