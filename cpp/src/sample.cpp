// Sample: named channel views, and the one rule for which channel a transform reads.
#include "mlr/sample.h"

#include <cstring>
#include <stdexcept>

namespace mlr {

const char* value_type_name(ValueType type) {
  switch (type) {
    case ValueType::kU8: return "uint8";
    case ValueType::kI32: return "int32";
    case ValueType::kI64: return "int64";
    case ValueType::kF32: return "float32";
    case ValueType::kF64: return "float64";
  }
  return "unknown";
}

int64_t ChannelView::size() const noexcept {
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  return n;
}

double ChannelView::value(int64_t k) const noexcept {
  switch (type) {
    case ValueType::kU8: return static_cast<const uint8_t*>(data)[k];
    case ValueType::kI32: return static_cast<const int32_t*>(data)[k];
    case ValueType::kI64: return static_cast<double>(static_cast<const int64_t*>(data)[k]);
    case ValueType::kF32: return static_cast<const float*>(data)[k];
    case ValueType::kF64: return static_cast<const double*>(data)[k];
  }
  return 0;
}

std::string ChannelView::describe() const {
  std::string s = shape.empty() ? "1" : std::to_string(shape[0]);
  for (size_t i = 1; i < shape.size(); ++i) s += " x " + std::to_string(shape[i]);
  return s + " " + value_type_name(type) + (image ? " image" : " values");
}

void Sample::add(std::string name, ValueType type, std::vector<int64_t> shape, const void* data, bool image) {
  if (name.empty()) throw std::invalid_argument("Sample: a channel needs a name");
  if (find(name)) throw std::invalid_argument("Sample: channel '" + name + "' given twice");
  for (int64_t s : shape) {
    if (s < 0) throw std::invalid_argument("Sample: channel '" + name + "' has a negative dimension");
  }
  channels_.push_back(ChannelView{std::move(name), type, std::move(shape), data, image});
}

void Sample::add_image(std::string name, int height, int width, int channels, const uint8_t* pixels) {
  if (channels != 1 && channels != 3) {
    throw std::invalid_argument("Sample: image '" + name + "' must have 1 or 3 channels, got " +
                                std::to_string(channels));
  }
  add(std::move(name), ValueType::kU8, {height, width, channels}, pixels, true);
}

const ChannelView* Sample::find(const std::string& name) const noexcept {
  for (const ChannelView& c : channels_) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::string Sample::names() const {
  std::string s;
  for (const ChannelView& c : channels_) s += (s.empty() ? "" : ", ") + c.name;
  return s.empty() ? "no channels" : s;
}

const ChannelView& Sample::channel_for(const std::string& name, bool image) const {
  if (!name.empty()) {
    if (const ChannelView* c = find(name)) return *c;
    throw std::invalid_argument("expected channel '" + name + "', the sample has " + names());
  }
  const ChannelView* found = nullptr;
  int count = 0;
  for (const ChannelView& c : channels_) {
    if (c.image == image) {
      found = &c;
      ++count;
    }
  }
  if (count == 0 && !image && channels_.size() == 1) return channels_[0];
  const char* kind = image ? "image" : "numeric";
  if (count == 0) throw std::invalid_argument(std::string("expected an ") + kind + " channel, the sample has " + names());
  if (count > 1) {
    throw std::invalid_argument(std::string("the sample has several ") + kind + " channels (" + names() +
                                "): the transform must name the one it reads");
  }
  return *found;
}

}  // namespace mlr
