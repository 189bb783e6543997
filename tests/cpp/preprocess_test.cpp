// Tests Preprocess (preprocess.h): validation messages, the image transform against
// OpenCV and brute-force formulas, and the JSON form.
#include "mlr/preprocess.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "test_data.h"

namespace mlr {
namespace {

using testing::Rng;
using testing::throws_with;

std::vector<uint8_t> random_image(int height, int width, int channels, uint64_t seed) {
  Rng rng(seed);
  std::vector<uint8_t> pixels(static_cast<size_t>(height) * width * channels);
  for (auto& p : pixels) p = static_cast<uint8_t>(rng.integer(0, 255));
  return pixels;
}

// runs the transform into a buffer with guard bytes after the output, checks that
// exactly output_size() bytes were written and the input was left alone
std::vector<uint8_t> run_transform(const Preprocess& p, const std::vector<uint8_t>& image) {
  const std::vector<uint8_t> before = image;
  std::vector<uint8_t> out(static_cast<size_t>(p.output_size()) + 16, 0xCD);
  p.apply(image.data(), p.source_height(), p.source_width(), p.source_channels(), out.data());
  for (size_t i = static_cast<size_t>(p.output_size()); i < out.size(); ++i) {
    EXPECT_EQ(out[i], 0xCD) << "byte " << i << " after the output was written";
  }
  EXPECT_EQ(image, before) << "the input image was changed";
  out.resize(static_cast<size_t>(p.output_size()));
  return out;
}

std::vector<uint8_t> bytes_of(const cv::Mat& m) {
  EXPECT_TRUE(m.isContinuous());
  return std::vector<uint8_t>(m.data, m.data + m.total() * m.elemSize());
}

// sizes, channels and the kinds
TEST(Preprocess, SizesOfEachKind) {
  const Preprocess v = Preprocess::vector(17);
  EXPECT_EQ(v.kind(), Preprocess::Kind::kVector);
  EXPECT_FALSE(v.is_image());
  EXPECT_EQ(v.input_size(), 17);
  EXPECT_EQ(v.output_size(), 17);
  const Preprocess g = Preprocess::image(48, 64, 3, true, 12, 16);
  EXPECT_TRUE(g.is_image());
  EXPECT_EQ(g.input_size(), 48 * 64 * 3);
  EXPECT_EQ(g.output_size(), 12 * 16);
  EXPECT_EQ(g.channels(), 1);
  const Preprocess c = Preprocess::image(48, 64, 3, false);
  EXPECT_EQ(c.height(), 48);
  EXPECT_EQ(c.width(), 64);
  EXPECT_EQ(c.channels(), 3);
  EXPECT_EQ(c.output_size(), 48 * 64 * 3);
  EXPECT_EQ(Preprocess().output_size(), 0);
}

// every bad argument is an invalid_argument that names it
TEST(Preprocess, ValidationMessages) {
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::vector(0); }, "at least 1 feature, got 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::vector(-3); }, "got -3"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(0, 10, 3, false); }, "got 0 x 10"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(10, -1, 3, false); }, "got 10 x -1"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([] { Preprocess::image(40000, 10, 3, false); }, "got 40000 x 10"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(10, 10, 2, false); },
                                                 "1 or 3 channels, got 2"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(10, 10, 4, false); }, "got 4"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(10, 10, 1, true); },
                                                 "gray conversion needs 3 channels, got 1"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([] { Preprocess::image(10, 10, 3, false, 5, 0); }, "got 5 x 0"));
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([] { Preprocess::image(10, 10, 3, false, -5, 5); }, "got -5 x 5"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(10, 10, 3, false, 5, 40000); },
                                                 "got 5 x 40000"));
  // apply() checks the kind and the shape it is given
  uint8_t buffer[64] = {};
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { Preprocess::vector(4).apply(buffer, 2, 2, 1, buffer); }, "needs an image transform"));
  const Preprocess p = Preprocess::image(4, 6, 3, false);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { p.apply(buffer, 4, 5, 3, buffer); },
                                                 "expected an image of 4 x 6 x 3, got 4 x 5 x 3"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { p.apply(buffer, 4, 6, 1, buffer); }, "got 4 x 6 x 1"));
}

