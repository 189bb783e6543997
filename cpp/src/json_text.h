// Internal: JSON parsing with limits, for text that comes from files, and the check
// that text may go into a JSON string.
#pragma once

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <type_traits>
#include <string>

namespace mlr::detail {

/// True if `text` is well-formed UTF-8 (no overlong forms, no surrogates): what a JSON
/// string may hold. Strings that come from callers or files (a schema's units and labels,
/// a recording's source) pass this before they reach the JSON writer, so that bad bytes
/// are refused with a message naming the field, not by the writer's own exception.
inline bool valid_utf8(const std::string& text) {
  const auto byte = [&](size_t i) { return static_cast<unsigned char>(text[i]); };
  for (size_t i = 0; i < text.size();) {
    const unsigned char c = byte(i);
    int extra = 0;
    unsigned char lo = 0x80, hi = 0xBF;  // the allowed range of the second byte
    if (c < 0x80) {
      extra = 0;
    } else if (c >= 0xC2 && c <= 0xDF) {
      extra = 1;
    } else if (c >= 0xE0 && c <= 0xEF) {
      extra = 2;
      if (c == 0xE0) lo = 0xA0;
      if (c == 0xED) hi = 0x9F;
    } else if (c >= 0xF0 && c <= 0xF4) {
      extra = 3;
      if (c == 0xF0) lo = 0x90;
      if (c == 0xF4) hi = 0x8F;
    } else {
      return false;
    }
    if (text.size() - i < static_cast<size_t>(extra) + 1) return false;
    for (int k = 1; k <= extra; ++k) {
      const unsigned char next = byte(i + k);
      if (k == 1 ? (next < lo || next > hi) : (next >> 6) != 0x2) return false;
    }
    i += static_cast<size_t>(extra) + 1;
  }
  return true;
}

/// j as a whole number in [lo, hi]; throws std::invalid_argument naming `key` otherwise.
/// nlohmann's own get<int64_t>() turns 2.5 into 2, wraps -1 into a huge unsigned, and
/// converts 1e300 with undefined behaviour: whole numbers read from files come through here.
template <typename T>
T json_integer(const nlohmann::json& j, const std::string& key, T lo = std::numeric_limits<T>::min(),
               T hi = std::numeric_limits<T>::max()) {
  const auto fail = [&] {
    throw std::invalid_argument("'" + key + "' must be a whole number in [" + std::to_string(lo) + ", " +
                                std::to_string(hi) + "], got " + j.dump().substr(0, 32));
  };
  if (!j.is_number_integer()) fail();
  if (j.is_number_unsigned()) {
    const uint64_t u = j.get<uint64_t>();
    if (u > static_cast<uint64_t>(hi)) fail();
    if (lo > 0 && u < static_cast<uint64_t>(lo)) fail();
    return static_cast<T>(u);
  }
  const int64_t i = j.get<int64_t>();
  const bool below = std::is_unsigned_v<T> ? i < 0 || static_cast<uint64_t>(i) < static_cast<uint64_t>(lo)
                                           : i < static_cast<int64_t>(lo);
  const bool above = i >= 0 && static_cast<uint64_t>(i) > static_cast<uint64_t>(hi);  // hi >= 0 here
  if (below || above) fail();
  return static_cast<T>(i);
}

/// Parses `text` as JSON if it is at most max_bytes long and nests at most
/// max_depth deep; throws std::invalid_argument otherwise.
inline nlohmann::json parse_json(const std::string& text, size_t max_bytes = 1 << 20,
                                 int max_depth = 32) {
  if (text.size() > max_bytes) {
    throw std::invalid_argument("JSON text of " + std::to_string(text.size()) + " bytes, expected at most " +
                                std::to_string(max_bytes));
  }
  int depth = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) throw std::invalid_argument("JSON nests deeper than " + std::to_string(max_depth));
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("not valid JSON (") + e.what() + ")");
  }
}

}  // namespace mlr::detail
