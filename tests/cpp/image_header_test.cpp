// Tests the image header reader: the size OpenCV's own encoders write is read back for
// every format mlr decodes (the oracle: OpenCV decoding the same bytes), and a header
// declaring a huge image is refused before anything is decoded or allocated.
#include "image_header.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "mlr/error.h"
#include "mlr/images.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::throws_with;

std::string encoded(const std::string& extension, const cv::Mat& image, std::vector<int> params = {}) {
  std::vector<uint8_t> buffer;
  if (!cv::imencode(extension, image, buffer, params)) return "";
  return std::string(buffer.begin(), buffer.end());
}

TEST(ImageHeader, ReadsTheSizeEveryEncoderWrites) {
  const cv::Mat colour(37, 53, CV_8UC3, cv::Scalar(10, 120, 240)), gray(41, 29, CV_8UC1, cv::Scalar(7));
  struct Case {
    std::string extension;
    std::vector<int> params;
  };
  const std::vector<Case> cases = {{".png", {}},  {".jpg", {}}, {".jpg", {cv::IMWRITE_JPEG_PROGRESSIVE, 1}},
                                   {".bmp", {}},  {".ppm", {}}, {".pgm", {}},
                                   {".pbm", {}},  {".tiff", {}}, {".webp", {cv::IMWRITE_WEBP_QUALITY, 80}},
                                   {".webp", {cv::IMWRITE_WEBP_QUALITY, 101}}};  // 101: lossless (VP8L)
  int checked = 0;
  for (const Case& c : cases) {
    for (const cv::Mat* m : {&colour, &gray}) {
      if ((c.extension == ".ppm" && m->channels() == 1) || ((c.extension == ".pgm" || c.extension == ".pbm") &&
                                                             m->channels() == 3)) {
        continue;
      }
      const std::string bytes = encoded(c.extension, *m, c.params);
      ASSERT_FALSE(bytes.empty()) << c.extension << ": OpenCV has no encoder for it here";
      SCOPED_TRACE(c.extension + " " + std::to_string(m->channels()) + " channel(s)");
      const detail::ImageHeader h = detail::read_image_header(bytes);
      const cv::Mat back = cv::imdecode(std::vector<uint8_t>(bytes.begin(), bytes.end()), cv::IMREAD_UNCHANGED);
      ASSERT_TRUE(h.known);
      EXPECT_EQ(h.width, static_cast<uint64_t>(back.cols));
      EXPECT_EQ(h.height, static_cast<uint64_t>(back.rows));
      EXPECT_EQ(h.bits, 8);
      EXPECT_NO_THROW(decode_image(bytes, "image", m->rows, m->cols));
      ++checked;
    }
  }
  EXPECT_EQ(checked, 17);
  // 16-bit PNG and TIFF say so
  const cv::Mat deep(5, 6, CV_16UC1, cv::Scalar(1000));
  EXPECT_EQ(detail::read_image_header(encoded(".png", deep)).bits, 16);
  EXPECT_EQ(detail::read_image_header(encoded(".tiff", deep)).bits, 16);
}

TEST(ImageHeader, CutShortOrForeignHeadersAreUnknown) {
  const std::string png = encoded(".png", cv::Mat(4, 4, CV_8UC3, cv::Scalar(1)));
  const std::string jpeg = encoded(".jpg", cv::Mat(4, 4, CV_8UC3, cv::Scalar(1)));
  for (const std::string& whole : {png, jpeg}) {
    for (size_t cut : {size_t{3}, size_t{10}, size_t{20}}) EXPECT_FALSE(detail::read_image_header(whole.substr(0, cut)).known);
  }
  EXPECT_FALSE(detail::read_image_header("").known);
  EXPECT_FALSE(detail::read_image_header("GIF89a").known);
  EXPECT_FALSE(detail::read_image_header("P6 12").known);  // no height
  EXPECT_FALSE(detail::read_image_header(std::string("II*\0\xff\xff\xff\x7f", 8)).known);  // directory past the end
}