// gray conversion: the same bytes as cv::cvtColor(RGB2GRAY), and within one level of
// the luma formula 0.299 R + 0.587 G + 0.114 B
TEST(Preprocess, GrayMatchesCvtColor) {
  const int h = 37, w = 53;
  const std::vector<uint8_t> rgb = random_image(h, w, 3, 1);
  const std::vector<uint8_t> got = run_transform(Preprocess::image(h, w, 3, true), rgb);
  cv::Mat gray;
  cv::cvtColor(cv::Mat(h, w, CV_8UC3, const_cast<uint8_t*>(rgb.data())), gray, cv::COLOR_RGB2GRAY);
  EXPECT_EQ(got, bytes_of(gray));
  for (int i = 0; i < h * w; ++i) {
    const double luma = 0.299 * rgb[3 * i] + 0.587 * rgb[3 * i + 1] + 0.114 * rgb[3 * i + 2];
    ASSERT_NEAR(got[i], luma, 1.0) << "pixel " << i;
  }
}

// area resize: the same bytes as cv::resize(INTER_AREA), gray and colour, shrinking
// by integer and non-integer factors and growing; an integer factor is the block
// mean (within rounding)
TEST(Preprocess, ResizeMatchesInterArea) {
  struct Case {
    int h, w, channels;
    bool gray;
    int out_h, out_w;
  };
  const Case cases[] = {{40, 60, 1, false, 20, 30}, {37, 53, 3, false, 10, 14}, {37, 53, 3, true, 10, 14},
                        {48, 64, 3, true, 12, 16},  {9, 7, 1, false, 20, 15},   {30, 40, 3, false, 30, 20}};
  uint64_t seed = 2;
  for (const Case& c : cases) {
    SCOPED_TRACE(std::to_string(c.h) + " x " + std::to_string(c.w) + " x " + std::to_string(c.channels) +
                 (c.gray ? " gray" : "") + " -> " + std::to_string(c.out_h) + " x " +
                 std::to_string(c.out_w));
    const std::vector<uint8_t> image = random_image(c.h, c.w, c.channels, seed++);
    const Preprocess p = Preprocess::image(c.h, c.w, c.channels, c.gray, c.out_h, c.out_w);
    const std::vector<uint8_t> got = run_transform(p, image);
    cv::Mat in(c.h, c.w, CV_8UC(c.channels), const_cast<uint8_t*>(image.data())), converted = in, expected;
    if (c.gray) cv::cvtColor(in, converted, cv::COLOR_RGB2GRAY);
    cv::resize(converted, expected, cv::Size(c.out_w, c.out_h), 0, 0, cv::INTER_AREA);
    EXPECT_EQ(got, bytes_of(expected));
    if (!c.gray && c.h % c.out_h == 0 && c.w % c.out_w == 0) {
      const int fy = c.h / c.out_h, fx = c.w / c.out_w, ch = c.channels;
      for (int y = 0; y < c.out_h; ++y) {
        for (int x = 0; x < c.out_w; ++x) {
          for (int k = 0; k < ch; ++k) {
            double sum = 0;
            for (int dy = 0; dy < fy; ++dy) {
              for (int dx = 0; dx < fx; ++dx) sum += image[((y * fy + dy) * c.w + x * fx + dx) * ch + k];
            }
            ASSERT_NEAR(got[(y * c.out_w + x) * ch + k], sum / (fx * fy), 0.5 + 1e-9)
                << "(" << y << ", " << x << ", " << k << ")";
          }
        }
      }
    }
  }
}

// the source size is kept when no output size is given: colour is copied as is
TEST(Preprocess, KeepingTheSizeCopies) {
  const std::vector<uint8_t> image = random_image(5, 7, 3, 9);
  EXPECT_EQ(run_transform(Preprocess::image(5, 7, 3, false), image), image);
  const std::vector<uint8_t> gray = random_image(5, 7, 1, 10);
  EXPECT_EQ(run_transform(Preprocess::image(5, 7, 1, false, 5, 7), gray), gray);
}

