// Preprocess: validation, the image transform (crop, colour, area resize), fusion
// of channels, and the JSON form saved in models.
#include "mlr/preprocess.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "json_text.h"

namespace mlr {
namespace {

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument("Preprocess: " + message); }

constexpr int kMaxSide = 1 << 15;

void check_image(int source_height, int source_width, int source_channels, const ImageColor& color, int height,
                 int width, const ImageCrop& crop) {
  if (source_height < 1 || source_width < 1 || source_height > kMaxSide || source_width > kMaxSide) {
    fail("expected an image size in [1, 32768], got " + std::to_string(source_height) + " x " +
         std::to_string(source_width));
  }
  if (source_channels != 1 && source_channels != 3) {
    fail("expected 1 or 3 channels, got " + std::to_string(source_channels));
  }
  if (color.converts() && source_channels != 3) fail(color.name() + " conversion needs 3 channels, got 1");
  if (!crop.whole() && (crop.top < 0 || crop.left < 0 || crop.height < 1 || crop.width < 1 ||
                        int64_t{crop.top} + crop.height > source_height ||
                        int64_t{crop.left} + crop.width > source_width)) {
    fail("expected a crop (top, left, height, width) inside the " + std::to_string(source_height) + " x " +
         std::to_string(source_width) + " image, got (" + std::to_string(crop.top) + ", " +
         std::to_string(crop.left) + ", " + std::to_string(crop.height) + ", " + std::to_string(crop.width) + ")");
  }
  if (height < 0 || width < 0 || height > kMaxSide || width > kMaxSide || (height == 0) != (width == 0)) {
    fail("expected an output size in [1, 32768] (or 0 x 0 for the source size), got " + std::to_string(height) +
         " x " + std::to_string(width));
  }
}

// the colour conversion of an RGB image into one channel (never into `in`: it is the
// caller's image)
cv::Mat convert_color(const cv::Mat& in, const ImageColor& color) {
  cv::Mat converted;
  switch (color.kind) {
    case ImageColor::Kind::kNone:
      return in;
    case ImageColor::Kind::kGray:
      cv::cvtColor(in, converted, cv::COLOR_RGB2GRAY);
      break;
    case ImageColor::Kind::kRedExcess: {
      cv::Mat planes[3];
      cv::split(in, planes);
      cv::subtract(planes[0], planes[2], converted);  // uint8 arithmetic saturates at 0
      break;
    }
    case ImageColor::Kind::kKey: {
      const int t = color.tolerance;
      const cv::Scalar low(color.key[0] - t, color.key[1] - t, color.key[2] - t);
      const cv::Scalar high(color.key[0] + t, color.key[1] + t, color.key[2] + t);
      cv::inRange(in, low, high, converted);
      break;
    }
  }
  return converted;
}

// crop, convert and resize one image into out (height x width x out-channels uint8)
void transform_image(const PreprocessPart& p, const uint8_t* image, uint8_t* out) {
  const cv::Mat source(p.source_height, p.source_width, CV_8UC(p.source_channels), const_cast<uint8_t*>(image));
  const cv::Mat in = p.crop.whole() ? source : source(cv::Rect(p.crop.left, p.crop.top, p.crop.width, p.crop.height));
  const cv::Mat converted = convert_color(in, p.color);
  cv::Mat result(p.height, p.width, CV_8UC(p.output_channels()), out);
  if (p.height == converted.rows && p.width == converted.cols) {
    converted.copyTo(result);
  } else {
    cv::resize(converted, result, result.size(), 0, 0, cv::INTER_AREA);
  }
  if (result.data != out) fail("internal error: the transform did not write in place");
}

// out = ((v - mean_c) / sd_c - offset) * factor for each value v of channel c (pixels
// interleaved), with the channel's mean and standard deviation over this image; a flat
// channel gives (0 - offset) * factor
void normalized_image(const PreprocessPart& p, const uint8_t* pixels, double offset, double factor, float* out) {
  const int channels = p.output_channels();
  const int64_t count = int64_t{p.height} * p.width;
  for (int c = 0; c < channels; ++c) {
    double sum = 0, sum2 = 0;
    for (int64_t i = 0; i < count; ++i) {
      const double v = pixels[i * channels + c];
      sum += v;
      sum2 += v * v;
    }
    const double mean = sum / count, var = std::max(0.0, sum2 / count - mean * mean);
    const double inv = var > 1e-12 ? 1.0 / std::sqrt(var) : 0.0;
    for (int64_t i = 0; i < count; ++i) {
      out[i * channels + c] = static_cast<float>(((pixels[i * channels + c] - mean) * inv - offset) * factor);
    }
  }
}

void check_weights(const PreprocessPart& p) {
  const int64_t n = p.output_size();
  for (const std::vector<double>* v : {&p.offset, &p.scale}) {
    const bool per_value = !p.image && static_cast<int64_t>(v->size()) == n;
    if (v->size() != 1 && !per_value) {
      fail("part '" + p.channel + "': expected one " + (v == &p.offset ? "offset" : "scale") + (p.image ? "" : " or " + std::to_string(n)) +
           ", got " + std::to_string(v->size()));
    }
  }
  bool ok = std::isfinite(p.weight) && p.weight >= 0;
  for (double o : p.offset) ok = ok && std::isfinite(o);
  for (double s : p.scale) ok = ok && std::isfinite(s) && s != 0;
  if (!ok) fail("part '" + p.channel + "': expected finite offsets, finite non-zero scales and a finite weight >= 0");
}

}  // namespace

