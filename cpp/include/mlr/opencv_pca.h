// Interchange with OpenCV's cv::PCA, the seed's engine: models in its FileStorage
// layout (mean, vectors, values), so code built on that pipeline can use ours.
#pragma once

#include <cstdint>
#include <string>

#include "mlr/eigenspace.h"

namespace mlr {

/// Writes `e` so that cv::PCA::read(fs.root()) loads it: name "PCA", vectors (n x d
/// float), values (n x 1 float: eigenvalues of the covariance, Lambda^2 / t) and
/// mean (d x 1 float, the layout of cv::PCA with DATA_AS_COL). Extra mlr_* keys,
/// which OpenCV ignores, let import_opencv_pca() restore the model exactly. The
/// format follows the extension as in cv::FileStorage (.xml, .yml, .yaml, .json).
/// Throws IoError if the file cannot be written.
void export_opencv_pca(const Eigenspace& e, const std::string& path);

/// Reads a cv::PCA model written by cv::PCA::write or export_opencv_pca() to an XML
/// FileStorage file. The file is parsed by mlr's own strict reader (never handed to
/// OpenCV, whose parser can crash on damaged files). cv::PCA does not store the
/// sample count the model was learned from: files without mlr_n_samples need
/// n_samples > 0; for files with it, n_samples must be 0 or the same count. Throws
/// FormatError naming the file and the problem, IoError, or std::invalid_argument
/// for a missing or contradicting n_samples.
Eigenspace import_opencv_pca(const std::string& path, int64_t n_samples = 0);

}  // namespace mlr