// JSON: to_json is one line and from_json(to_json(p)) == p for every kind
// a crop reads only its rectangle: the same bytes as cropping the image by hand and
// transforming that; the output size defaults to the crop's; it survives JSON; a crop
// outside the image is refused
TEST(Preprocess, CropReadsItsRectangle) {
  const int h = 40, w = 60;
  const std::vector<uint8_t> rgb = random_image(h, w, 3, 7);
  const ImageCrop crop{10, 20, 24, 32};
  std::vector<uint8_t> cropped;
  for (int y = crop.top; y < crop.top + crop.height; ++y) {
    const uint8_t* row = rgb.data() + (static_cast<size_t>(y) * w + crop.left) * 3;
    cropped.insert(cropped.end(), row, row + crop.width * 3);
  }
  for (bool gray : {false, true}) {
    for (int size : {0, 8}) {
      const Preprocess with = Preprocess::image(h, w, 3, gray, size, size * 2, "camera", crop);
      EXPECT_EQ(with.height(), size ? size : crop.height);
      EXPECT_EQ(with.width(), size ? size * 2 : crop.width);
      const Preprocess by_hand = Preprocess::image(crop.height, crop.width, 3, gray, size, size * 2);
      EXPECT_EQ(run_transform(with, rgb), run_transform(by_hand, cropped)) << "gray " << gray << " size " << size;
      const Preprocess back = Preprocess::from_json(with.to_json());
      EXPECT_EQ(back, with) << with.to_json();
      EXPECT_NE(with.to_json().find("\"crop\":[10,20,24,32]"), std::string::npos) << with.to_json();
    }
  }
  const PreprocessPart part = Preprocess::image_part("camera", h, w, 3, true, 0, 0, 1.0 / 255, 1, 0, crop);
  const Preprocess fused = Preprocess::fused({part, Preprocess::vector_part("fork", 1)});
  EXPECT_EQ(Preprocess::from_json(fused.to_json()), fused);
  EXPECT_EQ(fused.output_size(), 24 * 32 + 1);
  for (const ImageCrop& bad : {ImageCrop{-1, 0, 5, 5}, ImageCrop{0, 0, 41, 5}, ImageCrop{30, 0, 11, 5},
                               ImageCrop{0, 50, 5, 11}, ImageCrop{0, 0, 5, 0}}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Preprocess::image(h, w, 3, true, 0, 0, "", bad); },
                                                   "inside the 40 x 60 image"));
  }
  EXPECT_THROW(Preprocess::from_json(R"({"crop":[0,0,5],"gray":true,"kind":"image","size":[5,5],"source":[40,60,3]})"),
               std::invalid_argument);
}

