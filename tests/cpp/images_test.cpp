// Tests image files in and out (images.h): RGB/gray round trips through OpenCV's
// codecs, the errors of each kind, and load_images() against one-by-one decoding.
#include "mlr/images.h"

#include <gtest/gtest.h>

#include <cerrno>
#include <opencv2/imgcodecs.hpp>

#include "mlr/error.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::Rng;
using testing::throws_with;

std::vector<uint8_t> random_pixels(int height, int width, int channels, uint64_t seed) {
  Rng rng(seed);
  std::vector<uint8_t> pixels(static_cast<size_t>(height) * width * channels);
  for (auto& p : pixels) p = static_cast<uint8_t>(rng.integer(0, 255));
  return pixels;
}

// lossless formats give the pixels back, in RGB order, and the caller's pixels are
// not touched by writing
TEST(Images, WriteReadRoundTrip) {
  testing::TempDir dir;
  for (const char* name : {"a.png", "b.bmp", "c.tiff"}) {
    for (int channels : {1, 3}) {
      SCOPED_TRACE(std::string(name) + ", " + std::to_string(channels) + " channels");
      const std::vector<uint8_t> pixels = random_pixels(13, 21, channels, static_cast<uint64_t>(channels));
      const std::vector<uint8_t> before = pixels;
      const std::string path = dir.file(name);
      write_image(path, pixels.data(), 13, 21, channels);
      EXPECT_EQ(pixels, before) << "write_image changed the caller's pixels";
      const Image back = read_image(path);
      EXPECT_EQ(back.height, 13);
      EXPECT_EQ(back.width, 21);
      EXPECT_EQ(back.channels, channels);
      EXPECT_EQ(back.pixels, pixels);
    }
  }
  // the channel order on disk is OpenCV's BGR: a red RGB pixel is (0, 0, 255) to OpenCV
  const uint8_t red[3] = {255, 0, 0};
  write_image(dir.file("red.png"), red, 1, 1, 3);
  const cv::Mat bgr = cv::imread(dir.file("red.png"), cv::IMREAD_COLOR);
  ASSERT_EQ(bgr.channels(), 3);
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 255));
  EXPECT_EQ(read_image(dir.file("red.png")).pixels, std::vector<uint8_t>(red, red + 3));
}

// alpha is dropped; 16-bit images are refused
TEST(Images, AlphaAndDepth) {
  testing::TempDir dir;
  cv::Mat bgra(2, 3, CV_8UC4, cv::Scalar(10, 20, 30, 40));
  ASSERT_TRUE(cv::imwrite(dir.file("alpha.png"), bgra));
  const Image rgb = read_image(dir.file("alpha.png"));
  EXPECT_EQ(rgb.channels, 3);
  EXPECT_EQ(std::vector<uint8_t>(rgb.pixels.begin(), rgb.pixels.begin() + 3),
            (std::vector<uint8_t>{30, 20, 10}));
  cv::Mat deep(2, 3, CV_16UC1, cv::Scalar(1000));
  ASSERT_TRUE(cv::imwrite(dir.file("deep.png"), deep));
  EXPECT_TRUE(throws_with<FormatError>([&] { read_image(dir.file("deep.png")); },
                                       "expected an 8-bit image, got 16-bit"));
}