ImageColor ImageColor::red_excess() noexcept {
  ImageColor c;
  c.kind = Kind::kRedExcess;
  return c;
}

ImageColor ImageColor::color_key(int r, int g, int b, int tolerance) {
  for (int v : {r, g, b, tolerance}) {
    if (v < 0 || v > 255) {
      fail("a colour key needs R, G, B and a tolerance in [0, 255], got " + std::to_string(r) + ", " +
           std::to_string(g) + ", " + std::to_string(b) + ", " + std::to_string(tolerance));
    }
  }
  ImageColor c;
  c.kind = Kind::kKey;
  c.key = {static_cast<uint8_t>(r), static_cast<uint8_t>(g), static_cast<uint8_t>(b)};
  c.tolerance = tolerance;
  return c;
}

ImageColor ImageColor::parse(const std::string& name) {
  if (name == "none") return ImageColor(false);
  if (name == "gray") return ImageColor(true);
  if (name == "red_excess") return red_excess();
  if (name.rfind("key:", 0) == 0) {
    int v[4];
    int used = 0;
    const std::string values = name.substr(4);
    if (values.size() <= 16 && values.find_first_not_of("0123456789,") == std::string::npos &&
        std::sscanf(values.c_str(), "%d,%d,%d,%d%n", &v[0], &v[1], &v[2], &v[3], &used) == 4 &&
        used == static_cast<int>(values.size())) {
      return color_key(v[0], v[1], v[2], v[3]);
    }
  }
  fail("expected a colour conversion none, gray, red_excess or key:R,G,B,TOLERANCE, got '" + name.substr(0, 64) + "'");
}

std::string ImageColor::name() const {
  switch (kind) {
    case Kind::kNone:
      return "none";
    case Kind::kGray:
      return "gray";
    case Kind::kRedExcess:
      return "red_excess";
    case Kind::kKey:
      break;
  }
  return "key:" + std::to_string(key[0]) + "," + std::to_string(key[1]) + "," + std::to_string(key[2]) + "," +
         std::to_string(tolerance);
}

int64_t PreprocessPart::output_size() const noexcept {
  return image ? int64_t{height} * width * output_channels() : size;
}

Preprocess Preprocess::vector(int64_t n_features, std::string channel) {
  if (n_features < 1) fail("expected a vector of at least 1 feature, got " + std::to_string(n_features));
  Preprocess p;
  p.kind_ = Kind::kVector;
  PreprocessPart part;
  part.channel = std::move(channel);
  part.size = n_features;
  p.parts_ = {part};
  return p;
}