// headers that declare 60000 x 60000 pixels (3.6 G: 10.8 GB as RGB) in a few dozen bytes
TEST(ImageHeader, AHugeDeclaredImageIsRefusedBeforeDecoding) {
  const auto be = [](uint32_t v, int bytes) {
    std::string out;
    for (int k = bytes - 1; k >= 0; --k) out += static_cast<char>(v >> (8 * k) & 0xFF);
    return out;
  };
  const auto le = [](uint32_t v, int bytes) {
    std::string out;
    for (int k = 0; k < bytes; ++k) out += static_cast<char>(v >> (8 * k) & 0xFF);
    return out;
  };
  const uint32_t n = 60000;
  std::vector<std::pair<std::string, std::string>> huge = {
      {"PNG", std::string("\x89PNG\r\n\x1a\n", 8) + be(13, 4) + "IHDR" + be(n, 4) + be(n, 4) + std::string("\x08\x02\0\0\0", 5) +
                  be(0, 4)},
      {"JPEG", std::string("\xff\xd8\xff\xe0", 4) + be(16, 2) + std::string("JFIF\0\x01\x01\0\0\x01\0\x01\0\0", 14) +
                   std::string("\xff\xc0", 2) + be(17, 2) + "\x08" + be(n, 2) + be(n, 2) + std::string(12, '\x01')},
      {"BMP", "BM" + le(0, 4) + le(0, 4) + le(54, 4) + le(40, 4) + le(n, 4) + le(n, 4) + le(1, 2) + le(24, 2) +
                  std::string(24, '\0')},
      {"PNM", "P6\n# a comment\n60000 60000\n255\n"},
      {"TIFF", std::string("II*\0", 4) + le(8, 4) + le(2, 2) + le(256, 2) + le(4, 2) + le(1, 4) + le(n, 4) + le(257, 2) +
                   le(4, 2) + le(1, 4) + le(n, 4) + le(0, 4)},
      {"WebP", "RIFF" + le(100, 4) + "WEBPVP8X" + le(10, 4) + le(0, 4) + le(n - 1, 3) + le(n - 1, 3) + std::string(8, '\0')},
  };
  for (const auto& one : huge) {  // not a structured binding: clang 14 cannot capture those
    const std::string& bytes = one.second;
    SCOPED_TRACE(one.first);
    const detail::ImageHeader h = detail::read_image_header(bytes);
    EXPECT_TRUE(h.known);
    EXPECT_EQ(h.width, n);
    EXPECT_EQ(h.height, n);
    EXPECT_TRUE(throws_with<FormatError>([&] { (void)decode_image(bytes, "huge"); },
                                         "its header says 60000 x 60000 pixels; mlr decodes images of 1 to 2^26"));
  }
  // a TIFF naming its width twice, or in a type libtiff converts but this reader does not,
  // is refused rather than checked by one of its values
  const std::string twice = std::string("II*\0", 4) + le(8, 4) + le(3, 2) + le(256, 2) + le(4, 2) + le(1, 4) + le(n, 4) +
                            le(256, 2) + le(4, 2) + le(1, 4) + le(10, 4) + le(257, 2) + le(4, 2) + le(1, 4) + le(10, 4) +
                            le(0, 4);
  EXPECT_FALSE(detail::read_image_header(twice).known);
  const std::string rational = std::string("II*\0", 4) + le(8, 4) + le(2, 2) + le(256, 2) + le(5, 2) + le(1, 4) +
                               le(26, 4) + le(257, 2) + le(4, 2) + le(1, 4) + le(10, 4) + le(0, 4) + le(n, 4) + le(1, 4);
  EXPECT_FALSE(detail::read_image_header(rational).known);
  EXPECT_TRUE(throws_with<FormatError>([&] { (void)decode_image(twice, "twice"); }, "not a decodable image"));
  // a 16-bit PNG is refused by its header too, and a size other than the caller's
  const std::string deep = encoded(".png", cv::Mat(5, 6, CV_16UC1, cv::Scalar(1000)));
  EXPECT_TRUE(throws_with<FormatError>([&] { (void)decode_image(deep, "deep"); }, "expected an 8-bit image, got 16-bit"));
  const std::string small = encoded(".png", cv::Mat(5, 6, CV_8UC3, cv::Scalar(1)));
  EXPECT_TRUE(throws_with<FormatError>([&] { (void)decode_image(small, "small", 6, 5); },
                                       "is 5 x 6 pixels by its header, expected 6 x 5"));
}

}  // namespace
}  // namespace mlr
