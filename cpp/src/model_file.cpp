// The model file: an "EIGSPACE" archive with the arrays of an Eigenspace and two
// JSON texts (metadata, preprocessing). Everything is validated on load; an
// inconsistent file is a FormatError, never a crash.
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "archive.h"
#include "json_text.h"
#include "mlr/eigenspace.h"
#include "mlr/error.h"

namespace mlr {
namespace {

constexpr const char* kKind = "EIGSPACE";

detail::ArchiveWriter writer_for(const Eigenspace& e, const std::string& meta, const std::string& pre) {
  detail::ArchiveWriter w(kKind);
  const uint64_t d = e.n_features(), n = e.n_components();
  w.add_text("meta", meta);
  w.add_text("preprocess", pre);
  w.add("mean", detail::DType::kF32, {d}, e.mean().data());
  w.add("components", detail::DType::kF32, {n, d}, e.components().data());
  w.add("singular_values", detail::DType::kF64, {n}, e.singular_values().data());
  return w;
}

std::string meta_json(const Eigenspace& e) {
  nlohmann::json j = {{"n_samples", e.n_samples()},
                      {"total_variance", e.total_variance()},
                      {"mlr_version", MLR_VERSION}};
  return j.dump();
}

Eigenspace from_reader(const detail::ArchiveReader& r) {
  int64_t n_samples = 0;
  double total = 0;
  try {
    const nlohmann::json meta = detail::parse_json(r.text("meta"));
    n_samples = detail::json_integer<int64_t>(meta.at("n_samples"), "n_samples", 0);
    total = meta.at("total_variance").get<double>();
  } catch (const nlohmann::json::exception& e) {
    r.fail(std::string("bad metadata (") + e.what() + ")");
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("bad metadata (") + e.what() + ")");
  }
  Preprocess preprocess;
  try {
    preprocess = Preprocess::from_json(r.text("preprocess"));
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("bad preprocessing (") + e.what() + ")");
  }
  const auto& mean = r.get("mean", detail::DType::kF32, 1);
  const auto& comps = r.get("components", detail::DType::kF32, 2);
  const auto& sv = r.get("singular_values", detail::DType::kF64, 1);
  const uint64_t d = mean.shape[0], n = comps.shape[0];
  if (comps.shape[1] != d || sv.shape[0] != n) {
    r.fail("inconsistent shapes: mean (" + std::to_string(d) + "), components (" + std::to_string(n) + ", " +
           std::to_string(comps.shape[1]) + "), singular_values (" + std::to_string(sv.shape[0]) + ")");
  }
  if (d == 0 || n == 0) r.fail("an empty model (" + std::to_string(n) + " components of " + std::to_string(d) + " features)");
  Eigen::VectorXf m(d);
  Eigen::MatrixXf c(d, n);
  Eigen::VectorXd s(n);
  std::memcpy(m.data(), mean.data, mean.nbytes);
  std::memcpy(c.data(), comps.data, comps.nbytes);
  std::memcpy(s.data(), sv.data, sv.nbytes);
  try {
    return Eigenspace(std::move(m), std::move(c), std::move(s), n_samples, total, std::move(preprocess));
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("inconsistent model (") + e.what() + ")");
  }
}

}  // namespace

std::string Eigenspace::serialize() const {
  const std::string meta = meta_json(*this), pre = preprocess_.to_json();
  return writer_for(*this, meta, pre).bytes();
}

void Eigenspace::save(const std::string& path) const {
  const std::string meta = meta_json(*this), pre = preprocess_.to_json();
  writer_for(*this, meta, pre).write(path);
}

Eigenspace Eigenspace::deserialize(const std::string& bytes, const std::string& name) {
  return from_reader(detail::ArchiveReader(bytes, name, kKind));
}

Eigenspace Eigenspace::load(const std::string& path) {
  return from_reader(detail::ArchiveReader::open(path, kKind));
}

}  // namespace mlr