// red excess and the colour key against per-pixel formulas, their names, JSON and
// the interchange of parts reading one channel twice
TEST(Preprocess, ColorConversionsMatchTheirFormulas) {
  const int h = 30, w = 40;
  std::vector<uint8_t> rgb = random_image(h, w, 3, 11);
  for (int k = 0; k < 50; ++k) {  // some pixels near and on the key colour
    uint8_t* px = rgb.data() + static_cast<size_t>(k * 23 % (h * w)) * 3;
    px[0] = static_cast<uint8_t>(184 + k % 9 - 4), px[1] = static_cast<uint8_t>(146 + k % 7 - 3),
    px[2] = static_cast<uint8_t>(94 + k % 11 - 5);
  }
  std::vector<uint8_t> excess(h * w), key(h * w);
  for (int i = 0; i < h * w; ++i) {
    const uint8_t* px = rgb.data() + static_cast<size_t>(i) * 3;
    excess[i] = static_cast<uint8_t>(std::max(0, px[0] - px[2]));
    const bool in = std::abs(px[0] - 184) <= 3 && std::abs(px[1] - 146) <= 3 && std::abs(px[2] - 94) <= 3;
    key[i] = in ? 255 : 0;
  }
  const Preprocess red = Preprocess::image(h, w, 3, ImageColor::red_excess());
  EXPECT_EQ(red.channels(), 1);
  EXPECT_EQ(red.output_size(), h * w);
  EXPECT_EQ(run_transform(red, rgb), excess);
  const Preprocess keyed = Preprocess::image(h, w, 3, ImageColor::color_key(184, 146, 94, 3));
  const std::vector<uint8_t> got = run_transform(keyed, rgb);
  EXPECT_EQ(got, key);
  EXPECT_GT(std::count(got.begin(), got.end(), 255), 5);
  // a key at the ends of the range matches what is within the tolerance, no wrap-around
  std::vector<uint8_t> ends = {0, 0, 0, 2, 2, 2, 3, 0, 0, 255, 255, 255, 250, 255, 255};
  EXPECT_EQ(run_transform(Preprocess::image(1, 5, 3, ImageColor::color_key(0, 0, 0, 2)), ends),
            (std::vector<uint8_t>{255, 255, 0, 0, 0}));
  EXPECT_EQ(run_transform(Preprocess::image(1, 5, 3, ImageColor::color_key(255, 255, 255, 4)), ends),
            (std::vector<uint8_t>{0, 0, 0, 255, 0}));
  // then the crop and the resize, as for gray
  const ImageCrop crop{4, 8, 20, 24};
  const Preprocess small = Preprocess::image(h, w, 3, ImageColor::red_excess(), 5, 6, "camera", crop);
  cv::Mat whole(h, w, CV_8UC1, excess.data()), resized;
  cv::resize(whole(cv::Rect(8, 4, 24, 20)), resized, cv::Size(6, 5), 0, 0, cv::INTER_AREA);
  EXPECT_EQ(run_transform(small, rgb), bytes_of(resized));

  for (const ImageColor& c : {ImageColor(false), ImageColor(true), ImageColor::red_excess(),
                              ImageColor::color_key(184, 146, 94, 4), ImageColor::color_key(0, 255, 7, 0)}) {
    EXPECT_EQ(ImageColor::parse(c.name()), c) << c.name();
    const Preprocess p = Preprocess::image(h, w, 3, c, 10, 10, "camera", crop);
    EXPECT_EQ(Preprocess::from_json(p.to_json()), p) << p.to_json();
  }
  EXPECT_NE(keyed.to_json().find(R"("color":"key:184,146,94,3")"), std::string::npos) << keyed.to_json();
  EXPECT_NE(red.to_json().find(R"("gray":false)"), std::string::npos) << red.to_json();
  for (const std::string bad : {"", "grey", "key:", "key:1,2,3", "key:1,2,3,4,5", "key:256,0,0,1", "key:-1,0,0,1",
                                "key:1,2,3,4x", "key: 1,2,3,4", "red"}) {
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { ImageColor::parse(bad); }, "expected a colour conversion") ||
                throws_with<std::invalid_argument>([&] { ImageColor::parse(bad); }, "in [0, 255]"))
        << bad;
  }
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Preprocess::image(4, 4, 1, ImageColor::red_excess()); },
                                                 "red_excess conversion needs 3 channels"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] { Preprocess::from_json(R"({"color":"gray","gray":false,"kind":"image","size":[2,2],"source":[4,4,3]})"); },
      "'color' names red_excess or a key"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] { Preprocess::from_json(R"({"color":"red_excess","gray":true,"kind":"image","size":[2,2],"source":[4,4,3]})"); },
      "'color' names red_excess or a key"));

  // one channel read twice: the key at low resolution beside a full-resolution crop
  const Preprocess views = Preprocess::fused(
      {Preprocess::image_part("camera", h, w, 3, ImageColor::color_key(184, 146, 94, 3), 6, 8),
       Preprocess::image_part("camera", h, w, 3, ImageColor::red_excess(), 0, 0, 1.0 / 255, 1, 0, crop),
       Preprocess::vector_part("fork", 1)});
  EXPECT_EQ(views.output_size(), 6 * 8 + 20 * 24 + 1);
  EXPECT_EQ(Preprocess::from_json(views.to_json()), views);
  const PreprocessPart twice = Preprocess::image_part("camera", h, w, 3, true, 6, 8);
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Preprocess::fused({twice, twice}); },
                                                 "parts 0 and 1 (channel 'camera') are the same"));
}

