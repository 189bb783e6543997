// Image files in and out (PNG, JPEG, and what else OpenCV decodes), as RGB or gray
// uint8 arrays, and a folder of frames decoded in parallel into a sample matrix.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "mlr/preprocess.h"

namespace mlr {

/// An image: height x width x channels uint8, row-major, channels RGB (or 1 for gray).
struct Image {
  int height = 0, width = 0, channels = 0;
  std::vector<uint8_t> pixels;
};

/// Reads an image file (8-bit; alpha is dropped; colour comes back as RGB): PNG, JPEG,
/// BMP, PNM, TIFF or WebP, of at most 2^26 pixels by its header (checked before
/// decoding, so a short hostile file cannot make the decoder allocate gigabytes).
/// Throws IoError if it cannot be read, FormatError if it is not a decodable 8-bit image.
Image read_image(const std::string& path);

/// Decodes an image file's bytes (`name` goes into errors), as read_image. With
/// expected_height > 0 the header must say expected_height x expected_width, checked
/// before decoding. Throws FormatError.
Image decode_image(const std::string& bytes, const std::string& name, int expected_height = 0,
                   int expected_width = 0);

/// What a PNG file's header (IHDR) says, read without decoding.
struct PngHeader {
  bool is_png = false;  ///< false: the bytes do not start like a PNG file
  uint32_t width = 0, height = 0;
  int depth = 0;        ///< bits per sample
  int color_type = 0;   ///< 0 gray, 2 RGB, 3 palette, 4 gray + alpha, 6 RGBA
  int interlace = 0;    ///< 0 none, 1 Adam7
  /// Whether the file holds 8-bit, non-interlaced gray (channels 1) or RGB (3) pixels
  /// of this size, exactly what encode_png writes.
  bool plain(int height_, int width_, int channels) const noexcept;
};
PngHeader read_png_header(std::string_view bytes);

/// Encodes an image (channels 1 or 3, RGB) as PNG bytes; level 0 (fastest) to 9
/// (smallest). Throws std::invalid_argument for a bad shape.
std::string encode_png(const uint8_t* pixels, int height, int width, int channels, int level = 1);

/// Encodes an image (channels 1 or 3, RGB) as baseline JPEG bytes at `quality` (1 to
/// 100), for display: a camera stream, a preview. Throws std::invalid_argument for a
/// bad shape or quality.
std::string encode_jpeg(const uint8_t* pixels, int height, int width, int channels, int quality = 80);

/// Writes an image (channels 1 or 3, RGB); the format follows the extension.
/// Throws std::invalid_argument for a bad shape, IoError if it cannot be written.
void write_image(const std::string& path, const uint8_t* pixels, int height, int width, int channels);

/// Decodes the files on all threads and applies `preprocess` (an image transform) to
/// each: file i becomes row i of out (paths.size() x preprocess.output_size() bytes,
/// caller-owned). Throws IoError/FormatError naming the first bad file, or
/// std::invalid_argument if an image's shape differs from the transform's source.
void load_images(const std::vector<std::string>& paths, const Preprocess& preprocess, uint8_t* out,
                 const std::function<void(double)>& progress = {});

}  // namespace mlr