PreprocessPart Preprocess::image_part(std::string channel, int source_height, int source_width, int source_channels,
                                      ImageColor color, int height, int width, double scale, double weight,
                                      double offset, ImageCrop crop, bool normalize) {
  check_image(source_height, source_width, source_channels, color, height, width, crop);
  PreprocessPart part;
  part.channel = std::move(channel);
  part.image = true;
  part.source_height = source_height;
  part.source_width = source_width;
  part.source_channels = source_channels;
  part.crop = crop;
  part.color = color;
  part.height = height != 0 ? height : crop.whole() ? source_height : crop.height;
  part.width = width != 0 ? width : crop.whole() ? source_width : crop.width;
  part.scale = {scale};
  part.weight = weight;
  part.offset = {offset};
  part.normalize = normalize;
  check_weights(part);
  return part;
}

PreprocessPart Preprocess::vector_part(std::string channel, int64_t size, std::vector<double> scale, double weight,
                                       std::vector<double> offset) {
  if (size < 1) fail("part '" + channel + "': expected at least 1 value, got " + std::to_string(size));
  PreprocessPart part;
  part.channel = std::move(channel);
  part.size = size;
  part.scale = std::move(scale);
  part.weight = weight;
  part.offset = std::move(offset);
  check_weights(part);
  return part;
}

Preprocess Preprocess::image(int source_height, int source_width, int source_channels, ImageColor color, int height,
                             int width, std::string channel, ImageCrop crop) {
  Preprocess p;
  p.kind_ = Kind::kImage;
  p.parts_ = {image_part(std::move(channel), source_height, source_width, source_channels, color, height, width,
                         1.0 / 255.0, 1, 0, crop)};
  return p;
}

Preprocess Preprocess::fused(std::vector<PreprocessPart> parts) {
  if (parts.empty()) fail("a fused transform needs at least one part, got none");
  for (size_t i = 0; i < parts.size(); ++i) {
    if (parts[i].channel.empty()) fail("every part of a fused transform names its channel");
    if (parts[i].output_size() < 1) fail("part '" + parts[i].channel + "' produces no values");
    check_weights(parts[i]);
    if (parts[i].image) {
      check_image(parts[i].source_height, parts[i].source_width, parts[i].source_channels, parts[i].color,
                  parts[i].height, parts[i].width, parts[i].crop);
    }
    for (size_t j = 0; j < i; ++j) {
      if (parts[i] == parts[j]) fail("parts " + std::to_string(j) + " and " + std::to_string(i) + " (channel '" +
                                     parts[i].channel + "') are the same");
    }
  }
  Preprocess p;
  p.kind_ = Kind::kFused;
  p.parts_ = std::move(parts);
  return p;
}

const PreprocessPart& Preprocess::first() const noexcept {
  static const PreprocessPart empty;
  return parts_.empty() ? empty : parts_[0];
}

const std::string& Preprocess::channel() const noexcept { return first().channel; }

int64_t Preprocess::input_size() const noexcept {
  int64_t n = 0;
  for (const PreprocessPart& p : parts_) {
    n += p.image ? int64_t{p.source_height} * p.source_width * p.source_channels : p.size;
  }
  return n;
}

int64_t Preprocess::output_size() const noexcept {
  int64_t n = 0;
  for (const PreprocessPart& p : parts_) n += p.output_size();
  return n;
}

void Preprocess::apply(const uint8_t* image, int height, int width, int channels, uint8_t* out) const {
  if (kind_ != Kind::kImage) fail("apply(image) needs an image transform, this one is " + to_json());
  const PreprocessPart& p = parts_[0];
  if (height != p.source_height || width != p.source_width || channels != p.source_channels) {
    fail("expected an image of " + std::to_string(p.source_height) + " x " + std::to_string(p.source_width) + " x " +
         std::to_string(p.source_channels) + ", got " + std::to_string(height) + " x " + std::to_string(width) +
         " x " + std::to_string(channels));
  }
  transform_image(p, image, out);
}

