// Channel and Schema: validation and the JSON form kept in recording.json.
#include "mlr/schema.h"

#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "json_text.h"

namespace mlr {
namespace {

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument("Schema: " + message); }

bool valid_name(const std::string& name) {
  // an image channel's name is a folder's name: never "." or ".."
  if (name.empty() || name.size() > 64 || name == "." || name == "..") return false;
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) return false;
  }
  return true;
}

int dtype_bytes(const std::string& dtype) {
  if (dtype == "uint8") return 1;
  if (dtype == "int32" || dtype == "float32") return 4;
  if (dtype == "int64" || dtype == "float64") return 8;
  return 0;
}

}  // namespace

Channel Channel::numeric(std::string name, std::vector<int64_t> shape, std::string dtype, std::string unit,
                         std::vector<std::string> labels) {
  if (!valid_name(name)) fail("a channel name has 1 to 64 letters, digits, '_', '-' or '.', got '" + name + "'");
  if (dtype_bytes(dtype) == 0) {
    fail("channel '" + name + "': expected dtype uint8, int32, int64, float32 or float64, got '" + dtype + "'");
  }
  int64_t size = 1;
  for (int64_t s : shape) {
    if (s < 1 || s > (int64_t{1} << 24)) fail("channel '" + name + "': expected sizes in [1, 2^24], got " + std::to_string(s));
    size *= s;
    if (size > (int64_t{1} << 24)) fail("channel '" + name + "': more than 2^24 values a sample");
  }
  if (!detail::valid_utf8(unit) || unit.size() > 256) fail("channel '" + name + "': a unit is UTF-8 text of at most 256 bytes");
  for (const std::string& label : labels) {
    if (!detail::valid_utf8(label) || label.size() > 256) {
      fail("channel '" + name + "': a label is UTF-8 text of at most 256 bytes");
    }
  }
  if (!labels.empty() && static_cast<int64_t>(labels.size()) != size) {
    fail("channel '" + name + "': expected " + std::to_string(size) + " labels, got " + std::to_string(labels.size()));
  }
  Channel c;
  c.name = std::move(name);
  c.kind = Kind::kNumeric;
  c.dtype = std::move(dtype);
  c.shape = std::move(shape);
  c.unit = std::move(unit);
  c.labels = std::move(labels);
  return c;
}

Channel Channel::image(std::string name, int height, int width, int channels) {
  if (!valid_name(name)) fail("a channel name has 1 to 64 letters, digits, '_', '-' or '.', got '" + name + "'");
  if (height < 1 || width < 1 || height > (1 << 15) || width > (1 << 15)) {
    fail("image channel '" + name + "': expected a size in [1, 32768], got " + std::to_string(height) + " x " +
         std::to_string(width));
  }
  if (channels != 1 && channels != 3) {
    fail("image channel '" + name + "': expected 1 or 3 colour channels, got " + std::to_string(channels));
  }
  Channel c;
  c.name = std::move(name);
  c.kind = Kind::kImage;
  c.dtype = "uint8";
  c.shape = {height, width, channels};
  return c;
}

int64_t Channel::size() const noexcept {
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  return n;
}

int Channel::item_bytes() const { return dtype_bytes(dtype); }

Schema::Schema(std::vector<Channel> channels) : channels_(std::move(channels)) {
  if (channels_.empty()) fail("expected at least one channel, got none");
  if (channels_.size() > kMaxChannels) {
    fail("expected at most " + std::to_string(kMaxChannels) + " channels, got " + std::to_string(channels_.size()));
  }
  for (size_t i = 0; i < channels_.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (channels_[i].name == channels_[j].name) fail("channel '" + channels_[i].name + "' appears twice");
    }
  }
  if (numeric_bytes() > kMaxSampleBytes) {
    fail("the numeric channels hold " + std::to_string(numeric_bytes()) + " bytes a sample together, more than 2^28");
  }
}

int64_t Schema::numeric_bytes() const noexcept {
  int64_t bytes = 0;  // each channel holds at most 2^24 values of 8 bytes: no overflow for 256 of them
  for (const Channel& c : channels_) {
    if (!c.is_image()) bytes += c.size() * c.item_bytes();
  }
  return bytes;
}

Schema Schema::forklift(int height, int width, const std::string& dtype) {
  return Schema({Channel::image("camera", height, width, 3),
                 Channel::numeric("ir", {8}, dtype, "m", {"front", "l", "ll", "lll", "rear", "rrr", "rr", "r"}),
                 Channel::numeric("pose", {3}, dtype, "m, m, rad", {"x", "y", "yaw"}),
                 Channel::numeric("action", {3}, dtype, "m/s, rad/s, m",
                                  {"velocity", "angular_velocity", "fork_position"})});
}

const Channel& Schema::channel(const std::string& name) const {
  const int at = find(name);
  if (at < 0) {
    std::string names;
    for (const Channel& c : channels_) names += (names.empty() ? "" : ", ") + c.name;
    throw std::invalid_argument("unknown channel '" + name + "': the recording has " + names);
  }
  return channels_[at];
}

int Schema::find(const std::string& name) const noexcept {
  for (size_t i = 0; i < channels_.size(); ++i) {
    if (channels_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

std::string Schema::to_json() const {
  nlohmann::json list = nlohmann::json::array();
  for (const Channel& c : channels_) {
    nlohmann::json j = {{"name", c.name},
                        {"kind", c.is_image() ? "image" : "numeric"},
                        {"dtype", c.dtype},
                        {"shape", c.shape}};
    if (!c.unit.empty()) j["unit"] = c.unit;
    if (!c.labels.empty()) j["labels"] = c.labels;
    list.push_back(j);
  }
  return nlohmann::json{{"channels", list}}.dump();
}

Schema Schema::from_json(const std::string& text) {
  try {
    const nlohmann::json j = detail::parse_json(text, 1 << 20, 8);
    std::vector<Channel> channels;
    for (const auto& c : j.at("channels")) {
      const std::string kind = c.at("kind").get<std::string>();
      std::vector<int64_t> shape;
      const nlohmann::json& sizes = c.at("shape");
      if (!sizes.is_array()) fail("not a schema (a shape is a list of whole numbers, got " + sizes.dump() + ")");
      for (const auto& size : sizes) {
        // whole numbers, checked before any conversion; the channel checks the range
        if (!size.is_number_integer() ||
            (size.is_number_unsigned() && size.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX))) {
          fail("not a schema (a shape holds whole numbers, got " + size.dump() + ")");
        }
        shape.push_back(size.get<int64_t>());
      }
      if (kind == "image") {
        if (shape.size() != 3 || c.at("dtype").get<std::string>() != "uint8") fail("an image channel is uint8 (h, w, c)");
        for (const int64_t v : shape) {
          if (v < 0 || v > (int64_t{1} << 30)) {
            fail("image channel: expected a size in [1, 32768] and 1 or 3 colour channels, got " + std::to_string(v));
          }
        }
        channels.push_back(Channel::image(c.at("name").get<std::string>(), static_cast<int>(shape[0]),
                                          static_cast<int>(shape[1]), static_cast<int>(shape[2])));
      } else if (kind == "numeric") {
        channels.push_back(Channel::numeric(c.at("name").get<std::string>(), shape, c.at("dtype").get<std::string>(),
                                            c.value("unit", std::string()),
                                            c.value("labels", std::vector<std::string>())));
      } else {
        fail("unknown channel kind '" + kind + "' (expected numeric or image)");
      }
    }
    return Schema(std::move(channels));
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("not a schema (") + e.what() + ")");
  }
}

}  // namespace mlr
