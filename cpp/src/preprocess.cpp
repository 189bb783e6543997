// Preprocess: validation, the image transform (gray, area resize) and its JSON form.
#include "mlr/preprocess.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "json_text.h"

namespace mlr {
namespace {

[[noreturn]] void fail(const std::string& message) {
  throw std::invalid_argument("Preprocess: " + message);
}

constexpr int kMaxSide = 1 << 15;

}  // namespace

Preprocess Preprocess::vector(int64_t n_features) {
  if (n_features < 1) fail("expected a vector of at least 1 feature, got " + std::to_string(n_features));
  Preprocess p;
  p.kind_ = Kind::kVector;
  p.n_features_ = n_features;
  return p;
}

Preprocess Preprocess::image(int source_height, int source_width, int source_channels, bool gray,
                             int height, int width) {
  if (source_height < 1 || source_width < 1 || source_height > kMaxSide || source_width > kMaxSide) {
    fail("expected an image size in [1, 32768], got " + std::to_string(source_height) + " x " +
         std::to_string(source_width));
  }
  if (source_channels != 1 && source_channels != 3) {
    fail("expected 1 or 3 channels, got " + std::to_string(source_channels));
  }
  if (gray && source_channels != 3) fail("gray conversion needs 3 channels, got 1");
  if (height < 0 || width < 0 || height > kMaxSide || width > kMaxSide || (height == 0) != (width == 0)) {
    fail("expected an output size in [1, 32768] (or 0 x 0 for the source size), got " +
         std::to_string(height) + " x " + std::to_string(width));
  }
  Preprocess p;
  p.kind_ = Kind::kImage;
  p.source_height_ = source_height;
  p.source_width_ = source_width;
  p.source_channels_ = source_channels;
  p.gray_ = gray;
  p.height_ = height == 0 ? source_height : height;
  p.width_ = width == 0 ? source_width : width;
  p.n_features_ = int64_t{p.height_} * p.width_ * p.channels();
  return p;
}

int64_t Preprocess::input_size() const noexcept {
  return kind_ == Kind::kVector ? n_features_
                                : int64_t{source_height_} * source_width_ * source_channels_;
}

int64_t Preprocess::output_size() const noexcept { return n_features_; }

void Preprocess::apply(const uint8_t* image, int height, int width, int channels, uint8_t* out) const {
  if (kind_ != Kind::kImage) fail("apply() needs an image transform, this one is a plain vector");
  if (height != source_height_ || width != source_width_ || channels != source_channels_) {
    fail("expected an image of " + std::to_string(source_height_) + " x " + std::to_string(source_width_) +
         " x " + std::to_string(source_channels_) + ", got " + std::to_string(height) + " x " +
         std::to_string(width) + " x " + std::to_string(channels));
  }
  const cv::Mat in(height, width, CV_8UC(channels), const_cast<uint8_t*>(image));
  cv::Mat converted;  // never convert into `in`: it is the caller's image
  if (gray_) {
    cv::cvtColor(in, converted, cv::COLOR_RGB2GRAY);
  } else {
    converted = in;
  }
  cv::Mat result(height_, width_, CV_8UC(this->channels()), out);
  if (height_ == height && width_ == width) {
    converted.copyTo(result);
  } else {
    cv::resize(converted, result, result.size(), 0, 0, cv::INTER_AREA);
  }
  if (result.data != out) fail("internal error: the transform did not write in place");
}

std::string Preprocess::to_json() const {
  nlohmann::json j;
  if (kind_ == Kind::kVector) {
    j = {{"kind", "vector"}, {"features", n_features_}};
  } else {
    j = {{"kind", "image"},
         {"source", {source_height_, source_width_, source_channels_}},
         {"gray", gray_},
         {"size", {height_, width_}}};
  }
  return j.dump();
}

Preprocess Preprocess::from_json(const std::string& text) {
  nlohmann::json j;
  try {
    try {
      j = detail::parse_json(text, 4096, 4);
    } catch (const std::invalid_argument& e) {
      fail(e.what());
    }
    const std::string kind = j.at("kind").get<std::string>();
    auto integer = [](const nlohmann::json& v) {
      if (!v.is_number_integer()) fail("expected an integer, got " + v.dump());
      return v.get<int64_t>();
    };
    auto small = [&](const nlohmann::json& v) {
      const int64_t i = integer(v);
      if (i < 0 || i > kMaxSide) fail("expected a size in [0, 32768], got " + std::to_string(i));
      return static_cast<int>(i);
    };
    if (kind == "vector") return vector(integer(j.at("features")));
    if (kind == "image") {
      const auto& s = j.at("source");
      const auto& size = j.at("size");
      if (!s.is_array() || s.size() != 3 || !size.is_array() || size.size() != 2) fail("bad image shape");
      return image(small(s[0]), small(s[1]), small(s[2]), j.at("gray").get<bool>(), small(size[0]),
                   small(size[1]));
    }
    fail("unknown kind '" + kind + "' (expected vector or image)");
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("not a preprocessing description (") + e.what() + ")");
  }
}

}  // namespace mlr
