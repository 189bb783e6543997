// The transform from a raw observation to the vector an eigenspace is learned on
// (the paper's "scaling"). It is saved with the model, so recognition applies
// exactly the transform learning saw.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "mlr/sample.h"

namespace mlr {

/// A rectangle of an image, in pixels of the source; height 0 means the whole image.
struct ImageCrop {
  int top = 0, left = 0, height = 0, width = 0;
  bool whole() const noexcept { return height == 0; }
  bool operator==(const ImageCrop&) const = default;
};

/// How an image part turns its pixels into values, before the resize:
///   none        as recorded (RGB stays 3 channels, gray 1);
///   gray        RGB to gray (BT.601 weights, as OpenCV);
///   red_excess  max(R - B, 0) per pixel, one channel: warm colours (wood, cardboard)
///               stand out against gray floors and walls;
///   key         255 where every channel is within `tolerance` of `key`, else 0: a
///               colour key for an object rendered in one known colour.
/// Every conversion but none needs 3 channels and gives 1.
struct ImageColor {
  enum class Kind : uint8_t { kNone, kGray, kRedExcess, kKey };
  Kind kind = Kind::kNone;
  std::array<uint8_t, 3> key{};  ///< kKey: the RGB colour matched
  int tolerance = 0;             ///< kKey: the largest difference per channel that still matches

  ImageColor() = default;
  /// The historical gray flag: true is gray, false none.
  ImageColor(bool gray) : kind(gray ? Kind::kGray : Kind::kNone) {}  // NOLINT(google-explicit-constructor)
  static ImageColor red_excess() noexcept;
  /// Throws std::invalid_argument unless each value is in [0, 255].
  static ImageColor color_key(int r, int g, int b, int tolerance);
  /// Parses name(): "none", "gray", "red_excess" or "key:R,G,B,TOLERANCE".
  static ImageColor parse(const std::string& name);
  std::string name() const;
  /// Whether it converts colour (needs 3 channels and gives 1).
  bool converts() const noexcept { return kind != Kind::kNone; }
  bool operator==(const ImageColor&) const = default;
};

/// One part of a transform: a named channel of a recording, numeric or image, and
/// how it becomes values of the feature vector.
struct PreprocessPart {
  std::string channel;  ///< the recording channel it reads ("" where there is only one)
  bool image = false;
  // images: source shape, the region read (crop), colour conversion, output size
  int source_height = 0, source_width = 0, source_channels = 0;
  ImageCrop crop;
  ImageColor color;
  int height = 0, width = 0;
  // numeric channels: their number of values
  int64_t size = 0;
  // fused transforms only: value k becomes (v - offset[k]) * scale[k] * weight, where
  // offset and scale hold one value for the whole part or one per value (numeric
  // parts standardised column by column)
  std::vector<double> offset = {0}, scale = {1};
  double weight = 1;
  /// Image parts of fused transforms: each of the output's channels shifted to a mean
  /// of 0 and scaled to a standard deviation of 1 over its pixels, per sample, before
  /// offset, scale and weight (a flat channel gives zeros). A light's level and colour
  /// multiply each channel by a gain; this takes the gains out.
  bool normalize = false;

  /// Values this part contributes.
  int64_t output_size() const noexcept;
  /// Channels of an image part's output: 1 where the colour is converted.
  int output_channels() const noexcept { return color.converts() ? 1 : source_channels; }
  /// The offset and scale of value k.
  double offset_at(int64_t k) const noexcept { return offset.size() == 1 ? offset[0] : offset[k]; }
  double scale_at(int64_t k) const noexcept { return scale.size() == 1 ? scale[0] : scale[k]; }
  bool operator==(const PreprocessPart&) const = default;
};

/// A transform from raw input to a feature vector. Three kinds:
///   vector  n values, unchanged (uint8 or float32, as they come);
///   image   an image of source_height x source_width x source_channels (RGB order,
///           row-major, uint8), optionally cropped to a rectangle, its colour
///           converted (ImageColor: gray, red excess, colour key) and resized (area
///           interpolation) to height x width, then flattened row by row; uint8;
///   fused   several channels (images and numeric ones), each scaled and weighted,
///           concatenated into one float32 vector: the paper's fusion of camera, IR
///           and pose.
class Preprocess {
 public:
  enum class Kind { kVector, kImage, kFused };

  /// A plain vector of n_features values (n_features >= 1), from `channel`.
  static Preprocess vector(int64_t n_features, std::string channel = "");

