// Image I/O through OpenCV's codecs. Files are read by us and handed to
// cv::imdecode as bytes, so a missing file is an IoError, not an empty matrix.
#include "mlr/images.h"

#include <algorithm>
#include <cerrno>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string_view>

#include "image_header.h"
#include "mlr/error.h"
#include "input_file.h"
#include "parallel_for.h"

namespace mlr {
namespace {

constexpr uint64_t kMaxImageFileBytes = INT32_MAX;  // what cv::imdecode takes
constexpr uint64_t kMaxImagePixels = uint64_t{1} << 26;

// The formats mlr reads images in (the recordings' PNG; folders' JPEG, BMP, PNM, TIFF,
// WebP), told by their first bytes: OpenCV's other decoders (JPEG 2000, OpenEXR,
// Radiance, Sun raster, ...) are never handed a file.
bool known_format(const std::string& b) {
  const auto starts = [&](std::string_view magic) { return b.size() >= magic.size() && b.compare(0, magic.size(), magic) == 0; };
  return starts("\x89PNG\r\n\x1a\n") || starts("\xff\xd8\xff") || starts("BM") ||
         (b.size() >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6') || starts(std::string_view("II*\0", 4)) ||
         starts(std::string_view("MM\0*", 4)) || (starts("RIFF") && b.size() >= 12 && b.compare(8, 4, "WEBP") == 0);
}

// height x width, as the schemas and Preprocess say shapes
std::string size_text(uint64_t height, uint64_t width) { return std::to_string(height) + " x " + std::to_string(width); }

// Decodes to gray or RGB 8-bit. What OpenCV allocates is bounded before it decodes: the
// header must say at most kMaxImagePixels pixels of at most 8 bits, and where the
// caller knows the size (expected_height > 0), that size.
cv::Mat decode_bytes(const std::string& bytes, const std::string& path, int expected_height = 0,
                     int expected_width = 0) {
  if (bytes.empty()) throw FormatError(path, "empty file, expected an image");
  if (!known_format(bytes)) throw FormatError(path, "not a PNG, JPEG, BMP, PNM, TIFF or WebP image");
  if (bytes.size() > kMaxImageFileBytes) {
    throw FormatError(path, "an image file of " + std::to_string(bytes.size()) + " bytes, more than 2^31 - 1");
  }
  const detail::ImageHeader header = detail::read_image_header(bytes);
  if (!header.known) throw FormatError(path, "not a decodable image (its header is cut short or damaged)");
  if (header.width == 0 || header.height == 0 || header.width > kMaxImagePixels || header.height > kMaxImagePixels ||
      header.width * header.height > kMaxImagePixels) {
    throw FormatError(path, "its header says " + size_text(header.height, header.width) +
                                " pixels; mlr decodes images of 1 to 2^26 pixels");
  }
  if (header.bits > 8) throw FormatError(path, "expected an 8-bit image, got " + std::to_string(header.bits) + "-bit");
  if (expected_height > 0 && (header.height != static_cast<uint64_t>(expected_height) ||
                              header.width != static_cast<uint64_t>(expected_width))) {
    throw FormatError(path, "is " + size_text(header.height, header.width) + " pixels by its header, expected " +
                                size_text(expected_height, expected_width));
  }
  cv::Mat raw;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
    raw = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw FormatError(path, std::string("not a decodable image (") + e.what() + ")");
  }
  if (raw.empty()) throw FormatError(path, "not a decodable image");
  if (raw.depth() != CV_8U) throw FormatError(path, "expected an 8-bit image, got " + std::to_string(raw.elemSize1() * 8) + "-bit");
  cv::Mat out;
  switch (raw.channels()) {
    case 1: out = raw; break;
    case 3: cv::cvtColor(raw, out, cv::COLOR_BGR2RGB); break;
    case 4: cv::cvtColor(raw, out, cv::COLOR_BGRA2RGB); break;
    default: throw FormatError(path, "expected 1, 3 or 4 channels, got " + std::to_string(raw.channels()));
  }
  return out.isContinuous() ? out : out.clone();
}

cv::Mat decode(const std::string& path) { return decode_bytes(detail::read_file(path, kMaxImageFileBytes), path); }

void check_shape(const char* what, int height, int width, int channels) {
  if (height < 1 || width < 1 || (channels != 1 && channels != 3)) {
    throw std::invalid_argument(std::string(what) + ": expected height x width x 1 or 3 with positive sizes, got " +
                                std::to_string(height) + " x " + std::to_string(width) + " x " +
                                std::to_string(channels));
  }
}

}  // namespace

Image decode_image(const std::string& bytes, const std::string& name, int expected_height, int expected_width) {
  const cv::Mat m = decode_bytes(bytes, name, expected_height, expected_width);
  Image image{m.rows, m.cols, m.channels(), {}};
  image.pixels.assign(m.data, m.data + m.total() * m.elemSize());
  return image;
}

namespace {

std::string encode(const char* what, const char* extension, const uint8_t* pixels, int height, int width,
                   int channels, const std::vector<int>& params) {
  check_shape(what, height, width, channels);
  const cv::Mat in(height, width, CV_8UC(channels), const_cast<uint8_t*>(pixels));
  cv::Mat bgr;
  if (channels == 3) {
    cv::cvtColor(in, bgr, cv::COLOR_RGB2BGR);
  } else {
    bgr = in;
  }
  std::vector<uint8_t> buffer;
  if (!cv::imencode(extension, bgr, buffer, params)) {
    throw std::runtime_error(std::string(what) + ": OpenCV could not encode the image");
  }
  return std::string(buffer.begin(), buffer.end());
}

}  // namespace

std::string encode_png(const uint8_t* pixels, int height, int width, int channels, int level) {
  return encode("encode_png", ".png", pixels, height, width, channels,
                {cv::IMWRITE_PNG_COMPRESSION, std::clamp(level, 0, 9)});
}

std::string encode_jpeg(const uint8_t* pixels, int height, int width, int channels, int quality) {
  if (quality < 1 || quality > 100) {
    throw std::invalid_argument("encode_jpeg: expected a quality in [1, 100], got " + std::to_string(quality));
  }
  return encode("encode_jpeg", ".jpg", pixels, height, width, channels, {cv::IMWRITE_JPEG_QUALITY, quality});
}

Image read_image(const std::string& path) {
  const cv::Mat m = decode(path);
  Image image{m.rows, m.cols, m.channels(), {}};
  image.pixels.assign(m.data, m.data + m.total() * m.elemSize());
  return image;
}

void write_image(const std::string& path, const uint8_t* pixels, int height, int width, int channels) {
  check_shape("write_image", height, width, channels);
  const cv::Mat in(height, width, CV_8UC(channels), const_cast<uint8_t*>(pixels));
  cv::Mat bgr;  // a new matrix: converting into `in` would overwrite the caller's pixels
  if (channels == 3) {
    cv::cvtColor(in, bgr, cv::COLOR_RGB2BGR);
  } else {
    bgr = in;
  }
  bool ok = false;
  try {
    ok = cv::imwrite(path, bgr);
  } catch (const cv::Exception& e) {
    throw IoError(path, std::string("write an image (") + e.what() + ")", EINVAL);
  }
  if (!ok) throw IoError(path, "write an image", errno != 0 ? errno : EIO);
}

void load_images(const std::vector<std::string>& paths, const Preprocess& preprocess, uint8_t* out,
                 const std::function<void(double)>& progress) {
  if (!preprocess.is_image()) throw std::invalid_argument("load_images: expected an image preprocessing");
  const int64_t d = preprocess.output_size();
  // on failure, the error of the first bad file in order, whichever thread met it
  detail::parallel_rows(
      static_cast<int64_t>(paths.size()), 4,
      [&](int64_t i, int) {
        // an image of another size is refused by its header, before it is decoded
        const std::string bytes = detail::read_file(paths[i], kMaxImageFileBytes);
        const detail::ImageHeader header = detail::read_image_header(bytes);
        if (header.known && (header.height != static_cast<uint64_t>(preprocess.source_height()) ||
                             header.width != static_cast<uint64_t>(preprocess.source_width()))) {
          throw std::invalid_argument(paths[i] + ": Preprocess: expected an image of " +
                                      std::to_string(preprocess.source_height()) + " x " +
                                      std::to_string(preprocess.source_width()) + " x " +
                                      std::to_string(preprocess.parts()[0].source_channels) + ", got " +
                                      std::to_string(header.height) + " x " + std::to_string(header.width) +
                                      " (its header)");
        }
        const cv::Mat m = decode_bytes(bytes, paths[i]);
        try {
          preprocess.apply(m.data, m.rows, m.cols, m.channels(), out + i * d);
        } catch (const std::invalid_argument& e) {
          throw std::invalid_argument(paths[i] + ": " + e.what());
        }
      },
      progress);
}

PngHeader read_png_header(std::string_view bytes) {
  PngHeader h;
  if (bytes.size() < 33 || bytes.substr(0, 8) != std::string_view("\x89PNG\r\n\x1a\n", 8) ||
      bytes.substr(12, 4) != "IHDR") {
    return h;
  }
  const auto be32 = [&](size_t at) {
    uint32_t v = 0;
    for (size_t k = 0; k < 4; ++k) v = v << 8 | static_cast<uint8_t>(bytes[at + k]);
    return v;
  };
  h.is_png = true;
  h.width = be32(16);
  h.height = be32(20);
  h.depth = static_cast<uint8_t>(bytes[24]);
  h.color_type = static_cast<uint8_t>(bytes[25]);
  h.interlace = static_cast<uint8_t>(bytes[28]);
  return h;
}

bool PngHeader::plain(int height_, int width_, int channels) const noexcept {
  return is_png && width == static_cast<uint32_t>(width_) && height == static_cast<uint32_t>(height_) && depth == 8 &&
         interlace == 0 && color_type == (channels == 1 ? 0 : channels == 3 ? 2 : -1);
}

}  // namespace mlr
