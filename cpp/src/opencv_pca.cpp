// cv::PCA interchange: export through OpenCV's own writer, import through our
// strict XML reader (see opencv_xml.h).
#include "mlr/opencv_pca.h"

#include <cerrno>
#include <cmath>
#include <opencv2/core.hpp>

#include "mlr/error.h"
#include "input_file.h"
#include "opencv_xml.h"

namespace mlr {
namespace {

constexpr uint64_t kMaxFileBytes = uint64_t{8} << 30;

}  // namespace

void export_opencv_pca(const Eigenspace& e, const std::string& path) {
  const int d = static_cast<int>(e.n_features()), n = static_cast<int>(e.n_components());
  const double t = static_cast<double>(e.n_samples());
  // components() is d x n column-major: the bytes of OpenCV's n x d row-major vectors
  const cv::Mat vectors(n, d, CV_32F, const_cast<float*>(e.components().data()));
  const cv::Mat mean(d, 1, CV_32F, const_cast<float*>(e.mean().data()));
  cv::Mat values(n, 1, CV_32F), singular(n, 1, CV_64F);
  for (int k = 0; k < n; ++k) {
    values.at<float>(k) = static_cast<float>(e.singular_values()[k] * e.singular_values()[k] / t);
    singular.at<double>(k) = e.singular_values()[k];
  }
  try {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    if (!fs.isOpened()) throw IoError(path, "create", errno != 0 ? errno : EIO);
    fs << "name" << "PCA";
    fs << "vectors" << vectors;
    fs << "values" << values;
    fs << "mean" << mean;
    // FileStorage has no 64-bit integers; a double holds any count below 2^53 exactly
    fs << "mlr_n_samples" << static_cast<double>(e.n_samples());
    fs << "mlr_total_variance" << e.total_variance();
    fs << "mlr_singular_values" << singular;
    // the transform as plain integers: FileStorage reads a string that starts with
    // '{' as the start of a mapping, so JSON cannot go in as text
    const Preprocess& pre = e.preprocess();
    fs << "mlr_preprocess_kind" << (pre.is_image() ? "image" : "vector");
    if (pre.is_image()) {
      fs << "mlr_source_height" << pre.source_height() << "mlr_source_width" << pre.source_width()
         << "mlr_source_channels" << pre.source_channels() << "mlr_gray" << (pre.gray() ? 1 : 0)
         << "mlr_height" << pre.height() << "mlr_width" << pre.width();
      if (pre.color().converts() && !pre.gray()) fs << "mlr_color" << pre.color().name();
      const ImageCrop& crop = pre.parts()[0].crop;
      if (!crop.whole()) {
        fs << "mlr_crop_top" << crop.top << "mlr_crop_left" << crop.left << "mlr_crop_height" << crop.height
           << "mlr_crop_width" << crop.width;
      }
    }
    fs.release();
  } catch (const cv::Exception& ex) {
    throw IoError(path, std::string("write (") + ex.what() + ")", EIO);
  }
}

Eigenspace import_opencv_pca(const std::string& path, int64_t n_samples) {
  const std::string bytes = detail::read_file(path, kMaxFileBytes);
  auto fail = [&](const std::string& problem) { throw FormatError(path, problem); };
  if (bytes.rfind("\x1f\x8b", 0) == 0) fail("a compressed FileStorage file; decompress it first");
  if (bytes.rfind("%YAML", 0) == 0 || bytes.rfind("{", 0) == 0) {
    fail("a YAML or JSON FileStorage file; import reads XML (re-save it with a .xml name)");
  }
  const auto root = detail::parse_opencv_xml(bytes, path);
  const detail::XmlNode* name = root->child("name");
  if (name == nullptr || detail::opencv_string(*name) != "PCA") {
    fail("not a cv::PCA model (no <name>PCA</name>)");
  }
  const detail::XmlNode* vectors_node = root->child("vectors");
  const detail::XmlNode* values_node = root->child("values");
  const detail::XmlNode* mean_node = root->child("mean");
  if (!vectors_node || !values_node || !mean_node) fail("a cv::PCA model needs <vectors>, <values> and <mean>");
  const auto vectors = detail::read_opencv_matrix(*vectors_node, path);
  const auto values = detail::read_opencv_matrix(*values_node, path);
  const auto mean = detail::read_opencv_matrix(*mean_node, path);
  const int64_t n = vectors.rows, d = vectors.cols;
  if (mean.rows * mean.cols != d || (mean.rows != 1 && mean.cols != 1)) {
    fail("<mean> is " + std::to_string(mean.rows) + " x " + std::to_string(mean.cols) + ", expected " +
         std::to_string(d) + " x 1 or 1 x " + std::to_string(d) + " for vectors of " + std::to_string(d));
  }
  if (values.rows * values.cols != n || (values.rows != 1 && values.cols != 1)) {
    fail("<values> holds " + std::to_string(values.rows * values.cols) + " values, expected " +
         std::to_string(n) + " (one per row of <vectors>)");
  }
  if (const detail::XmlNode* stored = root->child("mlr_n_samples")) {
    const std::string text = detail::opencv_string(*stored);
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != '\0' || !(v >= 1 && v <= 0x1p53) || v != std::floor(v)) {
      fail("<mlr_n_samples> must be a count >= 1, got '" + text.substr(0, 32) + "'");
    }
    const auto stored_count = static_cast<int64_t>(v);
    if (n_samples != 0 && n_samples != stored_count) {
      throw std::invalid_argument(path + ": the file records n_samples = " + std::to_string(stored_count) +
                                  ", but n_samples = " + std::to_string(n_samples) + " was given");
    }
    n_samples = stored_count;
  }
  if (n_samples <= 0) {
    throw std::invalid_argument(path + ": cv::PCA files do not record how many samples the model was learned "
                                "from; give n_samples (the t of the training data)");
  }
  Eigen::VectorXd sigma(n);
  if (const detail::XmlNode* stored = root->child("mlr_singular_values")) {
    const auto s = detail::read_opencv_matrix(*stored, path);
    if (s.rows * s.cols != n) fail("<mlr_singular_values> does not match <values>");
    for (int64_t k = 0; k < n; ++k) sigma[k] = s.data[k];
  } else {
    const double top = values.data.empty() ? 0.0 : std::abs(values.data[0]);
    for (int64_t k = 0; k < n; ++k) {
      double v = values.data[k];
      if (v < 0 && v > -1e-6 * top) v = 0;  // rounding of a zero eigenvalue
      if (v < 0) fail("<values> holds a negative eigenvalue");
      sigma[k] = std::sqrt(v * static_cast<double>(n_samples));
    }
  }
  double total = sigma.squaredNorm();
  if (const detail::XmlNode* stored = root->child("mlr_total_variance")) {
    const std::string text = detail::opencv_string(*stored);
    char* end = nullptr;
    total = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != '\0' || !std::isfinite(total)) fail("<mlr_total_variance> must be a number");
  }
  Preprocess preprocess = Preprocess::vector(d);
  if (const detail::XmlNode* kind = root->child("mlr_preprocess_kind");
      kind != nullptr && detail::opencv_string(*kind) == "image") {
    auto number = [&](const char* key) {
      const detail::XmlNode* node = root->child(key);
      if (node == nullptr) fail(std::string("<") + key + "> is missing for an image preprocessing");
      const std::string text = detail::opencv_string(*node);
      char* end = nullptr;
      const long v = std::strtol(text.c_str(), &end, 10);
      if (end == text.c_str() || *end != '\0' || v < 0 || v > (1 << 16)) {
        fail(std::string("<") + key + "> must be a small count");
      }
      return static_cast<int>(v);
    };
    try {
      ImageCrop crop;
      if (root->child("mlr_crop_height") != nullptr) {
        crop = {number("mlr_crop_top"), number("mlr_crop_left"), number("mlr_crop_height"), number("mlr_crop_width")};
        if (crop.whole()) fail("<mlr_crop_height> must be at least 1");
      }
      ImageColor color(number("mlr_gray") != 0);
      if (const detail::XmlNode* named = root->child("mlr_color"); named != nullptr) {
        color = ImageColor::parse(detail::opencv_string(*named));
        if (number("mlr_gray") != 0) fail("<mlr_color> comes with <mlr_gray>0</mlr_gray>");
      }
      preprocess = Preprocess::image(number("mlr_source_height"), number("mlr_source_width"),
                                     number("mlr_source_channels"), color,
                                     number("mlr_height"), number("mlr_width"), "", crop);
    } catch (const std::invalid_argument& e) {
      fail(std::string("bad preprocessing (") + e.what() + ")");
    }
  }
  Eigen::VectorXf m(d);
  Eigen::MatrixXf c(d, n);
  for (int64_t p = 0; p < d; ++p) m[p] = static_cast<float>(mean.data[p]);
  for (int64_t k = 0; k < n; ++k) {
    for (int64_t p = 0; p < d; ++p) c(p, k) = static_cast<float>(vectors.data[k * d + p]);
  }
  try {
    return Eigenspace(std::move(m), std::move(c), std::move(sigma), n_samples, total, std::move(preprocess));
  } catch (const std::invalid_argument& e) {
    throw FormatError(path, std::string("inconsistent model (") + e.what() + ")");
  }
}

}  // namespace mlr