namespace {

// the channel a part reads, checked against what the part expects
const ChannelView& input_of(const PreprocessPart& p, bool image_transform, const Sample& sample) {
  const bool image = p.image || image_transform;
  const ChannelView* c = nullptr;
  try {
    c = &sample.channel_for(p.channel, image);
  } catch (const std::invalid_argument& e) {
    fail(std::string("part '") + p.channel + "': " + e.what());
  }
  if (image) {
    const int channels = c->shape.size() == 2 ? 1 : c->shape.size() == 3 ? static_cast<int>(c->shape[2]) : 0;
    if (c->type != ValueType::kU8 || channels == 0 || c->shape[0] != p.source_height ||
        c->shape[1] != p.source_width || channels != p.source_channels) {
      fail("channel '" + c->name + "': expected a " + std::to_string(p.source_height) + " x " +
           std::to_string(p.source_width) + " x " + std::to_string(p.source_channels) + " uint8 image, got " +
           c->describe());
    }
  } else if (c->size() != p.size) {
    fail("channel '" + c->name + "': expected " + std::to_string(p.size) + " values, got " + c->describe());
  }
  return *c;
}

}  // namespace

bool Preprocess::outputs_uint8(const Sample& sample) const {
  if (kind_ == Kind::kImage) return true;
  if (kind_ == Kind::kFused) return false;
  return input_of(first(), false, sample).type == ValueType::kU8;
}

void Preprocess::apply(const Sample& sample, uint8_t* out) const {
  if (!outputs_uint8(sample)) fail("this transform gives float32 values, not uint8: " + to_json());
  const PreprocessPart& p = first();
  const ChannelView& c = input_of(p, kind_ == Kind::kImage, sample);
  if (kind_ == Kind::kImage) {
    transform_image(p, static_cast<const uint8_t*>(c.data), out);
  } else {
    std::memcpy(out, c.data, static_cast<size_t>(p.size));
  }
}

void Preprocess::apply(const Sample& sample, float* out) const {
  std::vector<uint8_t> pixels;
  for (const PreprocessPart& p : parts_) {
    const ChannelView& c = input_of(p, kind_ == Kind::kImage, sample);
    const int64_t n = p.output_size();
    const bool weighted = kind_ == Kind::kFused;
    if (p.image) {
      pixels.resize(n);
      transform_image(p, static_cast<const uint8_t*>(c.data), pixels.data());
      const double factor = weighted ? p.scale[0] * p.weight : 1, offset = weighted ? p.offset[0] : 0;
      if (p.normalize) {
        normalized_image(p, pixels.data(), offset, factor, out);
      } else {
        for (int64_t k = 0; k < n; ++k) out[k] = static_cast<float>((pixels[k] - offset) * factor);
      }
    } else if (weighted) {
      for (int64_t k = 0; k < n; ++k) out[k] = static_cast<float>((c.value(k) - p.offset_at(k)) * p.scale_at(k) * p.weight);
    } else {
      for (int64_t k = 0; k < n; ++k) out[k] = static_cast<float>(c.value(k));
    }
    out += n;
  }
}