// every failure has its type and names the file
TEST(Images, Errors) {
  testing::TempDir dir;
  try {
    read_image(dir.file("missing.png"));
    ADD_FAILURE() << "no exception";
  } catch (const IoError& e) {
    EXPECT_EQ(e.error_code(), ENOENT);
    EXPECT_EQ(e.path(), dir.file("missing.png"));
  }
  testing::write_bytes(dir.file("empty.png"), "");
  EXPECT_TRUE(
      throws_with<FormatError>([&] { read_image(dir.file("empty.png")); }, "empty file, expected an image"));
  testing::write_bytes(dir.file("text.png"), "this is not an image at all");
  EXPECT_TRUE(throws_with<FormatError>([&] { read_image(dir.file("text.png")); },
                                       dir.file("text.png") + ": not a PNG, JPEG, BMP, PNM, TIFF or WebP image"));
  // formats mlr does not read never reach OpenCV's decoders: a JPEG 2000 codestream, OpenEXR
  for (const std::string& magic : {std::string("\xff\x4f\xff\x51", 4), std::string("\x76\x2f\x31\x01", 4)}) {
    EXPECT_TRUE(throws_with<FormatError>([&] { decode_image(magic + std::string(64, '\0'), "x"); }, "not a PNG"));
  }
  EXPECT_TRUE(throws_with<FormatError>([&] { decode_image("\x89PNG\r\n\x1a\n" + std::string(40, 'x'), "cut.png"); },
                                       "cut.png: not a decodable image"));
  EXPECT_TRUE(throws_with<FormatError>([&] { read_image(dir.path().string()); }, "not a regular file"));
  const uint8_t pixel[3] = {1, 2, 3};
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { write_image(dir.file("x.png"), pixel, 1, 1, 2); },
                                                 "got 1 x 1 x 2"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { write_image(dir.file("x.png"), pixel, 0, 1, 3); },
                                                 "got 0 x 1 x 3"));
  EXPECT_THROW(write_image(dir.file("no/such/folder/x.png"), pixel, 1, 1, 3), IoError);
}

// load_images: file i becomes row i, equal to decoding it and applying the
// transform alone; progress only goes forward
TEST(Images, LoadImagesMatchesOneByOne) {
  testing::TempDir dir;
  const int count = 23;
  std::vector<std::string> paths;
  for (int i = 0; i < count; ++i) {
    paths.push_back(dir.file("frame" + std::to_string(i) + ".png"));
    const std::vector<uint8_t> pixels = random_pixels(24, 32, 3, 100 + static_cast<uint64_t>(i));
    write_image(paths.back(), pixels.data(), 24, 32, 3);
  }
  const Preprocess p = Preprocess::image(24, 32, 3, true, 12, 16);
  std::vector<uint8_t> out(static_cast<size_t>(count * p.output_size()) + 8, 0xEE);
  std::vector<double> seen;
  load_images(paths, p, out.data(), [&](double f) { seen.push_back(f); });
  for (int i = 0; i < count; ++i) {
    const Image image = read_image(paths[i]);
    std::vector<uint8_t> expected(static_cast<size_t>(p.output_size()));
    p.apply(image.pixels.data(), image.height, image.width, image.channels, expected.data());
    EXPECT_TRUE(std::equal(expected.begin(), expected.end(), out.begin() + i * p.output_size()))
        << "row " << i;
  }
  for (size_t i = static_cast<size_t>(count * p.output_size()); i < out.size(); ++i) ASSERT_EQ(out[i], 0xEE);
  ASSERT_FALSE(seen.empty());
  for (size_t i = 0; i < seen.size(); ++i) {
    EXPECT_GT(seen[i], 0.0);
    EXPECT_LE(seen[i], 1.0);
    if (i > 0) {
      EXPECT_GE(seen[i], seen[i - 1]);
    }
  }
  // a vector transform is refused; an image of another shape names its file
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { load_images(paths, Preprocess::vector(5), out.data()); }, "expected an image preprocessing"));
  const std::vector<uint8_t> small = random_pixels(10, 10, 3, 7);
  write_image(paths[5], small.data(), 10, 10, 3);
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { load_images(paths, p, out.data()); },
      paths[5] + ": Preprocess: expected an image of 24 x 32 x 3, got 10 x 10 (its header)"));
}

