// A model that is replaced while it is in use: a controller keeps recognising from any
// number of threads while a newly learned model is swapped in by another.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "mlr/model.h"
#include "mlr/recognizer.h"
#include "mlr/sample.h"
#include "mlr/watch.h"

namespace mlr {

/// The model a controller recognises with now, and the swap to the next one. Every
/// query takes the current model once and answers wholly from it: its preprocessing,
/// eigenspace, memory index and watch, never a mix of two models. A swap takes effect
/// for the queries that start after it; queries under way finish with the model they
/// took, which lives until the last of them ends. The models are shared as const: a
/// model in use is changed by swapping in a changed copy, never in place (Recognizer::
/// set_options is not safe beside queries). All members are safe to call from any
/// thread at once.
class LiveModel {
 public:
  /// A model with the number of swaps that led to it (0 for the first).
  struct Snapshot {
    std::shared_ptr<const Model> model;
    uint64_t generation = 0;
  };
  /// An answer and the model it came from.
  struct Answer {
    Recognition recognition;
    /// The watch's verdict on the match (none without a watch or a match).
    std::optional<Watch::Verdict> verdict;
    std::shared_ptr<const Model> model;  ///< the model that answered
    uint64_t generation = 0;             ///< and its generation
  };

  /// Throws std::invalid_argument for a null model.
  explicit LiveModel(std::shared_ptr<const Model> model);

  /// The current model and its generation, taken together.
  Snapshot snapshot() const;
  uint64_t generation() const;

  /// Makes `model` the current one and returns its generation. It must read the same
  /// inputs as the current one (channels, their shapes and sizes: what the caller's
  /// observations hold); its eigenspace, memory and options may differ. Throws
  /// std::invalid_argument for a null model or one that reads other inputs, naming both;
  /// the current model stays then.
  uint64_t swap(std::shared_ptr<const Model> model);

  /// Recognises one observation with the current model: its preprocessing, then its
  /// memory index, then its watch on the match. Throws what Preprocess::apply and
  /// Recognizer::recognize throw for an observation that does not fit.
  Answer recognize(const Sample& observation) const;
  /// Recognises one input vector already preprocessed (d values, as
  /// Recognizer::recognize); no watch verdict, which needs the observation.
  Answer recognize(const float* x, int64_t length) const;
  Answer recognize(const uint8_t* x, int64_t length) const;

  /// What a model reads, as text: its preprocessing's channels with their source shapes
  /// or sizes (e.g. "camera 120x160x3, ir 5").
  static std::string reads(const Model& model);

 private:
  mutable std::mutex mutex_;  // guards the pointer and the count only: queries run outside it
  std::shared_ptr<const Model> model_;
  uint64_t generation_ = 0;
};

}  // namespace mlr