TEST(Preprocess, JsonRoundTrip) {
  for (const Preprocess& p :
       {Preprocess::vector(1), Preprocess::vector(630000), Preprocess::image(480, 640, 3, true, 60, 80),
        Preprocess::image(480, 640, 3, false), Preprocess::image(7, 9, 1, false, 3, 2)}) {
    const std::string json = p.to_json();
    SCOPED_TRACE(json);
    EXPECT_EQ(json.find('\n'), std::string::npos);
    const Preprocess back = Preprocess::from_json(json);
    EXPECT_EQ(back, p);
    EXPECT_EQ(back.to_json(), json);
  }
  EXPECT_EQ(Preprocess::from_json(R"({"kind":"image","source":[480,640,3],"gray":true,"size":[60,80]})"),
            Preprocess::image(480, 640, 3, true, 60, 80));
  EXPECT_NE(Preprocess::image(4, 4, 3, true), Preprocess::image(4, 4, 3, false));
}

// anything that is not a valid description is an invalid_argument
TEST(Preprocess, BadJsonIsInvalidArgument) {
  const std::string image_ok = R"({"kind":"image","source":[4,4,3],"gray":false,"size":[2,2]})";
  ASSERT_NO_THROW(Preprocess::from_json(image_ok));
  const std::pair<std::string, std::string> cases[] = {
      {"", "not valid JSON"},
      {"{", "not valid JSON"},
      {"[]", "not a preprocessing description"},
      {"null", "not a preprocessing description"},
      {"42", "not a preprocessing description"},
      {R"({"kind":5})", "not a preprocessing description"},
      {R"({"kind":"matrix"})", "unknown kind 'matrix'"},
      {R"({"kind":"vector"})", "not a preprocessing description"},
      {R"({"kind":"vector","features":0})", "got 0"},
      {R"({"kind":"vector","features":"ten"})", "expected an integer, got \"ten\""},
      {R"({"kind":"vector","features":10.7})", "expected an integer, got 10.7"},
      {R"({"kind":"image","source":[4,4],"gray":false,"size":[2,2]})", "bad image shape"},
      {R"({"kind":"image","source":"abc","gray":false,"size":[2,2]})", "bad image shape"},
      {R"({"kind":"image","source":[4,4,3],"gray":"no","size":[2,2]})", "not a preprocessing description"},
      {R"({"kind":"image","source":[4,4,1],"gray":true,"size":[2,2]})", "gray conversion needs 3 channels"},
      {R"({"kind":"image","source":[4,4,3],"gray":false,"size":[0,2]})", "got 0 x 2"},
      {R"({"kind":"image","source":[4,4,3],"gray":false})", "not a preprocessing description"},
      {std::string(10, '[') + std::string(10, ']'), "nests deeper than 5"},
      {image_ok + std::string((1 << 26) + 1, ' '), "expected at most 67108864"},
  };
  for (const auto& c : cases) {
    const std::string& json = c.first;  // not a structured binding: the lambda captures it (clang < 16)
    EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Preprocess::from_json(json); }, c.second)) << json;
  }
}

}  // namespace
}  // namespace mlr

