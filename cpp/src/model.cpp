// Model: a recognizer (with its eigenspace) and its card, and the one-file model
// ("MLRMODEL": the card, the eigenspace file and the memory index file as entries).
// The three-file layout before it (model.mlr, model.idx, model.json) still loads.
#include "mlr/model.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "archive.h"
#include "input_file.h"
#include "json_text.h"
#include "mlr/error.h"

namespace mlr {
namespace {

constexpr const char* kKind = "MLRMODEL";
constexpr size_t kMaxCardBytes = size_t{1} << 24;

// the card as compact JSON with sorted keys; throws std::invalid_argument
std::string canonical_card(const std::string& text) {
  nlohmann::json j;
  try {
    j = detail::parse_json(text, kMaxCardBytes, 64);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("the card is not JSON (") + e.what() + ")");
  }
  if (!j.is_object()) throw std::invalid_argument(std::string("the card must be a JSON object, got ") + j.type_name());
  return j.dump();
}

Model from_reader(const detail::ArchiveReader& r) {
  const auto& e = r.get("eigenspace", detail::DType::kU8, 1);
  const auto& i = r.get("index", detail::DType::kU8, 1);
  auto eigenspace = std::make_shared<const Eigenspace>(Eigenspace::deserialize(
      std::string(reinterpret_cast<const char*>(e.data), e.nbytes), r.name() + " (its eigenspace)"));
  std::shared_ptr<Recognizer> recognizer;
  try {
    recognizer = std::make_shared<Recognizer>(Recognizer::deserialize(
        std::string(reinterpret_cast<const char*>(i.data), i.nbytes), r.name() + " (its memory index)", eigenspace));
  } catch (const std::invalid_argument& error) {
    r.fail(error.what());  // inside one file, an index of another eigenspace is corruption
  }
  try {
    Model model(std::move(recognizer), r.text("card"));
    if (r.has("watch")) {
      const auto& w = r.get("watch", detail::DType::kU8, 1);
      model.set_watch(std::make_shared<const Watch>(Watch::deserialize(
          std::string(reinterpret_cast<const char*>(w.data), w.nbytes), r.name() + " (its watch)")));
    }
    return model;
  } catch (const std::invalid_argument& error) {
    r.fail(error.what());
  }
}

// Forklift models of the three-file layout read the camera as "image", the name the
// environment gave it then; it is "camera" everywhere now.
std::shared_ptr<const Eigenspace> with_camera_named(std::shared_ptr<const Eigenspace> e, const std::string& card) {
  nlohmann::json j;
  try {  // the card's own limits (size, depth); a card that is not JSON leaves the names alone
    j = detail::parse_json(card, kMaxCardBytes, 64);
  } catch (const std::exception&) {
    return e;
  }
  if (!j.is_object() || j.value("env", nlohmann::json()) != "mlr/Forklift-v0") return e;
  std::vector<PreprocessPart> parts = e->preprocess().parts();
  bool renamed = false;
  for (PreprocessPart& p : parts) {
    if (p.channel == "image") {
      p.channel = "camera";
      renamed = true;
    }
  }
  if (!renamed) return e;
  const Preprocess& old = e->preprocess();
  const Preprocess pre = old.is_fused() ? Preprocess::fused(parts)
                         : old.is_image() ? Preprocess::image(old.source_height(), old.source_width(), old.source_channels(),
                                                              old.color(), old.height(), old.width(), "camera",
                                                              old.parts()[0].crop)
                                          : Preprocess::vector(old.output_size(), "camera");
  return std::make_shared<const Eigenspace>(e->mean(), e->components(), e->singular_values(), e->n_samples(),
                                            e->total_variance(), pre);
}

// model.mlr (an eigenspace) with model.idx and model.json beside it
Model load_three_files(const std::string& path) {
  namespace fs = std::filesystem;
  const std::string index = fs::path(path).replace_extension(".idx").string();
  const std::string card = fs::path(path).replace_extension(".json").string();
  std::error_code error;
  if (!fs::exists(index, error)) {
    throw FormatError(path, "an eigenspace without a memory index: a model file holds both, or (the layout "
                            "before one-file models) " + index + " lies beside it; build one with "
                            "Recognizer(eigenspace, inputs, outputs) or `mlr learn ROOT`");
  }
  std::string text = "{}";
  if (fs::exists(card, error)) text = detail::read_file(card, kMaxCardBytes);
  const auto eigenspace = with_camera_named(std::make_shared<const Eigenspace>(Eigenspace::load(path)), text);
  auto recognizer = std::make_shared<Recognizer>(Recognizer::load(index, eigenspace));
  try {
    return Model(std::move(recognizer), text);
  } catch (const std::invalid_argument& e) {
    throw FormatError(card, e.what());
  }
}

}  // namespace

Model::Model(std::shared_ptr<Recognizer> recognizer, std::string card) : recognizer_(std::move(recognizer)) {
  if (!recognizer_) throw std::invalid_argument("Model: expected a recognizer, got none");
  try {
    card_ = canonical_card(card);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("Model: ") + e.what());
  }
}

std::string Model::card_string(const std::string& key) const {
  const nlohmann::json j = nlohmann::json::parse(card_);
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

void Model::set_watch(std::shared_ptr<const Watch> watch) {
  if (watch && watch->size() != recognizer_->size()) {
    throw std::invalid_argument("Model: the watch holds " + std::to_string(watch->size()) +
                                " stored samples, the memory index " + std::to_string(recognizer_->size()));
  }
  watch_ = std::move(watch);
}

std::string Model::serialize() const {
  const std::string eigenspace = recognizer_->eigenspace().serialize();
  const std::string index = recognizer_->serialize();
  const std::string watch = watch_ ? watch_->serialize() : std::string();
  detail::ArchiveWriter w(kKind);
  w.add_text("card", card_);
  w.add("eigenspace", detail::DType::kU8, {eigenspace.size()}, eigenspace.data());
  w.add("index", detail::DType::kU8, {index.size()}, index.data());
  if (watch_) w.add("watch", detail::DType::kU8, {watch.size()}, watch.data());
  return w.bytes();
}

void Model::save(const std::string& path) const { detail::write_bytes_atomically(path, serialize()); }

Model Model::deserialize(const std::string& bytes, const std::string& name) {
  return from_reader(detail::ArchiveReader(bytes, name, kKind));
}

Model Model::load(const std::string& path) {
  const std::string kind = detail::ArchiveReader::peek_kind(path);
  if (kind == kKind) return from_reader(detail::ArchiveReader::open(path, kKind));
  if (kind == "EIGSPACE") return load_three_files(path);
  throw FormatError(path, "holds '" + detail::printable(kind) + "', expected a model ('" + kKind + "')");
}

std::string Model::file_kind(const std::string& path) {
  const std::string kind = detail::ArchiveReader::peek_kind(path);
  if (kind == kKind) return "model";
  if (kind == "EIGSPACE") return "eigenspace";
  if (kind == "RECOGIDX") return "memory index";
  throw FormatError(path, "holds '" + detail::printable(kind) + "', expected a model ('" + kKind + "')");
}

}  // namespace mlr
