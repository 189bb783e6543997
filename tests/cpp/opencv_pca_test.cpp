// Tests the cv::PCA interchange (opencv_pca.h): our files read by OpenCV itself,
// OpenCV's files read by us, exact round trips, and damaged XML never crashing.
#include "mlr/opencv_pca.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "mlr/error.h"
#include "mlr/learn.h"
#include "test_data.h"

namespace mlr {
namespace {

using testing::Outcome;
using testing::outcome_of;
using testing::Rng;
using testing::throws_with;

// float samples (d x t) with a decaying spectrum, and the model mlr learns of them
Eigen::MatrixXf pca_data(int64_t d, int64_t t, uint64_t seed) {
  return testing::spectrum_data(d, t, testing::decaying(6, 300.0, 0.6), 10.0, 0.05, seed).cast<float>();
}

Eigenspace learned(const Eigen::MatrixXf& x, int64_t n, Preprocess preprocess = {}) {
  LearnOptions o;
  o.n_components = n;
  o.preprocess = std::move(preprocess);
  return learn(x, o);
}

cv::Mat as_cv(const Eigen::MatrixXf& x) {
  cv::Mat m(static_cast<int>(x.rows()), static_cast<int>(x.cols()), CV_32F);
  for (int i = 0; i < m.rows; ++i) {
    for (int j = 0; j < m.cols; ++j) m.at<float>(i, j) = x(i, j);
  }
  return m;
}

cv::PCA read_with_opencv(const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::READ);
  EXPECT_TRUE(fs.isOpened()) << path;
  cv::PCA pca;
  pca.read(fs.root());
  return pca;
}

// what we export, cv::PCA::read loads: vectors (n x d), values Lambda^2 / t, mean
// (d x 1), as float, and cv::PCA::project agrees with Eigenspace::project; in each
// of FileStorage's formats
TEST(OpenCvPca, OpenCvReadsOurExport) {
  const int64_t d = 20, t = 50, n = 3;
  const Eigen::MatrixXf x = pca_data(d, t, 1);
  const Eigenspace e = learned(x, n);
  testing::TempDir dir;
  for (const char* name : {"model.xml", "model.yml", "model.json"}) {
    SCOPED_TRACE(name);
    const std::string path = dir.file(name);
    export_opencv_pca(e, path);
    const cv::PCA pca = read_with_opencv(path);
    ASSERT_EQ(pca.eigenvectors.rows, n);
    ASSERT_EQ(pca.eigenvectors.cols, d);
    ASSERT_EQ(pca.eigenvectors.type(), CV_32F);
    ASSERT_EQ(pca.mean.rows, d);
    ASSERT_EQ(pca.mean.cols, 1);
    ASSERT_EQ(pca.eigenvalues.rows * pca.eigenvalues.cols, n);
    // floats are written with 9 significant digits, enough to come back exactly
    for (int k = 0; k < n; ++k) {
      for (int p = 0; p < d; ++p) ASSERT_EQ(pca.eigenvectors.at<float>(k, p), e.components()(p, k));
      EXPECT_EQ(pca.eigenvalues.at<float>(k),
                static_cast<float>(e.singular_values()[k] * e.singular_values()[k] / static_cast<double>(t)));
    }
    for (int p = 0; p < d; ++p) ASSERT_EQ(pca.mean.at<float>(p), e.mean()[p]);
    // projection of new samples, by OpenCV and by us
    const Eigen::MatrixXf query = pca_data(d, 7, 2);
    const cv::Mat theirs = pca.project(as_cv(query));
    const Eigen::MatrixXf ours = e.project(query);
    ASSERT_EQ(theirs.rows, n);
    ASSERT_EQ(theirs.cols, 7);
    for (int j = 0; j < 7; ++j) {
      const double scale = (query.col(j) - e.mean()).norm();
      for (int k = 0; k < n; ++k) {
        EXPECT_NEAR(theirs.at<float>(k, j), ours(k, j), 1e-5 * scale) << "omega(" << k << ", " << j << ")";
      }
    }
  }
}

// a model cv::PCA computed itself and wrote with PCA::write comes in with its
// components (up to sign), mean, and Lambda = sqrt(values * t);
// it is also the model mlr learns from the same samples
TEST(OpenCvPca, WeReadOpenCvsOwnModel) {
  const int64_t d = 30, t = 40, n = 3;
  const Eigen::MatrixXf x = pca_data(d, t, 3);
  const cv::PCA pca(as_cv(x), cv::noArray(), cv::PCA::DATA_AS_COL, static_cast<int>(n));
  testing::TempDir dir;
  const std::string path = dir.file("opencv.xml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    pca.write(fs);
  }
  const Eigenspace e = import_opencv_pca(path, t);
  ASSERT_EQ(e.n_features(), d);
  ASSERT_EQ(e.n_components(), n);
  EXPECT_EQ(e.n_samples(), t);
  EXPECT_EQ(e.preprocess(), Preprocess::vector(d));
  for (int k = 0; k < n; ++k) {
    // each component is OpenCV's, value for value, up to its sign
    double dot = 0;
    for (int p = 0; p < d; ++p) dot += double{e.components()(p, k)} * pca.eigenvectors.at<float>(k, p);
    const float sign = dot < 0 ? -1.0f : 1.0f;
    for (int p = 0; p < d; ++p) ASSERT_EQ(e.components()(p, k), sign * pca.eigenvectors.at<float>(k, p));
    // the values are read from their 9-digit text, so they match the float to its precision
    EXPECT_NEAR(e.singular_values()[k],
                std::sqrt(double{pca.eigenvalues.at<float>(k)} * static_cast<double>(t)),
                1e-7 * e.singular_values()[k]);
  }
  for (int p = 0; p < d; ++p) ASSERT_EQ(e.mean()[p], pca.mean.at<float>(p));
  EXPECT_NEAR(e.total_variance(), e.singular_values().squaredNorm(), 1e-12 * e.total_variance());
  // OpenCV works in float: agreement with our model to float precision
  const Eigenspace ours = learned(x, n);
  for (int k = 0; k < n; ++k) {
    EXPECT_NEAR(e.singular_values()[k], ours.singular_values()[k], 1e-4 * ours.singular_values()[0]);
  }
  EXPECT_LE(testing::largest_principal_angle(e.components().cast<double>(), ours.components().cast<double>()),
            1e-3);
  EXPECT_LE((e.mean() - ours.mean()).cwiseAbs().maxCoeff(), 1e-4);
  // without the sample count, which cv::PCA does not record, import refuses
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { (void)import_opencv_pca(path); }, "give n_samples"));
}

