// What a recording holds: named channels, numeric (any shape, a fixed dtype and a
// unit) or images (uint8, stored as PNG). The forklift's is one schema; a gymnasium
// environment's observation and action make another.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mlr {

/// One named channel of a recording.
struct Channel {
  enum class Kind { kNumeric, kImage };

  std::string name;
  Kind kind = Kind::kNumeric;
  std::string dtype = "float32";  ///< numeric: uint8, int32, int64, float32 or float64; images: uint8
  std::vector<int64_t> shape;     ///< numeric: any shape; images: (height, width, channels 1 or 3)
  std::string unit;               ///< e.g. "m", "rad", "m/s"; empty if none
  std::vector<std::string> labels;  ///< optional names of a numeric channel's values

  /// A numeric channel. Throws std::invalid_argument for a bad name, dtype or shape.
  static Channel numeric(std::string name, std::vector<int64_t> shape, std::string dtype = "float32",
                         std::string unit = "", std::vector<std::string> labels = {});
  /// An image channel of height x width x channels (1 or 3, RGB).
  static Channel image(std::string name, int height, int width, int channels = 3);

  bool is_image() const noexcept { return kind == Kind::kImage; }
  /// Values per sample (the product of the shape).
  int64_t size() const noexcept;
  /// Bytes of one value of the dtype.
  int item_bytes() const;
  bool operator==(const Channel&) const = default;
};

/// The channels of a recording, in order.
class Schema {
 public:
  Schema() = default;
  /// Throws std::invalid_argument for no channels, a repeated name, more than
  /// kMaxChannels channels, or numeric channels holding more than kMaxSampleBytes a
  /// sample together (a journal record's bound).
  explicit Schema(std::vector<Channel> channels);
  static constexpr size_t kMaxChannels = 256;
  static constexpr int64_t kMaxSampleBytes = int64_t{1} << 28;
  /// The bytes the numeric channels hold a sample, together.
  int64_t numeric_bytes() const noexcept;

  /// The forklift of the paper: a camera image, 8 infra-red distances (front, l, ll,
  /// lll, rear, rrr, rr, r; m), the pose (x, y in m, yaw in rad) and the command
  /// (linear velocity m/s, angular velocity rad/s, fork position m).
  static Schema forklift(int height, int width, const std::string& dtype = "float32");

  const std::vector<Channel>& channels() const noexcept { return channels_; }
  /// The channel called `name`; throws std::invalid_argument naming the ones there are.
  const Channel& channel(const std::string& name) const;
  /// Its position, or -1.
  int find(const std::string& name) const noexcept;

  std::string to_json() const;
  /// Throws std::invalid_argument for anything but to_json() output.
  static Schema from_json(const std::string& text);
  bool operator==(const Schema&) const = default;

 private:
  std::vector<Channel> channels_;
};

}  // namespace mlr
