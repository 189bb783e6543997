// The seed's learning step, kept as a baseline: cv::PCA with DATA_AS_COL on a d x t float
// matrix built from t uint8 samples. Reads a (t, d) uint8 .npy file, prints one JSON line.
//
// usage: mlr_seed_pca_learn DATA.npy [N_COMPONENTS=5]
// stdout: {"engine": "cv::PCA", "pca_seconds": ..., "eigenvalues": [...], ...}
// The eigenvalues are those of the covariance (scaled by 1/t), as cv::PCA returns them.

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <fstream>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <regex>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

// a C-order uint8 matrix of `rows` samples of `cols` values each, as stored in a .npy file
struct NpyUint8Matrix {
  std::size_t rows = 0;
  std::size_t cols = 0;
  std::vector<std::uint8_t> values;
};

// the value of `key` in the header dict, as text ("'|u1'", "False", "(600, 630000)")
std::string HeaderField(const std::string& header, const std::string& key, const std::string& path) {
  const std::regex pattern("'" + key + "'\\s*:\\s*('[^']*'|True|False|\\([^)]*\\))");
  std::smatch match;
  if (!std::regex_search(header, match, pattern)) {
    throw std::runtime_error(path + ": .npy header has no '" + key + "' entry: " + header);
  }
  return match[1].str();
}

// reads the whole array into memory; throws std::runtime_error naming what was expected
NpyUint8Matrix ReadNpyUint8Matrix(const std::string& path) {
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

  const std::string descr = HeaderField(header, "descr", path);
  if (descr != "'|u1'" && descr != "'<u1'" && descr != "'>u1'") {
    throw std::runtime_error(path + ": expected dtype uint8 ('|u1'), got " + descr);
  }
  const std::string fortran_order = HeaderField(header, "fortran_order", path);
  if (fortran_order != "False") {
    throw std::runtime_error(path + ": expected a C-order array (fortran_order False), got " + fortran_order);
  }
  const std::string shape = HeaderField(header, "shape", path);
  std::smatch dims;
  if (!std::regex_match(shape, dims, std::regex(R"(\(\s*(\d+)\s*,\s*(\d+)\s*,?\s*\))"))) {
    throw std::runtime_error(path + ": expected a 2-D shape (t, d), got " + shape);
  }

  NpyUint8Matrix matrix;
  matrix.rows = std::stoull(dims[1].str());
  matrix.cols = std::stoull(dims[2].str());
  // cv::Mat sizes are int
  constexpr std::size_t kMaxSide = std::numeric_limits<int>::max();
  if (matrix.rows < 2 || matrix.cols < 1 || matrix.rows > kMaxSide || matrix.cols > kMaxSide) {
    throw std::runtime_error(
        path + ": expected a shape (t, d) with 2 <= t and 1 <= d, both below 2^31, got " + shape);
  }
  const std::size_t data_bytes = matrix.rows * matrix.cols;
  if (file_size - prefix_len - header_len != data_bytes) {
    throw std::runtime_error(path + ": shape " + shape + " needs " + std::to_string(data_bytes) +
                             " data bytes, the file has " +
                             std::to_string(file_size - prefix_len - header_len));
  }
  matrix.values.resize(data_bytes);
  if (!in.read(reinterpret_cast<char*>(matrix.values.data()), static_cast<std::streamsize>(data_bytes))) {
    throw std::runtime_error(path + ": could not read " + std::to_string(data_bytes) + " data bytes");
  }
  return matrix;
}

// the BLAS and LAPACK libraries this process loaded: OpenCV's gemm runs in whichever
// libblas.so.3 the system resolves (reference BLAS is about 20x slower than OpenBLAS here)
std::vector<std::string> LoadedBlasLibraries() {
  std::vector<std::string> paths;
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const auto slash = line.find('/');
    if (slash == std::string::npos) continue;
    const std::string path = line.substr(slash);
    const std::string name = path.substr(path.rfind('/') + 1);
    const bool blas = name.find("blas") != std::string::npos || name.find("lapack") != std::string::npos;
    if (blas && std::find(paths.begin(), paths.end(), path) == paths.end()) paths.push_back(path);
  }
  return paths;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::cerr << "usage: " << argv[0] << " DATA.npy [N_COMPONENTS=5]\n";
    return 2;
  }
  try {
    const std::string path = argv[1];
    const int n_components = argc == 3 ? std::stoi(argv[2]) : 5;
    NpyUint8Matrix samples = ReadNpyUint8Matrix(path);
    const int t = static_cast<int>(samples.rows);
    const int d = static_cast<int>(samples.cols);
    if (n_components < 1 || n_components > t) {
      throw std::invalid_argument("N_COMPONENTS must be in [1, " + std::to_string(t) + "], got " +
                                  std::to_string(n_components));
    }

    // the seed's input: d x t CV_32F, one sample per column (the file holds one per row)
    const auto convert_start = std::chrono::steady_clock::now();
    cv::Mat data;
    {
      const cv::Mat rows_u8(t, d, CV_8U, samples.values.data());
      cv::Mat rows_f32;
      rows_u8.convertTo(rows_f32, CV_32F);
      cv::transpose(rows_f32, data);
    }
    // the uint8 copy is no longer needed: do not charge it to cv::PCA's peak memory
    std::vector<std::uint8_t>().swap(samples.values);
    const double convert_seconds = SecondsSince(convert_start);

    // the step being compared: what the seed's learning called
    const auto pca_start = std::chrono::steady_clock::now();
    const cv::PCA pca(data, cv::noArray(), cv::PCA::DATA_AS_COL, n_components);
    const double pca_seconds = SecondsSince(pca_start);

    nlohmann::json out;
    out["engine"] = "cv::PCA";
    out["opencv_version"] = CV_VERSION;
    out["opencv_threads"] = cv::getNumThreads();
    out["t"] = t;
    out["d"] = d;
    out["n_components"] = n_components;
    out["convert_seconds"] = convert_seconds;
    out["pca_seconds"] = pca_seconds;
    std::vector<double> eigenvalues;
    for (int i = 0; i < pca.eigenvalues.rows; ++i) eigenvalues.push_back(pca.eigenvalues.at<float>(i));
    out["eigenvalues"] = eigenvalues;
    out["blas_libraries"] = LoadedBlasLibraries();
    out["eigenvectors_shape"] = {pca.eigenvectors.rows, pca.eigenvectors.cols};
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "mlr_seed_pca_learn: " << error.what() << "\n";
    return 1;
  }
}
