// Internal: JSON parsing with limits, for text that comes from files.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace mlr::detail {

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