  /// An image transform. channels is 1 or 3; a colour conversion needs channels == 3;
  /// crop (if not whole) must lie inside the source; height/width of 0 mean "keep the
  /// size" (of the crop, else the source). Throws std::invalid_argument.
  static Preprocess image(int source_height, int source_width, int source_channels, ImageColor color,
                          int height = 0, int width = 0, std::string channel = "", ImageCrop crop = {});

  /// A fused transform of named parts (scale and weight finite, scale != 0, weight >=
  /// 0). A channel may be read by several parts (views: an image's colour key at low
  /// resolution beside a crop of it at full resolution), but no two parts may be equal.
  /// Throws std::invalid_argument.
  static Preprocess fused(std::vector<PreprocessPart> parts);

  /// An image part for fused(): the same checks as image(); pixels scale to [0, 1] by
  /// default. normalize: standardise each output channel per sample (PreprocessPart).
  static PreprocessPart image_part(std::string channel, int source_height, int source_width, int source_channels,
                                   ImageColor color, int height = 0, int width = 0, double scale = 1.0 / 255.0,
                                   double weight = 1,
                                   double offset = 0, ImageCrop crop = {}, bool normalize = false);
  /// A numeric part for fused(): offset and scale hold one value, or one per value
  /// (size), all finite, scales non-zero.
  static PreprocessPart vector_part(std::string channel, int64_t size, std::vector<double> scale = {1},
                                    double weight = 1, std::vector<double> offset = {0});

  Preprocess() = default;  ///< an empty vector transform; valid only once replaced

  Kind kind() const noexcept { return kind_; }
  bool is_image() const noexcept { return kind_ == Kind::kImage; }
  bool is_fused() const noexcept { return kind_ == Kind::kFused; }
  /// Whether the output is float32 (fused) rather than the input's own type.
  bool outputs_float() const noexcept { return kind_ == Kind::kFused; }
  const std::vector<PreprocessPart>& parts() const noexcept { return parts_; }

  // the single part of a vector or image transform
  const std::string& channel() const noexcept;
  int source_height() const noexcept { return first().source_height; }
  int source_width() const noexcept { return first().source_width; }
  int source_channels() const noexcept { return first().source_channels; }
  bool gray() const noexcept { return first().color.kind == ImageColor::Kind::kGray; }
  const ImageColor& color() const noexcept { return first().color; }
  int height() const noexcept { return first().height; }
  int width() const noexcept { return first().width; }
  /// Channels of the output image (1 when the colour is converted).
  int channels() const noexcept { return first().output_channels(); }
  /// Values per raw input: n for vectors, source_height*source_width*source_channels
  /// for images, the sum over the parts for fused transforms.
  int64_t input_size() const noexcept;
  /// Length of the feature vector this produces.
  int64_t output_size() const noexcept;

  /// Transforms one image (source_height x source_width x source_channels, row-major
  /// RGB uint8) into output_size() bytes at out. Throws std::invalid_argument if the
  /// shape differs from the source shape, naming both.
  void apply(const uint8_t* image, int height, int width, int channels, uint8_t* out) const;

  /// Transforms one sample into output_size() values at out: each part reads the
  /// channel Sample::channel_for names, an image through crop, colour and resize, numbers as
  /// they are (vector) or scaled and weighted (fused). Throws std::invalid_argument
  /// naming the part and what it expected when a channel is missing or does not fit.
  void apply(const Sample& sample, float* out) const;
  /// The same as bytes: only for transforms whose output is uint8 (outputs_uint8).
  void apply(const Sample& sample, uint8_t* out) const;
  /// Whether this transform gives uint8 values for this sample: image transforms, and
  /// vector transforms of a uint8 channel. Otherwise its values are float32.
  bool outputs_uint8(const Sample& sample) const;

  /// A one-line JSON description with sorted keys, e.g.
  /// {"gray":true,"kind":"image","size":[60,80],"source":[480,640,3]} (with
  /// "crop":[top,left,height,width] where a part reads a rectangle, and "color":
  /// "red_excess" or "key:R,G,B,TOLERANCE" for those conversions, with gray false).
  std::string to_json() const;
  /// Parses to_json() output; throws std::invalid_argument on anything else.
  static Preprocess from_json(const std::string& json);

  bool operator==(const Preprocess&) const = default;

 private:
  const PreprocessPart& first() const noexcept;
  Kind kind_ = Kind::kVector;
  std::vector<PreprocessPart> parts_;
};

}  // namespace mlr
