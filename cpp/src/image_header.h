// An image file's size from its header, read without decoding: what bounds the memory
// a decode may take before OpenCV allocates it.
#pragma once

#include <cstdint>
#include <string_view>

namespace mlr::detail {

struct ImageHeader {
  bool known = false;  ///< whether the header could be read (a PNG, JPEG, BMP, PNM, TIFF or WebP)
  uint64_t width = 0, height = 0;
  int bits = 8;  ///< bits per sample where the header says (PNG, TIFF, PNM's maximum value), else 8
};

/// The width, height and sample depth the file's header declares: PNG's IHDR, JPEG's
/// first frame header (SOFn), BMP's info header, a PNM's text header, the first TIFF
/// directory's ImageWidth, ImageLength and BitsPerSample, WebP's VP8, VP8L or VP8X
/// header. known is false for anything else, or for a header cut short.
ImageHeader read_image_header(std::string_view bytes) noexcept;

}  // namespace mlr::detail
