// Watch (see watch.h): the stored values of the watched channels, their references,
// the judgement of a query against its match, and the "MLRWATCH" archive.
#include "mlr/watch.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "archive.h"
#include "json_text.h"

namespace mlr {
namespace {

constexpr const char* kKind = "MLRWATCH";

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("Watch: " + what); }

}  // namespace

Watch::Watch(std::vector<Channel> channels, Eigen::MatrixXf values, Eigen::VectorXf reference, double threshold,
             int steps, double clearance)
    : channels_(std::move(channels)), values_(std::move(values)), reference_(std::move(reference)),
      threshold_(threshold), steps_(steps), clearance_(clearance) {
  if (channels_.empty()) bad("expected at least one channel to watch, got none");
  std::set<std::string> names;
  int64_t k = 0;
  for (const Channel& c : channels_) {
    if (c.name.empty()) bad("expected a name for every watched channel");
    if (!names.insert(c.name).second) bad("channel '" + c.name + "' is named twice");
    if (c.size < 1) bad("channel '" + c.name + "': expected at least 1 value, got " + std::to_string(c.size));
    k += c.size;
  }
  if (values_.rows() != k) {
    bad("expected " + std::to_string(k) + " values per stored sample (the channels' sizes), got " +
        std::to_string(values_.rows()));
  }
  if (values_.cols() < 1) bad("expected at least one stored sample, got none");
  if (!values_.allFinite()) bad("the stored values must be finite");
  if (reference_.size() != k) {
    bad("expected " + std::to_string(k) + " reference values, got " + std::to_string(reference_.size()));
  }
  for (int64_t i = 0; i < k; ++i) {
    if (!(std::isfinite(reference_[i]) && reference_[i] > 0)) {
      bad("expected positive finite references, got " + std::to_string(reference_[i]) + " for " + value_name(i));
    }
  }
  if (!(threshold_ > 0)) bad("expected a threshold > 0 (infinity: never alarms), got " + std::to_string(threshold_));
  if (steps_ < 1 || steps_ > 1000) bad("expected steps in [1, 1000], got " + std::to_string(steps_));
  if (std::isnan(clearance_)) bad("expected a clearance (infinity: stop wherever), got NaN");
}

std::string Watch::value_name(int64_t k) const {
  for (const Channel& c : channels_) {
    if (k < c.size) return c.name + "[" + std::to_string(k) + "]";
    k -= c.size;
  }
  return "?";
}

Watch::Verdict Watch::judge(const Sample& sample, int64_t match) const {
  if (match < 0 || match >= size()) {
    bad("expected a stored sample in [0, " + std::to_string(size()) + "), got " + std::to_string(match));
  }
  Verdict v;
  int64_t k = 0;
  for (const Channel& c : channels_) {
    const ChannelView* view = sample.find(c.name);
    if (view == nullptr) bad("the sample has no channel '" + c.name + "' to watch (it has " + sample.names() + ")");
    if (view->image || view->size() != c.size) {
      bad("channel '" + c.name + "': expected " + std::to_string(c.size) + " values, got " + view->describe());
    }
    for (int64_t j = 0; j < c.size; ++j, ++k) {
      const double x = view->value(j);
      if (!std::isfinite(x)) bad("channel '" + c.name + "': expected finite values, got " + std::to_string(x));
      const float d = static_cast<float>(std::abs(x - values_(k, match)) / reference_[k]);
      if (d > v.discrepancy || v.value < 0) {
        v.discrepancy = d;
        v.value = k;
        v.reading = static_cast<float>(x);
      }
    }
  }
  return v;
}

std::string Watch::serialize() const {
  nlohmann::json channels = nlohmann::json::array();
  for (const Channel& c : channels_) channels.push_back({{"name", c.name}, {"size", c.size}});
  const nlohmann::json meta = {{"channels", channels},
                               {"threshold", std::isinf(threshold_) ? nlohmann::json("inf") : nlohmann::json(threshold_)},
                               {"steps", steps_},
                               {"clearance", std::isinf(clearance_) ? nlohmann::json(clearance_ > 0 ? "inf" : "-inf")
                                                                    : nlohmann::json(clearance_)},
                               {"n_samples", size()}};
  detail::ArchiveWriter w(kKind);
  w.add_text("meta", meta.dump());
  w.add("values", detail::DType::kF32, {static_cast<uint64_t>(size()), static_cast<uint64_t>(values_.rows())},
        values_.data());
  w.add("reference", detail::DType::kF32, {static_cast<uint64_t>(reference_.size())}, reference_.data());
  return w.bytes();
}

Watch Watch::deserialize(const std::string& bytes, const std::string& name) {
  const detail::ArchiveReader r(bytes, name, kKind);
  std::vector<Channel> channels;
  double threshold = 0;
  int steps = 1;
  double clearance = std::numeric_limits<double>::infinity();  // files before the clearance: stop wherever
  try {
    const nlohmann::json meta = detail::parse_json(r.text("meta"), 1 << 20, 4);
    for (const auto& c : meta.at("channels")) channels.push_back({c.at("name").get<std::string>(), c.at("size").get<int64_t>()});
    const auto& t = meta.at("threshold");
    threshold = t.is_string() && t.get<std::string>() == "inf" ? std::numeric_limits<double>::infinity()
                                                                 : t.get<double>();
    steps = meta.value("steps", 1);
    if (meta.contains("clearance")) {
      const auto& c = meta.at("clearance");
      clearance = !c.is_string() ? c.get<double>()
                  : c.get<std::string>() == "inf" ? std::numeric_limits<double>::infinity()
                  : c.get<std::string>() == "-inf" ? -std::numeric_limits<double>::infinity()
                  : throw std::invalid_argument("clearance '" + c.get<std::string>() + "' is not a number");
    }
  } catch (const nlohmann::json::exception& e) {
    r.fail(std::string("bad watch metadata (") + e.what() + ")");
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("bad watch metadata (") + e.what() + ")");
  }
  const auto& v = r.get("values", detail::DType::kF32, 2);
  const auto& ref = r.get("reference", detail::DType::kF32, 1);
  const int64_t n = static_cast<int64_t>(v.shape[0]), k = static_cast<int64_t>(v.shape[1]);
  if (static_cast<int64_t>(ref.shape[0]) != k) {
    r.fail("inconsistent shapes: values (" + std::to_string(n) + ", " + std::to_string(k) + "), reference (" +
           std::to_string(ref.shape[0]) + ")");
  }
  Eigen::MatrixXf values(k, n);
  Eigen::VectorXf reference(k);
  std::memcpy(values.data(), v.data, v.nbytes);
  std::memcpy(reference.data(), ref.data, ref.nbytes);
  try {
    return Watch(std::move(channels), std::move(values), std::move(reference), threshold, steps,
                 clearance);
  } catch (const std::invalid_argument& e) {
    r.fail(e.what());
  }
}

}  // namespace mlr