void expect_identical(const Eigenspace& a, const Eigenspace& b) {
  EXPECT_EQ(a.mean(), b.mean());
  EXPECT_EQ(a.components(), b.components());
  EXPECT_EQ(a.singular_values(), b.singular_values()) << "Lambda is restored exactly, not from float values";
  EXPECT_EQ(a.n_samples(), b.n_samples());
  EXPECT_EQ(a.total_variance(), b.total_variance());
  EXPECT_EQ(a.preprocess(), b.preprocess());
}

// export -> import restores the model exactly, its image transform included
TEST(OpenCvPca, RoundTripIsExact) {
  testing::TempDir dir;
  const std::string path = dir.file("round.xml");
  const Eigen::MatrixXf x = pca_data(12, 30, 4);
  for (const Preprocess& pre :
       {Preprocess::vector(12), Preprocess::image(4, 6, 3, true, 3, 4), Preprocess::image(2, 2, 3, false),
        Preprocess::image(4, 6, 3, ImageColor::red_excess(), 3, 4),
        Preprocess::image(8, 6, 3, ImageColor::color_key(184, 146, 94, 4), 3, 4, "", ImageCrop{1, 0, 6, 6})}) {
    SCOPED_TRACE(pre.to_json());
    const Eigenspace e = learned(x, 4, pre);
    export_opencv_pca(e, path);
    expect_identical(e, import_opencv_pca(path));
  }
}

