// One sample as named channels (views of caller-owned arrays): what every feature
// path hands to Preprocess::apply — a memory's row, a simulation step, a Python dict.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mlr {

/// The element types a channel may hold.
enum class ValueType { kU8, kI32, kI64, kF32, kF64 };

/// "uint8", "int32", "int64", "float32" or "float64".
const char* value_type_name(ValueType type);

/// A view of one channel's values: `data` points at size() values of `type`, C order,
/// owned by the caller. An image is uint8, height x width x channels (1 or 3), row-major.
struct ChannelView {
  std::string name;
  ValueType type = ValueType::kF32;
  std::vector<int64_t> shape;
  const void* data = nullptr;
  bool image = false;

  /// The number of values (the product of the shape).
  int64_t size() const noexcept;
  /// Value k as a double (k < size()).
  double value(int64_t k) const noexcept;
  /// "120 x 160 x 3 uint8 image" or "8 float32 values".
  std::string describe() const;
};

/// A sample: channels by name. A Sample does not own the values it views.
class Sample {
 public:
  /// Adds a channel (image: uint8, height x width or height x width x channels).
  /// Throws std::invalid_argument for a name given twice, an empty name or a negative
  /// dimension.
  void add(std::string name, ValueType type, std::vector<int64_t> shape, const void* data, bool image = false);
  /// Adds an image channel: height x width x channels uint8 (channels 1 or 3).
  void add_image(std::string name, int height, int width, int channels, const uint8_t* pixels);

  const std::vector<ChannelView>& channels() const noexcept { return channels_; }
  /// The channel called `name`, or nullptr.
  const ChannelView* find(const std::string& name) const noexcept;

  /// The one rule for which channel a transform part reads: the channel it names;
  /// a part with no name reads the sample's only image channel (image parts) or its
  /// only numeric channel (numeric parts; failing that, its only channel). Throws
  /// std::invalid_argument naming the channels there are when none, or several, fit.
  const ChannelView& channel_for(const std::string& name, bool image) const;
  /// "camera, ir, pose".
  std::string names() const;

 private:
  std::vector<ChannelView> channels_;
};

}  // namespace mlr
