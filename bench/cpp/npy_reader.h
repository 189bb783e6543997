// A validating reader of 2-D C-order .npy files (uint8 or little-endian float32), shared by
// the C++ baselines in bench/cpp: the header, dtype, shape and file size are all checked
// before any data is read, and every error names what was expected and what came.
#pragma once

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <limits>
#include <regex>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace mlr_bench {

/// A C-order matrix of `rows` samples of `cols` values each, as stored in a .npy file.
template <typename T>
struct NpyMatrix {
  std::size_t rows = 0;
  std::size_t cols = 0;
  std::vector<T> values;  // rows * cols, row after row

  const T* row(std::size_t i) const { return values.data() + i * cols; }
};

namespace detail {

// the value of `key` in the header dict, as text ("'|u1'", "False", "(600, 630000)")
inline std::string NpyHeaderField(const std::string& header, const std::string& key,
                                  const std::string& path) {
  const std::regex pattern("'" + key + "'\\s*:\\s*('[^']*'|True|False|\\([^)]*\\))");
  std::smatch match;
  if (!std::regex_search(header, match, pattern)) {
    throw std::runtime_error(path + ": .npy header has no '" + key + "' entry: " + header);
  }
  return match[1].str();
}

// the dtype strings numpy writes for T on a little-endian machine
template <typename T>
bool NpyDtypeMatches(const std::string& descr) {
  if constexpr (std::is_same_v<T, std::uint8_t>) {
    return descr == "'|u1'" || descr == "'<u1'" || descr == "'>u1'";
  } else if constexpr (std::is_same_v<T, float>) {
    return descr == "'<f4'";
  } else {
    static_assert(sizeof(T) == 0, "NpyMatrix: only uint8 and float32 are supported");
  }
}

template <typename T>
const char* NpyDtypeName() {
  return std::is_same_v<T, std::uint8_t> ? "uint8 ('|u1')" : "float32 ('<f4')";
}

}  // namespace detail

/// Reads a whole (rows, cols) C-order .npy of dtype T (uint8 or float32) into memory.
/// Both sides must lie in [1, 2^31) (cv::Mat sizes are int). Throws std::runtime_error on
/// a file that cannot be read, is not a .npy, has another dtype, order or rank, or whose
/// size does not match its shape.
template <typename T>
NpyMatrix<T> ReadNpyMatrix(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  in.seekg(0, std::ios::end);
  const auto file_size = static_cast<std::size_t>(in.tellg());
  in.seekg(0);

  // magic, version, header length (2 bytes in version 1, 4 bytes in versions 2 and 3)
  char prefix[8];
  if (!in.read(prefix, sizeof prefix) || std::string(prefix, 6) != "\x93NUMPY") {
    throw std::runtime_error(path + ": not a .npy file (expected the magic \\x93NUMPY)");
  }
  const auto major = static_cast<unsigned char>(prefix[6]);
  std::size_t header_len = 0;
  std::size_t prefix_len = 0;
  if (major == 1) {
    unsigned char len_bytes[2];
    if (!in.read(reinterpret_cast<char*>(len_bytes), 2)) throw std::runtime_error(path + ": truncated");
    header_len = len_bytes[0] | (static_cast<std::size_t>(len_bytes[1]) << 8);
    prefix_len = 10;
  } else if (major == 2 || major == 3) {
    unsigned char len_bytes[4];
    if (!in.read(reinterpret_cast<char*>(len_bytes), 4)) throw std::runtime_error(path + ": truncated");
    header_len = len_bytes[0] | (static_cast<std::size_t>(len_bytes[1]) << 8) |
                 (static_cast<std::size_t>(len_bytes[2]) << 16) |
                 (static_cast<std::size_t>(len_bytes[3]) << 24);
    prefix_len = 12;
  } else {
    throw std::runtime_error(path + ": .npy version " + std::to_string(major) + " is not supported (1-3)");
  }
  if (prefix_len + header_len > file_size) throw std::runtime_error(path + ": truncated .npy header");
  std::string header(header_len, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header_len));

  const std::string descr = detail::NpyHeaderField(header, "descr", path);
  if (!detail::NpyDtypeMatches<T>(descr)) {
    throw std::runtime_error(path + ": expected dtype " + detail::NpyDtypeName<T>() + ", got " + descr);
  }
  const std::string fortran_order = detail::NpyHeaderField(header, "fortran_order", path);
  if (fortran_order != "False") {
    throw std::runtime_error(path + ": expected a C-order array (fortran_order False), got " + fortran_order);
  }
  const std::string shape = detail::NpyHeaderField(header, "shape", path);
  std::smatch dims;
  if (!std::regex_match(shape, dims, std::regex(R"(\(\s*(\d{1,18})\s*,\s*(\d{1,18})\s*,?\s*\))"))) {
    throw std::runtime_error(path + ": expected a 2-D shape (rows, cols), got " + shape);
  }

  NpyMatrix<T> matrix;
  matrix.rows = std::stoull(dims[1].str());
  matrix.cols = std::stoull(dims[2].str());
  constexpr std::size_t kMaxSide = std::numeric_limits<int>::max();
  if (matrix.rows < 1 || matrix.cols < 1 || matrix.rows > kMaxSide || matrix.cols > kMaxSide) {
    throw std::runtime_error(path + ": expected a shape (rows, cols), both in [1, 2^31), got " + shape);
  }
  // both sides are below 2^31, so the product fits in 64 bits
  const std::size_t data_bytes = matrix.rows * matrix.cols * sizeof(T);
  if (file_size - prefix_len - header_len != data_bytes) {
    throw std::runtime_error(path + ": shape " + shape + " needs " + std::to_string(data_bytes) +
                             " data bytes, the file has " +
                             std::to_string(file_size - prefix_len - header_len));
  }
  matrix.values.resize(matrix.rows * matrix.cols);
  if (!in.read(reinterpret_cast<char*>(matrix.values.data()), static_cast<std::streamsize>(data_bytes))) {
    throw std::runtime_error(path + ": could not read " + std::to_string(data_bytes) + " data bytes");
  }
  return matrix;
}

}  // namespace mlr_bench