// any valid model survives the round trip, whatever its sample count
TEST(OpenCvPca, RoundTripKeepsAnySampleCount) {
  testing::TempDir dir;
  const std::string path = dir.file("count.xml");
  const Eigen::VectorXd sigma = (Eigen::VectorXd(2) << 2.0, 1.0).finished();
  for (int64_t t : {int64_t{2}, int64_t{1} << 31, int64_t{5'000'000'000}}) {
    SCOPED_TRACE("n_samples " + std::to_string(t));
    const Eigenspace e(Eigen::VectorXf::Ones(3), Eigen::MatrixXf::Identity(3, 2), sigma, t, 6.0,
                       Preprocess::vector(3));
    export_opencv_pca(e, path);
    std::string message;
    Eigenspace back = e;
    ASSERT_EQ(outcome_of([&] { back = import_opencv_pca(path); }, &message), Outcome::kAccepted) << message;
    EXPECT_EQ(back.n_samples(), t);
  }
}

// a small valid export and the index just past its closing </opencv_storage>
struct ValidXml {
  std::string bytes;
  size_t complete;
};

ValidXml valid_xml(const testing::TempDir& dir) {
  const Eigenspace e = learned(pca_data(6, 12, 5), 2, Preprocess::image(2, 3, 1, false));
  const std::string path = dir.file("valid.xml");
  export_opencv_pca(e, path);
  ValidXml v{testing::read_bytes(path), 0};
  const size_t close = v.bytes.rfind("</opencv_storage>");
  EXPECT_NE(close, std::string::npos);
  v.complete = close + std::string("</opencv_storage>").size();
  return v;
}

// every truncation that cuts into the document is a FormatError (one that only drops
// the trailing newline leaves a complete document, which is read)
TEST(OpenCvPca, EveryTruncationIsAFormatError) {
  testing::TempDir dir;
  const ValidXml v = valid_xml(dir);
  ASSERT_EQ(outcome_of([&] { (void)import_opencv_pca(dir.file("valid.xml")); }), Outcome::kAccepted);
  const std::string path = dir.file("cut.xml");
  for (size_t n = 0; n < v.bytes.size(); ++n) {
    testing::write_bytes(path, v.bytes.substr(0, n));
    std::string message;
    const Outcome o = outcome_of([&] { (void)import_opencv_pca(path); }, &message);
    ASSERT_EQ(o, n < v.complete ? Outcome::kFormatError : Outcome::kAccepted)
        << n << " of " << v.bytes.size() << " bytes: " << message;
  }
}

// random byte changes: either still a valid file (a digit changed) or a
// FormatError, never a crash or another exception; and every change to a '<', '>'
// or '"' after the <?xml ...?> declaration (which is skipped) breaks the document
TEST(OpenCvPca, ByteFlipsNeverCrash) {
  testing::TempDir dir;
  const ValidXml v = valid_xml(dir);
  const std::string path = dir.file("flipped.xml");
  Rng rng(6);
  int format_errors = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    std::string damaged = v.bytes;
    const size_t at = static_cast<size_t>(rng.integer(0, static_cast<int64_t>(v.complete) - 1));
    damaged[at] = static_cast<char>(damaged[at] ^ static_cast<char>(rng.integer(1, 255)));
    testing::write_bytes(path, damaged);
    std::string message;
    const Outcome o = outcome_of([&] { (void)import_opencv_pca(path); }, &message);
    ASSERT_NE(o, Outcome::kOtherError) << "byte " << at << ": " << message;
    format_errors += o == Outcome::kFormatError;
  }
  EXPECT_GT(format_errors, 0);
  for (size_t at = v.bytes.find("?>") + 2; at < v.complete; ++at) {
    const char c = v.bytes[at];
    if (c != '<' && c != '>' && c != '"') continue;
    for (char replacement : {' ', 'a', '\0'}) {
      std::string damaged = v.bytes;
      damaged[at] = replacement;
      testing::write_bytes(path, damaged);
      std::string message;
      ASSERT_EQ(outcome_of([&] { (void)import_opencv_pca(path); }, &message), Outcome::kFormatError)
          << "'" << c << "' at byte " << at << " replaced by " << int{replacement} << ": " << message;
    }
  }
}

// hostile or foreign files are refused by name, without handing them to OpenCV
TEST(OpenCvPca, RejectsForeignAndHostileFiles) {
  testing::TempDir dir;
  const std::string path = dir.file("bad.xml");
  const std::string head = "<?xml version=\"1.0\"?>\n<opencv_storage>\n";
  const std::string tail = "</opencv_storage>\n";
  auto matrix = [](const std::string& name, int rows, int cols, const std::string& data,
                   const std::string& dt = "f") {
    return "<" + name + " type_id=\"opencv-matrix\"><rows>" + std::to_string(rows) + "</rows><cols>" +
           std::to_string(cols) + "</cols><dt>" + dt + "</dt><data>" + data + "</data></" + name + ">\n";
  };
  const std::string vectors = matrix("vectors", 2, 3, "1 0 0 0 1 0");
  const std::string values = matrix("values", 2, 1, "2 1");
  const std::string mean = matrix("mean", 3, 1, "0 0 0");
  const std::string name = "<name>PCA</name>\n";
  struct Case {
    std::string bytes;
    std::string problem;
  };
  const Case cases[] = {
      {"\x89PNG\r\n\x1a\n" + std::string(50, 'x'), "not an OpenCV XML file"},
      {"", "not an OpenCV XML file"},
      {"\x1f\x8b\x08" + std::string(50, '\0'), "compressed"},
      {"%YAML:1.0\n---\nname: PCA\n", "YAML or JSON"},
      {"{\n  \"name\": \"PCA\"\n}\n", "YAML or JSON"},
      {head + "<foo>1</foo>\n" + tail, "not a cv::PCA model"},
      {head + name + vectors + values + tail, "needs <vectors>, <values> and <mean>"},
      {"<?xml version=\"1.0\"?>\n<other>" + name + "</other>\n", "the root element is <other>"},
      {head + std::string(200, '<') + tail, "expected an element name"},
      {head +
           [] {
             std::string s;
             for (int i = 0; i < 100; ++i) s += "<a>";
             for (int i = 0; i < 100; ++i) s += "</a>";
             return s;
           }() +
           tail,
       "nest deeper than 16"},
      {head + name +
           [] {
             std::string s;
             for (int i = 0; i < 5000; ++i) s += "<a/>";
             return s;
           }() +
           tail,
       "more than 4096 elements and attributes"},
      {head + name + matrix("vectors", 1 << 30, 1 << 30, "1 2 3") + values + mean + tail,
       "but <data> has only"},
      {head + name + matrix("vectors", 2, 3, "1 0 0 0 1    ") + values + mean + tail,
       "<data> has 5 values, expected 6"},
      {head + name + matrix("vectors", 2, 3, "1 0 0 0 1 0 7") + values + mean + tail,
       "more values than rows x cols"},
      {head + name + matrix("vectors", 2, 3, "1 0 nan 0 1 0") + values + mean + tail,
       "expected a finite number"},
      {head + name + matrix("vectors", 2, 3, "1 0 1e999 0 1 0") + values + mean + tail,
       "expected a finite number"},
      {head + name + matrix("vectors", 0, 3, "") + values + mean + tail, "must be a count in [1, 2^31]"},
      {head + name + matrix("vectors", 2, 3, "1 0 0 0 1 0", "3f") + values + mean + tail,
       "<dt> must be one channel"},
      {head + name + vectors + values + matrix("mean", 4, 1, "0 0 0 0") + tail,
       "<mean> is 4 x 1, expected 3 x 1"},
      {head + name + vectors + matrix("values", 3, 1, "3 2 1") + mean + tail,
       "<values> holds 3 values, expected 2"},
      {head + name + vectors + matrix("values", 2, 1, "2 -1") + mean + tail, "negative eigenvalue"},
      {head + name + vectors + matrix("values", 2, 1, "1 2") + mean + "<mlr_n_samples>5</mlr_n_samples>" +
           tail,
       "inconsistent model (Eigenspace: singular values must decrease)"},
      {head + name + vectors + values + mean + "<mlr_n_samples>0</mlr_n_samples>" + tail,
       "must be a count >= 1"},
      {head + name + vectors + values + mean + "<mlr_n_samples>2.5</mlr_n_samples>" + tail,
       "must be a count >= 1"},
      {head + name + vectors + values + mean + "<mlr_n_samples>ten</mlr_n_samples>" + tail,
       "must be a count >= 1"},
      {head + name + vectors + values + mean +
           "<mlr_n_samples>5</mlr_n_samples><mlr_total_variance>x</mlr_total_variance>" + tail,
       "<mlr_total_variance> must be a number"},
      {head + "<name>P&bogus;CA</name>\n" + vectors + values + mean + tail,
       "unknown character entity &bogus;"},
      {head + "<name>PCA</name>\n" + vectors + values + mean + tail + "<extra/>", "unexpected content after"},
      {head + name + vectors + values + mean, "the file ends inside <opencv_storage>"},
      {head + name + "<vectors type_id=\"opencv-matrix\"><rows>2</rows></vectors>" + values + mean + tail,
       "needs <rows>, <cols>, <dt> and <data>"},
      {head + name + "<vectors><rows>2</rows></vectors>" + values + mean + tail, "is not an opencv-matrix"},
      {head + name + vectors + values + mean +
           "<mlr_n_samples>5</mlr_n_samples><mlr_preprocess_kind>image</mlr_preprocess_kind>" + tail,
       "is missing for an image preprocessing"},
  };
  for (const Case& c : cases) {
    testing::write_bytes(path, c.bytes);
    EXPECT_TRUE(throws_with<FormatError>([&] { (void)import_opencv_pca(path, 5); }, path + ": "))
        << c.problem;
    EXPECT_TRUE(throws_with<FormatError>([&] { (void)import_opencv_pca(path, 5); }, c.problem)) << c.problem;
  }
  // a hand-written minimal file is fine
  testing::write_bytes(path, head + name + vectors + values + mean + tail);
  const Eigenspace e = import_opencv_pca(path, 5);
  EXPECT_EQ(e.singular_values(), (Eigen::VectorXd(2) << std::sqrt(10.0), std::sqrt(5.0)).finished());
  // and a missing file is an IoError
  EXPECT_THROW((void)import_opencv_pca(dir.file("missing.xml"), 5), IoError);
  EXPECT_THROW((void)import_opencv_pca(dir.path().string(), 5), FormatError);
}

}  // namespace
}  // namespace mlr
