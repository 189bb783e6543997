#include "image_header.h"

#include <cstdlib>

namespace mlr::detail {
namespace {

uint8_t byte(std::string_view b, size_t at) { return static_cast<uint8_t>(b[at]); }
uint32_t be16(std::string_view b, size_t at) { return uint32_t{byte(b, at)} << 8 | byte(b, at + 1); }
uint32_t be32(std::string_view b, size_t at) { return be16(b, at) << 16 | be16(b, at + 2); }
uint32_t le16(std::string_view b, size_t at) { return uint32_t{byte(b, at + 1)} << 8 | byte(b, at); }
uint32_t le32(std::string_view b, size_t at) { return le16(b, at + 2) << 16 | le16(b, at); }
uint32_t le24(std::string_view b, size_t at) { return uint32_t{byte(b, at + 2)} << 16 | le16(b, at); }

bool starts(std::string_view b, std::string_view magic) { return b.substr(0, magic.size()) == magic; }

ImageHeader png(std::string_view b) {
  ImageHeader h;
  if (b.size() < 29 || b.substr(12, 4) != "IHDR") return h;
  h = {true, be32(b, 16), be32(b, 20), byte(b, 24)};
  return h;
}

// the first start-of-frame marker (SOF0 to SOF15, but DHT C4, JPG C8 and DAC CC)
ImageHeader jpeg(std::string_view b) {
  size_t at = 2;
  while (at + 4 <= b.size()) {
    if (byte(b, at) != 0xFF) return {};
    const uint8_t marker = byte(b, at + 1);
    if (marker == 0xFF) {  // fill bytes
      ++at;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length
      at += 2;
      continue;
    }
    if (marker == 0xD9 || marker == 0xDA) return {};  // the end, or the scan, before any frame
    const uint32_t length = be16(b, at + 2);
    if (length < 2) return {};
    if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      if (at + 9 > b.size()) return {};
      return {true, be16(b, at + 7), be16(b, at + 5), byte(b, at + 4)};
    }
    at += 2 + length;
  }
  return {};
}

ImageHeader bmp(std::string_view b) {
  if (b.size() < 26) return {};
  const uint32_t info = le32(b, 14);
  if (info == 12) return {true, le16(b, 18), le16(b, 20), 8};  // BITMAPCOREHEADER
  const auto height = static_cast<int32_t>(le32(b, 22));
  return {true, le32(b, 18), static_cast<uint64_t>(std::llabs(static_cast<long long>(height))), 8};
}

// "P1".."P6", then width, height (and the maximum value but for P1 and P4), separated by
// white space and # comments
ImageHeader pnm(std::string_view b) {
  size_t at = 2;
  uint64_t values[3] = {0, 0, 0};
  const int wanted = (b[1] == '1' || b[1] == '4') ? 2 : 3;
  for (int k = 0; k < wanted; ++k) {
    while (at < b.size()) {
      if (b[at] == '#') {
        while (at < b.size() && b[at] != '\n' && b[at] != '\r') ++at;
      } else if (b[at] == ' ' || b[at] == '\t' || b[at] == '\n' || b[at] == '\r' || b[at] == '\v' || b[at] == '\f') {
        ++at;
      } else {
        break;
      }
    }
    int digits = 0;
    while (at < b.size() && b[at] >= '0' && b[at] <= '9') {
      if (++digits > 10) return {};
      values[k] = values[k] * 10 + static_cast<uint64_t>(b[at++] - '0');
    }
    if (digits == 0) return {};
  }
  return {true, values[0], values[1], wanted == 3 && values[2] > 255 ? 16 : 8};
}

// the first directory's ImageWidth (256), ImageLength (257) and BitsPerSample (258)
ImageHeader tiff(std::string_view b) {
  const bool little = b[0] == 'I';
  const auto u16 = [&](size_t at) { return little ? le16(b, at) : be16(b, at); };
  const auto u32 = [&](size_t at) { return little ? le32(b, at) : be32(b, at); };
  if (b.size() < 8) return {};
  const uint64_t ifd = u32(4);
  if (ifd + 2 > b.size()) return {};
  const uint32_t entries = u16(ifd);
  ImageHeader h{true, 0, 0, 8};
  bool width = false, height = false, bits = false;
  for (uint32_t e = 0; e < entries; ++e) {
    const uint64_t at = ifd + 2 + uint64_t{12} * e;
    if (at + 12 > b.size()) return {};
    const uint32_t tag = u16(at), type = u16(at + 2), count = u32(at + 4);
    if (tag != 256 && tag != 257 && tag != 258) continue;
    // the size as libtiff will read it, or nothing: a tag given twice (libtiff keeps the
    // first, a reader keeping the last would check another size) or of a type other than
    // SHORT or LONG is refused
    if ((tag == 256 && width) || (tag == 257 && height) || (tag == 258 && bits)) return {};
    if (type != 3 && type != 4) return {};
    uint64_t where = at + 8;  // the value, or with more than 4 bytes of them, their offset
    if (uint64_t{count} * (type == 3 ? 2u : 4u) > 4) where = u32(at + 8);
    if (count == 0 || where + 4 > b.size()) {
      if (tag == 256 || tag == 257) return {};
      continue;
    }
    const uint32_t value = type == 3 ? u16(where) : u32(where);
    if (tag == 256) {
      h.width = value;
      width = true;
    } else if (tag == 257) {
      h.height = value;
      height = true;
    } else {
      h.bits = static_cast<int>(value);
      bits = true;
    }
  }
  return width && height ? h : ImageHeader{};
}

ImageHeader webp(std::string_view b) {
  if (b.size() < 30) return {};
  const std::string_view chunk = b.substr(12, 4);
  if (chunk == "VP8 ") {
    if (be16(b, 23) != 0x9D01 || byte(b, 25) != 0x2A) return {};
    return {true, le16(b, 26) & 0x3FFF, le16(b, 28) & 0x3FFF, 8};
  }
  if (chunk == "VP8L") {
    if (byte(b, 20) != 0x2F) return {};
    const uint32_t bits = le32(b, 21);
    return {true, (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1, 8};
  }
  if (chunk == "VP8X") return {true, le24(b, 24) + uint64_t{1}, le24(b, 27) + uint64_t{1}, 8};
  return {};
}

}  // namespace

ImageHeader read_image_header(std::string_view b) noexcept {
  if (starts(b, "\x89PNG\r\n\x1a\n")) return png(b);
  if (starts(b, "\xff\xd8\xff")) return jpeg(b);
  if (starts(b, "BM")) return bmp(b);
  if (b.size() >= 3 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6') return pnm(b);
  if (starts(b, std::string_view("II*\0", 4)) || starts(b, std::string_view("MM\0*", 4))) return tiff(b);
  if (starts(b, "RIFF") && b.size() >= 12 && b.substr(8, 4) == "WEBP") return webp(b);
  return {};
}

}  // namespace mlr::detail
