// The seed's learning step, kept as a baseline: cv::PCA with DATA_AS_COL on a d x t float
// matrix built from t uint8 samples. Reads a (t, d) uint8 .npy file, prints one JSON line.
//
// usage: mlr_seed_pca_learn DATA.npy [N_COMPONENTS=5]
// stdout: {"engine": "cv::PCA", "pca_seconds": ..., "eigenvalues": [...], ...}
// The eigenvalues are those of the covariance (scaled by 1/t), as cv::PCA returns them.

#include <chrono>
#include <cstdint>
#include <exception>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "loaded_libraries.h"
#include "npy_reader.h"

namespace {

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
    mlr_bench::NpyMatrix<std::uint8_t> samples = mlr_bench::ReadNpyMatrix<std::uint8_t>(path);
    if (samples.rows < 2) {
      throw std::invalid_argument(path + ": cv::PCA needs t >= 2 samples, got " +
                                  std::to_string(samples.rows));
    }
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
    out["blas_libraries"] = mlr_bench::LoadedBlasLibraries();
    out["eigenvectors_shape"] = {pca.eigenvectors.rows, pca.eigenvectors.cols};
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "mlr_seed_pca_learn: " << error.what() << "\n";
    return 1;
  }
}
