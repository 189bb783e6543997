// The fuzzers' seed corpora: valid inputs of every kind, written by mlr's own writers,
// so that mutation starts from files that parse. make_corpus OUT writes OUT/<target>/*.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <vector>

#include "fuzz_common.h"
#include "mlr/images.h"
#include "mlr/model.h"
#include "mlr/opencv_pca.h"
#include "mlr/recognizer.h"
#include "mlr/schema.h"
#include "mlr/seed_layout.h"
#include "mlr/watch.h"

namespace fs = std::filesystem;
using namespace mlr;

namespace {

void put(const fs::path& out, const std::string& target, const std::string& name, const std::string& bytes) {
  fs::create_directories(out / target);
  std::ofstream(out / target / name, std::ios::binary) << bytes;
}

std::shared_ptr<Recognizer> recognizer_of(std::shared_ptr<const Eigenspace> e, int64_t count) {
  Eigen::MatrixXf w(e->n_components(), count), outputs(2, count);
  std::vector<Provenance> provenance;
  for (int64_t i = 0; i < count; ++i) {
    for (int64_t j = 0; j < w.rows(); ++j) w(j, i) = static_cast<float>(i + 0.5 * j);
    outputs(0, i) = static_cast<float>(i);
    outputs(1, i) = -1.0f;
    provenance.push_back({i < count / 2 ? "2026-12-20_10-00-00" : "2026-12-20_11-00-00", i, 0.1 * i});
  }
  return std::make_shared<Recognizer>(e, w, outputs, provenance, Eigen::VectorXf::Constant(count, 0.25f));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_corpus OUT\n";
    return 2;
  }
  const fs::path out = argv[1];
  const auto fixed = fuzz::fixed_eigenspace();

  // eigenspaces: the fixed one (a vector transform) and one of a gray image
  put(out, "eigenspace", "vector", fixed->serialize());
  Eigen::VectorXf mean = Eigen::VectorXf::Constant(12, 100.0f);
  Eigen::MatrixXf components = Eigen::MatrixXf::Zero(12, 2);
  components(1, 0) = components(5, 1) = 1.0f;
  const auto image = std::make_shared<const Eigenspace>(
      mean, components, Eigen::Vector2d(5.0, 2.0), 8, 30.0, Preprocess::image(6, 8, 3, ImageColor(true), 3, 4, "camera"));
  put(out, "eigenspace", "image", image->serialize());

  // memory indexes of the fixed eigenspace, and models (one with a watch)
  const auto recognizer = recognizer_of(fixed, 6);
  put(out, "index", "six", recognizer->serialize());
  Model model(recognizer, R"({"memory":"m","samples":6})");
  put(out, "model", "plain", model.serialize());
  Eigen::MatrixXf values(3, 6);
  for (int i = 0; i < 6; ++i) values.col(i) << 1.0f * i, 2.0f, 0.5f;
  model.set_watch(std::make_shared<const Watch>(std::vector<Watch::Channel>{{"ir", 2}, {"fork", 1}}, values,
                                                Eigen::Vector3f(0.5f, 1.0f, 0.1f), 10.0, 2, 1.5));
  put(out, "model", "watch", model.serialize());
  put(out, "watch", "watch", model.watch()->serialize());
  put(out, "model", "image", Model(recognizer_of(image, 4)).serialize());

  // JSON: schemas and preprocessing
  put(out, "json", "schema", Schema({Channel::image("camera", 120, 160, 3), Channel::numeric("ir", {8}),
                                     Channel::numeric("action", {3}, "float32", "m/s", {"v", "w", "fork"})})
                                 .to_json());
  put(out, "json", "vector", fixed->preprocess().to_json());
  put(out, "json", "image", image->preprocess().to_json());
  put(out, "json", "fused",
      Preprocess::fused({Preprocess::image_part("camera", 6, 8, 3, ImageColor::red_excess(), 3, 4),
                         Preprocess::image_part("camera", 6, 8, 3, ImageColor::color_key(200, 40, 40, 30), 6, 8)})
          .to_json());

  // images
  uint8_t rgb[6 * 8 * 3], gray[6 * 8];
  for (int i = 0; i < 6 * 8 * 3; ++i) rgb[i] = static_cast<uint8_t>(i * 5);
  for (int i = 0; i < 6 * 8; ++i) gray[i] = static_cast<uint8_t>(i * 3);
  put(out, "image", "rgb.png", encode_png(rgb, 6, 8, 3));
  put(out, "image", "gray.png", encode_png(gray, 6, 8, 1));
  put(out, "image", "rgb.jpg", encode_jpeg(rgb, 6, 8, 3, 90));

  // a recording: its journal and its recording.json
  const fs::path scratch = fs::temp_directory_path() / ("mlr-corpus-" + std::to_string(::getpid()));
  fs::remove_all(scratch);
  const fs::path recording = fuzz::valid_recording(scratch);
  put(out, "journal", "three", fuzz::read_file(recording / "journal.bin"));
  // recording_json's inputs: recording.json, a NUL, then journal.bin
  put(out, "recording_json", "three", fuzz::read_file(recording / "recording.json") + std::string(1, '\0') +
                                          fuzz::read_file(recording / "journal.bin"));
  put(out, "recording_json", "schema-only", fuzz::read_file(recording / "recording.json"));

  // a seed-layout sample: a forklift recording exported with OpenCV's own writer
  {
    RecordingWriter w = RecordingWriter::create((scratch / "forklift").string(), Schema::forklift(4, 6), "f", 1.0);
    const float ir[8] = {1, 2, 3, 4, 5, 4, 3, 2}, pose[3] = {1, 2, 0.5f}, command[3] = {0.5f, 0.1f, 0};
    uint8_t pixels[4 * 6 * 3] = {};
    w.append({pixels, ir, pose, command}, 0.0);
    w.close();
    const std::string folder = export_seed(RecordingReader::open((scratch / "forklift" / "f").string()),
                                           (scratch / "seed").string());
    put(out, "seed_xml", "sample", fuzz::read_file(fs::path(folder) / "data_0000.xml"));
  }

  // cv::PCA FileStorage XML
  export_opencv_pca(*fixed, (scratch / "pca.xml").string());
  put(out, "opencv_xml", "fixed", fuzz::read_file(scratch / "pca.xml"));
  export_opencv_pca(*image, (scratch / "image.xml").string());
  put(out, "opencv_xml", "image", fuzz::read_file(scratch / "image.xml"));
  fs::remove_all(scratch);
  std::cout << "wrote the seed corpora under " << out << "\n";
  return 0;
}
