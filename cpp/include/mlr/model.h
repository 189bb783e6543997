// A model: the eigenspace, the memory index recognised against it, and the card saying
// where it came from (memory, channels, weights, outputs, environment), in one file.
#pragma once

#include <memory>
#include <string>

#include "mlr/eigenspace.h"
#include "mlr/recognizer.h"
#include "mlr/watch.h"

namespace mlr {

class Model {
 public:
  /// A model of a recognizer (which holds its eigenspace) and a card: a JSON object.
  /// Throws std::invalid_argument for a null recognizer or a card that is not a JSON object.
  explicit Model(std::shared_ptr<Recognizer> recognizer, std::string card = "{}");

  const Eigenspace& eigenspace() const noexcept { return recognizer_->eigenspace(); }
  std::shared_ptr<const Eigenspace> eigenspace_ptr() const noexcept { return recognizer_->eigenspace_ptr(); }
  const Recognizer& recognizer() const noexcept { return *recognizer_; }
  /// The recognizer, shared: its options (rule, gate) may be changed.
  const std::shared_ptr<Recognizer>& recognizer_ptr() const noexcept { return recognizer_; }
  /// The card, a JSON object as text (compact, keys sorted).
  const std::string& card() const noexcept { return card_; }
  /// A string field of the card ("" when absent or not a string).
  std::string card_string(const std::string& key) const;
  /// The watch over other channels (watch.h), or null. set_watch throws
  /// std::invalid_argument unless it holds one column per stored sample; null removes it.
  const std::shared_ptr<const Watch>& watch() const noexcept { return watch_; }
  void set_watch(std::shared_ptr<const Watch> watch);

  /// Writes the model file (an "MLRMODEL" container, docs/file-format.md): the card,
  /// the eigenspace, the memory index and the watch if there is one, written to a
  /// temporary file and renamed.
  /// Throws IoError.
  void save(const std::string& path) const;
  std::string serialize() const;
  static Model deserialize(const std::string& bytes, const std::string& name);

  /// Reads a model file. An "EIGSPACE" file (the layout before one-file models) loads
  /// with the memory index beside it (the same path with suffix .idx) and its card
  /// (suffix .json) if there is one. Throws FormatError naming the file and what is
  /// wrong or missing, IoError if it cannot be read.
  static Model load(const std::string& path);
  /// What an mlr file holds, from its header: "model" (a model file), "eigenspace"
  /// (an eigenspace alone, as in the three-file layout) or "memory index". Throws
  /// FormatError for anything else, IoError if it cannot be read.
  static std::string file_kind(const std::string& path);

 private:
  std::shared_ptr<Recognizer> recognizer_;
  std::string card_;
  std::shared_ptr<const Watch> watch_;
};

}  // namespace mlr
