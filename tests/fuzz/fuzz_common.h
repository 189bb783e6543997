// What every fuzz target shares: the errors a parser may answer bad input with (anything
// else escaping, a crash, a leak or undefined behaviour is a bug), a scratch folder of
// this process for the targets that read files, and the fixed eigenspace the memory-index
// target and the corpus share.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>

#include "mlr/eigenspace.h"
#include "mlr/error.h"
#include "mlr/preprocess.h"
#include "mlr/recording.h"

namespace mlr::fuzz {

/// Runs f; the errors mlr documents for bad input are answers, not findings.
template <typename F>
void expect_clean(F&& f) {
  try {
    f();
  } catch (const FormatError&) {
  } catch (const IoError&) {
  } catch (const std::invalid_argument&) {
  }
}

/// A folder of this process (under TMPDIR, /dev/shm where it exists: the file targets
/// write each input there), emptied for each input.
inline const std::filesystem::path& scratch() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path base = std::filesystem::exists("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path();
    auto d = base / ("mlr-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline void fresh_scratch() {
  std::error_code ignored;
  for (const auto& entry : std::filesystem::directory_iterator(scratch(), ignored)) {
    std::filesystem::remove_all(entry.path(), ignored);
  }
}

inline void write_file(const std::filesystem::path& path, const uint8_t* data, size_t size) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

/// 4 features, 2 components: what the memory-index target's inputs belong to.
inline std::shared_ptr<const Eigenspace> fixed_eigenspace() {
  static const auto e = [] {
    Eigen::VectorXf mean(4);
    mean << 0.5f, -1.0f, 2.0f, 0.0f;
    Eigen::MatrixXf components = Eigen::MatrixXf::Zero(4, 2);
    components(0, 0) = 1.0f;
    components(2, 1) = 1.0f;
    return std::make_shared<const Eigenspace>(mean, components, Eigen::Vector2d(3.0, 1.0), 10, 11.0,
                                              Preprocess::vector(4, "state"));
  }();
  return e;
}

/// A small valid recording under root, named "r": numeric channels ir (3 float32) and
/// step (1 int64), a 4 x 4 gray image camera; three samples. Returns its folder.
inline std::filesystem::path valid_recording(const std::filesystem::path& root) {
  const Schema schema({Channel::numeric("ir", {3}), Channel::numeric("step", {1}, "int64"), Channel::image("camera", 4, 4, 1)});
  RecordingWriter w = RecordingWriter::create(root.string(), schema, "r", 10.0);
  for (int i = 0; i < 3; ++i) {
    const float ir[3] = {1.0f * i, 2.0f, 3.0f};
    const int64_t step = i;
    uint8_t pixels[16];
    for (int k = 0; k < 16; ++k) pixels[k] = static_cast<uint8_t>(16 * k + i);
    w.append({ir, &step, pixels}, 0.1 * i);
  }
  w.close();
  return root / "r";
}

inline std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace mlr::fuzz