namespace {

nlohmann::json part_json(const PreprocessPart& p, bool with_weights) {
  nlohmann::json j;
  if (p.image) {
    j = {{"kind", "image"},
         {"source", {p.source_height, p.source_width, p.source_channels}},
         {"gray", p.color.kind == ImageColor::Kind::kGray},
         {"size", {p.height, p.width}}};
    if (!p.crop.whole()) j["crop"] = {p.crop.top, p.crop.left, p.crop.height, p.crop.width};
    if (p.color.kind == ImageColor::Kind::kRedExcess || p.color.kind == ImageColor::Kind::kKey) {
      j["color"] = p.color.name();
    }
    if (p.normalize) j["normalize"] = true;
  } else {
    j = {{"kind", "vector"}, {"features", p.size}};
  }
  if (!p.channel.empty()) j["channel"] = p.channel;
  if (with_weights) {
    // one value for the whole part, or one per value
    j["offset"] = p.offset.size() == 1 ? nlohmann::json(p.offset[0]) : nlohmann::json(p.offset);
    j["scale"] = p.scale.size() == 1 ? nlohmann::json(p.scale[0]) : nlohmann::json(p.scale);
    j["weight"] = p.weight;
  }
  return j;
}

int64_t integer(const nlohmann::json& v) {
  if (!v.is_number_integer()) fail("expected an integer, got " + v.dump());
  return v.get<int64_t>();
}

int small(const nlohmann::json& v) {
  const int64_t i = integer(v);
  if (i < 0 || i > kMaxSide) fail("expected a size in [0, 32768], got " + std::to_string(i));
  return static_cast<int>(i);
}

double number(const nlohmann::json& j, const char* key, double fallback) {
  if (!j.contains(key)) return fallback;
  if (!j.at(key).is_number()) fail(std::string("expected a number for '") + key + "', got " + j.at(key).dump());
  return j.at(key).get<double>();
}

std::vector<double> numbers(const nlohmann::json& j, const char* key, double fallback) {
  if (!j.contains(key)) return {fallback};
  const auto& v = j.at(key);
  if (v.is_number()) return {v.get<double>()};
  if (!v.is_array() || v.empty()) fail(std::string("expected a number or a list of numbers for '") + key + "'");
  std::vector<double> out;
  for (const auto& x : v) {
    if (!x.is_number()) fail(std::string("expected numbers in '") + key + "', got " + x.dump());
    out.push_back(x.get<double>());
  }
  return out;
}

PreprocessPart part_from(const nlohmann::json& j) {
  const std::string kind = j.at("kind").get<std::string>();
  const std::string channel = j.value("channel", std::string());
  if (kind == "vector") {
    return Preprocess::vector_part(channel, integer(j.at("features")), numbers(j, "scale", 1), number(j, "weight", 1),
                                   numbers(j, "offset", 0));
  }
  if (kind == "image") {
    const auto& s = j.at("source");
    const auto& size = j.at("size");
    if (!s.is_array() || s.size() != 3 || !size.is_array() || size.size() != 2) fail("bad image shape");
    ImageCrop crop;
    if (j.contains("crop")) {
      const auto& c = j.at("crop");
      if (!c.is_array() || c.size() != 4) fail("expected crop [top, left, height, width], got " + c.dump());
      crop = {small(c[0]), small(c[1]), small(c[2]), small(c[3])};
      if (crop.whole()) fail("expected a crop of height >= 1, got " + c.dump());
    }
    ImageColor color(j.at("gray").get<bool>());
    if (j.contains("color")) {
      if (!j.at("color").is_string()) fail("expected a string for 'color', got " + j.at("color").dump());
      color = ImageColor::parse(j.at("color").get<std::string>());
      if (!color.converts() || color.kind == ImageColor::Kind::kGray || j.at("gray").get<bool>()) {
        fail("'color' names red_excess or a key (with gray false), got " + j.at("color").dump());
      }
    }
    bool normalize = false;
    if (j.contains("normalize")) {
      if (!j.at("normalize").is_boolean()) fail("expected true or false for 'normalize', got " + j.at("normalize").dump());
      normalize = j.at("normalize").get<bool>();
    }
    return Preprocess::image_part(channel, small(s[0]), small(s[1]), small(s[2]), color,
                                  small(size[0]), small(size[1]), number(j, "scale", 1), number(j, "weight", 1),
                                  number(j, "offset", 0), crop, normalize);
  }
  fail("unknown kind '" + kind + "' (expected vector, image or fused)");
}

}  // namespace

std::string Preprocess::to_json() const {
  if (kind_ != Kind::kFused) return part_json(first(), false).dump();
  nlohmann::json parts = nlohmann::json::array();
  for (const PreprocessPart& p : parts_) parts.push_back(part_json(p, true));
  return nlohmann::json{{"kind", "fused"}, {"parts", parts}}.dump();
}

Preprocess Preprocess::from_json(const std::string& text) {
  nlohmann::json j;
  try {
    try {
      j = detail::parse_json(text, 1 << 26, 5);
    } catch (const std::invalid_argument& e) {
      fail(e.what());
    }
    const std::string kind = j.at("kind").get<std::string>();
    if (kind == "fused") {
      std::vector<PreprocessPart> parts;
      for (const auto& p : j.at("parts")) parts.push_back(part_from(p));
      return fused(std::move(parts));
    }
    const PreprocessPart part = part_from(j);
    if (part.normalize) fail("'normalize' needs a fused transform (its values are not bytes)");
    if (part.image) {
      return image(part.source_height, part.source_width, part.source_channels, part.color, part.height, part.width,
                   part.channel, part.crop);
    }
    return vector(part.size, part.channel);
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("not a preprocessing description (") + e.what() + ")");
  }
}

}  // namespace mlr
