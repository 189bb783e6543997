// The memory index file: a "RECOGIDX" container with the stored samples'
// projections, outputs, residuals and provenance, the options, and the fingerprint of
// the eigenspace it belongs to. Validated on load like the model file.
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "archive.h"
#include "json_text.h"
#include "mlr/error.h"
#include "mlr/recognizer.h"

namespace mlr {
namespace {

constexpr const char* kKind = "RECOGIDX";

nlohmann::json options_json(const RecognizerOptions& o) {
  nlohmann::json j = {{"rule", o.rule.to_string()}, {"safe_output", o.safe_output}};
  // JSON has no infinity: a disabled gate is null
  j["novelty_threshold"] = std::isfinite(o.novelty_threshold) ? nlohmann::json(o.novelty_threshold) : nlohmann::json();
  j["scan_precision"] = scan_precision_name(o.scan_precision);
  return j;
}

RecognizerOptions options_from(const nlohmann::json& j) {
  RecognizerOptions o;
  o.rule = ConsensusRule::parse(j.at("rule").get<std::string>());
  o.safe_output = j.at("safe_output").get<std::vector<float>>();
  const auto& t = j.at("novelty_threshold");
  o.novelty_threshold = t.is_null() ? std::numeric_limits<double>::infinity() : t.get<double>();
  // absent in files written before the half-precision scan: auto
  if (j.contains("scan_precision")) o.scan_precision = parse_scan_precision(j.at("scan_precision").get<std::string>());
  return o;
}

}  // namespace

// a memory index's provenance: the recording names copied to its samples, at most this
// many bytes per byte of the file (plus 1 MiB); mlr's labels are at most 128 bytes and a
// sample takes at least 36 bytes of the file, so a file mlr wrote needs less than 4
constexpr uint64_t kProvenanceBytesPerFileByte = 16;

bool names_fit(uint64_t copies, uint64_t file_bytes) {
  return copies <= kProvenanceBytesPerFileByte * file_bytes + (uint64_t{1} << 20);
}

std::string Recognizer::serialize() const {
  const uint64_t n = dims_, count = count_, m = outputs_.rows();
  std::vector<std::string> names;
  std::vector<int32_t> recording(count, -1);
  std::vector<int64_t> index(count, -1);
  std::vector<double> time(count, std::nan(""));
  if (!provenance_.empty()) {
    std::unordered_map<std::string, int32_t> ids;
    for (uint64_t i = 0; i < count; ++i) {
      const Provenance& p = provenance_[i];
      auto [it, added] = ids.emplace(p.recording, static_cast<int32_t>(names.size()));
      if (added) names.push_back(p.recording);
      recording[i] = it->second;
      index[i] = p.index;
      time[i] = p.time_stamp;
    }
  }
  nlohmann::json meta = {{"n_samples", count_},
                         {"n_components", dims_},
                         {"output_size", m},
                         {"eigenspace_fingerprint", eigenspace_fingerprint_},
                         {"has_provenance", !provenance_.empty()},
                         {"options", options_json(options_)},
                         {"mlr_version", MLR_VERSION}};
  const std::string meta_text = meta.dump();
  // recording names as raw bytes and lengths: any bytes a file name may hold
  std::string name_bytes;
  std::vector<int64_t> name_lengths;
  for (const std::string& name : names) {
    name_bytes += name;
    name_lengths.push_back(static_cast<int64_t>(name.size()));
  }
  detail::ArchiveWriter w(kKind);
  w.add_text("meta", meta_text);
  w.add("recording_names", detail::DType::kU8, {name_bytes.size()}, name_bytes.data());
  w.add("recording_lengths", detail::DType::kI64, {name_lengths.size()}, name_lengths.data());
  w.add("projections", detail::DType::kF32, {count, n}, projections_.data());
  w.add("outputs", detail::DType::kF32, {count, m}, outputs_.data());
  w.add("residuals", detail::DType::kF32, {static_cast<uint64_t>(residuals_.size())}, residuals_.data());
  w.add("recording", detail::DType::kI32, {count}, recording.data());
  w.add("sample_index", detail::DType::kI64, {count}, index.data());
  w.add("time_stamp", detail::DType::kF64, {count}, time.data());
  std::string bytes = w.bytes();
  uint64_t copies = 0;  // what load() will copy into the samples: refused there beyond the bound, so here too
  for (const Provenance& p : provenance_) copies += p.recording.size();
  if (!names_fit(copies, bytes.size())) {
    throw std::invalid_argument("Recognizer.save: the samples' recording names come to " + std::to_string(copies) +
                                " bytes, more than " + std::to_string(kProvenanceBytesPerFileByte) +
                                " times the file's " + std::to_string(bytes.size()) +
                                ", which a memory index may hold; give the recordings shorter names");
  }
  return bytes;
}

void Recognizer::save(const std::string& path) const { detail::write_bytes_atomically(path, serialize()); }

static Recognizer from_reader(const detail::ArchiveReader& r, std::shared_ptr<const Eigenspace> eigenspace) {
  if (!eigenspace) throw std::invalid_argument("Recognizer.load: expected an eigenspace, got none");
  nlohmann::json meta;
  std::vector<std::string> names;
  RecognizerOptions options;
  int64_t count = 0, n = 0, m = 0;
  uint32_t fingerprint = 0;
  bool has_provenance = false;
  try {
    meta = detail::parse_json(r.text("meta"));
    count = detail::json_integer<int64_t>(meta.at("n_samples"), "n_samples", 0);
    n = detail::json_integer<int64_t>(meta.at("n_components"), "n_components", 0);
    m = detail::json_integer<int64_t>(meta.at("output_size"), "output_size", 0);
    fingerprint = detail::json_integer<uint32_t>(meta.at("eigenspace_fingerprint"), "eigenspace_fingerprint");
    has_provenance = meta.at("has_provenance").get<bool>();
    options = options_from(meta.at("options"));
  } catch (const nlohmann::json::exception& e) {
    r.fail(std::string("bad metadata (") + e.what() + ")");
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("bad metadata (") + e.what() + ")");
  }
  const auto& name_bytes = r.get("recording_names", detail::DType::kU8, 1);
  const auto& name_lengths = r.get("recording_lengths", detail::DType::kI64, 1);
  uint64_t used = 0;
  for (uint64_t i = 0; i < name_lengths.shape[0]; ++i) {
    int64_t length;
    std::memcpy(&length, name_lengths.data + i * sizeof(int64_t), sizeof length);
    if (length < 0 || static_cast<uint64_t>(length) > name_bytes.nbytes - used) {
      r.fail("the recording names do not fit their " + std::to_string(name_bytes.nbytes) + " bytes");
    }
    names.emplace_back(reinterpret_cast<const char*>(name_bytes.data) + used, static_cast<size_t>(length));
    used += static_cast<uint64_t>(length);
  }
  if (used != name_bytes.nbytes) r.fail("the recording names do not fill their bytes");
  const auto& proj = r.get("projections", detail::DType::kF32, 2);
  const auto& outs = r.get("outputs", detail::DType::kF32, 2);
  const auto& res = r.get("residuals", detail::DType::kF32, 1);
  const auto& rec = r.get("recording", detail::DType::kI32, 1);
  const auto& idx = r.get("sample_index", detail::DType::kI64, 1);
  const auto& time = r.get("time_stamp", detail::DType::kF64, 1);
  const uint64_t N = static_cast<uint64_t>(count);
  if (count < 1 || n < 1 || m < 1 || proj.shape[0] != N || proj.shape[1] != static_cast<uint64_t>(n) ||
      outs.shape[0] != N || outs.shape[1] != static_cast<uint64_t>(m) || (res.shape[0] != 0 && res.shape[0] != N) ||
      rec.shape[0] != N || idx.shape[0] != N || time.shape[0] != N) {
    r.fail("inconsistent shapes: " + std::to_string(count) + " samples of " + std::to_string(n) +
           " components and " + std::to_string(m) + " outputs in the metadata, projections (" +
           std::to_string(proj.shape[0]) + ", " + std::to_string(proj.shape[1]) + "), outputs (" +
           std::to_string(outs.shape[0]) + ", " + std::to_string(outs.shape[1]) + ")");
  }
  if (n != eigenspace->n_components() || fingerprint != eigenspace_fingerprint(*eigenspace)) {
    throw std::invalid_argument(r.name() + ": this memory index was built with another eigenspace (" +
                                std::to_string(n) + " components, fingerprint " + std::to_string(fingerprint) +
                                "; the model given has " + std::to_string(eigenspace->n_components()) +
                                " components, fingerprint " + std::to_string(eigenspace_fingerprint(*eigenspace)) +
                                ")");
  }
  Eigen::MatrixXf projections(n, count), outputs(m, count);
  Eigen::VectorXf residuals(res.shape[0]);
  std::memcpy(projections.data(), proj.data, proj.nbytes);
  std::memcpy(outputs.data(), outs.data, outs.nbytes);
  if (res.nbytes > 0) std::memcpy(residuals.data(), res.data, res.nbytes);
  std::vector<Provenance> provenance;
  if (has_provenance) {
    const auto* rec_ids = reinterpret_cast<const int32_t*>(rec.data);
    // each sample gets its own copy of its recording's name: their total is bounded by
    // the file (kProvenanceBytesPerFileByte), so a short file cannot ask for a long
    // name times every sample
    uint64_t copies = 0;
    for (int64_t i = 0; i < count; ++i) {
      int32_t id;
      std::memcpy(&id, rec_ids + i, sizeof id);
      if (id < 0 || static_cast<size_t>(id) >= names.size()) {
        r.fail("sample " + std::to_string(i) + " names recording " + std::to_string(id) + " of " +
               std::to_string(names.size()));
      }
      copies += names[id].size();
    }
    if (!names_fit(copies, r.size())) {
      r.fail("the samples' recording names come to " + std::to_string(copies) + " bytes, more than " +
             std::to_string(kProvenanceBytesPerFileByte) + " times the file's " + std::to_string(r.size()));
    }
    provenance.resize(count);
    for (int64_t i = 0; i < count; ++i) {
      int32_t id;
      std::memcpy(&id, rec_ids + i, sizeof id);
      provenance[i].recording = names[id];
      std::memcpy(&provenance[i].index, idx.data + i * sizeof(int64_t), sizeof(int64_t));
      std::memcpy(&provenance[i].time_stamp, time.data + i * sizeof(double), sizeof(double));
    }
  }
  try {
    return Recognizer(std::move(eigenspace), projections, outputs, std::move(provenance), std::move(residuals),
                      std::move(options));
  } catch (const std::invalid_argument& e) {
    r.fail(std::string("inconsistent memory index (") + e.what() + ")");
  }
}

Recognizer Recognizer::deserialize(const std::string& bytes, const std::string& name,
                                   std::shared_ptr<const Eigenspace> eigenspace) {
  return from_reader(detail::ArchiveReader(bytes, name, kKind), std::move(eigenspace));
}

Recognizer Recognizer::load(const std::string& path, std::shared_ptr<const Eigenspace> eigenspace) {
  return from_reader(detail::ArchiveReader::open(path, kKind), std::move(eigenspace));
}

}  // namespace mlr
