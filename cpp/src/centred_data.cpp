// The two kinds of centred data: uint8 through the exact integer products
// (quantized_products.h), float through the double thin products (block_products.h).
#include "centred_data.h"

#include "block_products.h"
#include "gram.h"
#include "quantized_products.h"

namespace mlr::detail {
namespace {

class ByteData final : public CentredData {
 public:
  explicit ByteData(std::unique_ptr<SampleSource> x) : x_(std::move(x)), moments_(integer_moments(*x_)) {
    samples_ = x_->samples();
    features_ = x_->features();
    mean_ = moments_.mean;
    total_ = moments_.total;
  }
  Eigen::MatrixXd times(const Eigen::MatrixXd& w, int digits, Rounded out,
                        const Progress& progress) const override {
    const RoundedColumns rounded = round_columns(w, digits);
    report(rounded, out);
    return quantized_times(*x_, moments_, rounded, progress);
  }
  Eigen::MatrixXd transpose_times(const Eigen::MatrixXd& q, int digits, Rounded out,
                                  const Progress& progress) const override {
    const RoundedColumns rounded = round_columns(q, digits);
    report(rounded, out);
    return quantized_transpose_times(*x_, moments_, rounded, progress);
  }
  double work(int64_t l, int digits) const override {
    return static_cast<double>(samples_) * static_cast<double>(features_) * static_cast<double>(l * digits);
  }

 private:
  static void report(const RoundedColumns& rounded, Rounded out) {
    if (out.used != nullptr) *out.used = rounded.matrix();
    if (out.moved != nullptr) *out.moved = rounded.error;
  }

  std::unique_ptr<SampleSource> x_;
  IntegerMoments moments_;
};

class FloatData final : public CentredData {
 public:
  explicit FloatData(SampleView<float> x) : x_(x) {
    samples_ = x.samples;
    features_ = x.features;
    feature_moments(x, mean_, total_);
  }
  Eigen::MatrixXd times(const Eigen::MatrixXd& w, int, Rounded out, const Progress& progress) const override {
    report(w, out);
    Eigen::VectorXd mean = mean_;
    return centred_times(x_, w, mean, progress);
  }
  Eigen::MatrixXd transpose_times(const Eigen::MatrixXd& q, int, Rounded out,
                                  const Progress& progress) const override {
    report(q, out);
    return centred_transpose_times(x_, mean_, q, progress);
  }
  double work(int64_t l, int) const override {
    return static_cast<double>(samples_) * static_cast<double>(features_) * static_cast<double>(l);
  }

 private:
  static void report(const Eigen::MatrixXd& m, Rounded out) {
    if (out.used != nullptr) *out.used = m;
    if (out.moved != nullptr) *out.moved = Eigen::VectorXd::Zero(m.cols());
  }

  SampleView<float> x_;
};

}  // namespace

std::unique_ptr<CentredData> centred_data(SampleView<uint8_t> x) {
  return std::make_unique<ByteData>(samples_in_memory(x));
}
std::unique_ptr<CentredData> centred_data(std::unique_ptr<SampleSource> x) {
  return std::make_unique<ByteData>(std::move(x));
}
std::unique_ptr<CentredData> centred_data(SampleView<float> x) { return std::make_unique<FloatData>(x); }

}  // namespace mlr::detail