// progress ends at 1 when all files are loaded, also when a thread other than the
// caller finishes last: four frames that decode quickly (BMP), then four that decode
// slowly (PNG of noise), which a second thread takes while the caller is still busy
TEST(Images, LoadImagesProgressReachesOne) {
  testing::TempDir dir;
  const int side = 600;
  std::vector<std::string> paths;
  for (int i = 0; i < 8; ++i) {
    paths.push_back(dir.file("frame" + std::to_string(i) + (i < 4 ? ".bmp" : ".png")));
    const std::vector<uint8_t> pixels = random_pixels(side, side, 3, static_cast<uint64_t>(i));
    write_image(paths.back(), pixels.data(), side, side, 3);
  }
  const Preprocess p = Preprocess::image(side, side, 3, true, 10, 10);
  std::vector<uint8_t> out(paths.size() * static_cast<size_t>(p.output_size()));
  std::vector<double> seen;
  load_images(paths, p, out.data(), [&](double f) { seen.push_back(f); });
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back(), 1.0) << "the last report of " << seen.size();
}

// "naming the first bad file": with many bad files, the error is about the first
// of them in the list, whichever thread meets a bad file first
TEST(Images, LoadImagesNamesTheFirstBadFile) {
  testing::TempDir dir;
  // three large good frames, then only bad ones: a second thread reaches a bad file
  // while the first is still decoding the good ones
  std::vector<std::string> paths;
  const int side = 700;
  for (int i = 0; i < 3; ++i) {
    paths.push_back(dir.file("good" + std::to_string(i) + ".png"));
    const std::vector<uint8_t> pixels = random_pixels(side, side, 3, static_cast<uint64_t>(i));
    write_image(paths.back(), pixels.data(), side, side, 3);
  }
  for (int i = 3; i < 40; ++i) {
    paths.push_back(dir.file("bad" + std::to_string(i) + ".png"));
    testing::write_bytes(paths.back(), "\x89PNG\r\n\x1a\nbroken");
  }
  const Preprocess p = Preprocess::image(side, side, 3, true, 10, 10);
  std::vector<uint8_t> out(paths.size() * static_cast<size_t>(p.output_size()));
  EXPECT_TRUE(throws_with<FormatError>([&] { load_images(paths, p, out.data()); },
                                       paths[3] + ": not a decodable image"));
}

// a smooth RGB image survives JPEG within a few levels; gray stays gray; bad shapes
// and qualities throw before anything is encoded
TEST(Images, EncodeJpegDecodesBackClose) {
  const int h = 48, w = 64;
  std::vector<uint8_t> rgb(static_cast<size_t>(h) * w * 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &rgb[(static_cast<size_t>(y) * w + x) * 3];
      p[0] = static_cast<uint8_t>(2 * x);
      p[1] = static_cast<uint8_t>(3 * y);
      p[2] = 128;
    }
  }
  const std::string jpeg = encode_jpeg(rgb.data(), h, w, 3, 95);
  ASSERT_GE(jpeg.size(), 3u);
  EXPECT_EQ(static_cast<unsigned char>(jpeg[0]), 0xFF);
  EXPECT_EQ(static_cast<unsigned char>(jpeg[1]), 0xD8);
  const Image back = decode_image(jpeg, "jpeg");
  ASSERT_EQ(back.height, h);
  ASSERT_EQ(back.width, w);
  ASSERT_EQ(back.channels, 3);
  double error = 0;
  for (size_t i = 0; i < rgb.size(); ++i) error += std::abs(int(back.pixels[i]) - int(rgb[i]));
  EXPECT_LT(error / rgb.size(), 3.0) << "mean absolute error; channels in RGB order";
  const std::vector<uint8_t> gray(static_cast<size_t>(h) * w, 77);
  const Image g = decode_image(encode_jpeg(gray.data(), h, w, 1), "gray");
  EXPECT_EQ(g.channels, 1);
  EXPECT_NEAR(g.pixels[100], 77, 2);
  EXPECT_THROW(encode_jpeg(rgb.data(), h, w, 3, 0), std::invalid_argument);
  EXPECT_THROW(encode_jpeg(rgb.data(), h, w, 3, 101), std::invalid_argument);
  EXPECT_THROW(encode_jpeg(rgb.data(), 0, w, 3), std::invalid_argument);
  EXPECT_THROW(encode_jpeg(rgb.data(), h, w, 2), std::invalid_argument);
}

}  // namespace
}  // namespace mlr