namespace mlr {
namespace {

std::vector<float> run_fused(const Preprocess& p, const std::vector<uint8_t>& image, int h, int w, int c) {
  Sample s;
  s.add_image("camera", h, w, c, image.data());
  std::vector<float> out(static_cast<size_t>(p.output_size()));
  p.apply(s, out.data());
  return out;
}

// normalisation: each output channel per image to mean 0 and standard deviation 1,
// before offset, scale and weight; a gain per channel (a light's level and colour)
// cancels to within the rounding of the gained bytes; a flat channel gives 0
TEST(Preprocess, NormalizeStandardisesEachChannelPerImage) {
  const int h = 12, w = 16;
  const std::vector<uint8_t> rgb = random_image(h, w, 3, 5);
  const auto part = [&](ImageColor color, bool normalize, double scale = 1.0, double weight = 1.0) {
    return Preprocess::fused({Preprocess::image_part("camera", h, w, 3, color, 6, 8, scale, weight, 0.0, {},
                                                     normalize)});
  };
  const std::vector<float> x = run_fused(part(ImageColor(false), true), rgb, h, w, 3);
  ASSERT_EQ(x.size(), 6u * 8 * 3);
  for (int c = 0; c < 3; ++c) {
    double sum = 0, sum2 = 0;
    for (int i = 0; i < 48; ++i) sum += x[i * 3 + c], sum2 += double(x[i * 3 + c]) * x[i * 3 + c];
    EXPECT_NEAR(sum / 48, 0.0, 1e-5);
    EXPECT_NEAR(sum2 / 48, 1.0, 1e-4);
  }
  // against the formula, after the same resize
  const std::vector<float> raw = run_fused(part(ImageColor(false), false, 1.0), rgb, h, w, 3);
  for (int c = 0; c < 3; ++c) {
    double mean = 0, var = 0;
    for (int i = 0; i < 48; ++i) mean += raw[i * 3 + c] / 48;
    for (int i = 0; i < 48; ++i) var += (raw[i * 3 + c] - mean) * (raw[i * 3 + c] - mean) / 48;
    for (int i = 0; i < 48; ++i) EXPECT_NEAR(x[i * 3 + c], (raw[i * 3 + c] - mean) / std::sqrt(var), 1e-4);
  }
  // scale and weight apply after it
  const std::vector<float> scaled = run_fused(part(ImageColor(false), true, 0.5, 3.0), rgb, h, w, 3);
  for (size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(scaled[i], 1.5f * x[i], 1e-5);
  // a gain per channel, with the bytes rounded: the features barely move
  std::vector<uint8_t> warm = rgb;
  for (size_t i = 0; i < warm.size(); ++i) {
    const double gain = i % 3 == 0 ? 0.9 : i % 3 == 1 ? 0.75 : 0.55;
    warm[i] = static_cast<uint8_t>(std::lround(rgb[i] * gain));
  }
  const std::vector<float> y = run_fused(part(ImageColor(false), true), warm, h, w, 3);
  double diff = 0;
  for (size_t i = 0; i < x.size(); ++i) diff = std::max(diff, double(std::abs(x[i] - y[i])));
  EXPECT_LT(diff, 0.05);
  const std::vector<float> unnormalized = run_fused(part(ImageColor(false), false), warm, h, w, 3);
  double moved = 0;
  for (size_t i = 0; i < raw.size(); ++i) moved = std::max(moved, double(std::abs(raw[i] - unnormalized[i])));
  EXPECT_GT(moved, 50.0);
  // a flat image: zeros, not NaN
  const std::vector<float> flat = run_fused(part(ImageColor(true), true), std::vector<uint8_t>(h * w * 3, 77), h, w, 3);
  for (float v : flat) EXPECT_EQ(v, 0.0f);
}

TEST(Preprocess, NormalizeIsSavedAndNeedsAFusedTransform) {
  const Preprocess p = Preprocess::fused(
      {Preprocess::image_part("camera", 12, 16, 3, ImageColor(true), 6, 8, 1.0, 1.0, 0.0, {}, true),
       Preprocess::image_part("camera", 12, 16, 3, ImageColor(true), 6, 8, 1.0, 1.0, 0.0, {}, false)});
  EXPECT_NE(p.to_json().find(R"("normalize":true)"), std::string::npos) << p.to_json();
  const Preprocess back = Preprocess::from_json(p.to_json());
  EXPECT_EQ(back, p);
  EXPECT_TRUE(back.parts()[0].normalize);
  EXPECT_FALSE(back.parts()[1].normalize);  // the two differ by it alone: both allowed
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] {
        Preprocess::from_json(R"({"kind":"image","source":[4,4,3],"gray":true,"size":[2,2],"normalize":true})");
      },
      "'normalize' needs a fused transform"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [] {
        Preprocess::from_json(
            R"({"kind":"fused","parts":[{"kind":"image","channel":"c","source":[4,4,3],"gray":true,"size":[2,2],"normalize":1}]})");
      },
      "expected true or false for 'normalize'"));
}

}  // namespace
}  // namespace mlr
