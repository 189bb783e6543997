// The transform from a raw observation to the vector an eigenspace is learned on
// (the paper's "scaling"). It is saved with the model, so recognition applies
// exactly the transform learning saw.
#pragma once

#include <cstdint>
#include <string>

namespace mlr {

/// A transform from raw input to a uint8 feature vector.
///
/// Two kinds: a plain vector of n values (no transform), or an image of
/// source_height x source_width x source_channels (RGB order, row-major, uint8)
/// that is optionally converted to gray and resized (area interpolation) to
/// height x width, then flattened row by row (channels interleaved).
class Preprocess {
 public:
  enum class Kind { kVector, kImage };

  /// A plain vector of n_features values (n_features >= 1).
  static Preprocess vector(int64_t n_features);

  /// An image transform. channels is 1 or 3; gray needs channels == 3;
  /// height/width of 0 mean "keep the source size". Throws std::invalid_argument.
  static Preprocess image(int source_height, int source_width, int source_channels, bool gray,
                          int height = 0, int width = 0);

  Preprocess() = default;  ///< an empty vector transform; valid only once replaced

  Kind kind() const noexcept { return kind_; }
  bool is_image() const noexcept { return kind_ == Kind::kImage; }
  int source_height() const noexcept { return source_height_; }
  int source_width() const noexcept { return source_width_; }
  int source_channels() const noexcept { return source_channels_; }
  bool gray() const noexcept { return gray_; }
  int height() const noexcept { return height_; }
  int width() const noexcept { return width_; }
  /// Channels of the output image (1 when gray).
  int channels() const noexcept { return gray_ ? 1 : source_channels_; }
  /// Values per raw input: n for vectors, source_height*source_width*source_channels for images.
  int64_t input_size() const noexcept;
  /// Length of the feature vector this produces.
  int64_t output_size() const noexcept;

  /// Transforms one image (source_height x source_width x source_channels, row-major
  /// RGB uint8) into output_size() bytes at out. Throws std::invalid_argument if the
  /// shape differs from the source shape, naming both.
  void apply(const uint8_t* image, int height, int width, int channels, uint8_t* out) const;

  /// A one-line JSON description with sorted keys, e.g.
  /// {"gray":true,"kind":"image","size":[60,80],"source":[480,640,3]}.
  std::string to_json() const;
  /// Parses to_json() output; throws std::invalid_argument on anything else.
  static Preprocess from_json(const std::string& json);

  bool operator==(const Preprocess&) const = default;

 private:
  Kind kind_ = Kind::kVector;
  int64_t n_features_ = 0;
  int source_height_ = 0, source_width_ = 0, source_channels_ = 0;
  bool gray_ = false;
  int height_ = 0, width_ = 0;
};

}  // namespace mlr
