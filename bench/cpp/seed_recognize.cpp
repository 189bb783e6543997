// The seed's recognition step, kept as a baseline: a cv::PCA read from an OpenCV XML file,
// the stored samples projected once, then per query a cv::PCA::project of the query and a
// loop over the stored projections with cv::Mat temporaries for the four metrics.
//
// usage: mlr_seed_recognize MODEL.xml SAMPLES.npy OUTPUTS.npy QUERIES.npy [WARMUP=10]
//   MODEL.xml    written by mlr's Eigenspace.to_opencv (DATA_AS_COL: mean is d x 1)
//   SAMPLES.npy  the stored inputs, (t, d) uint8;  OUTPUTS.npy  their commands, (t, m) float32
//   QUERIES.npy  the queries, (q, d) uint8; the first WARMUP (cycled) run untimed first
// stdout: one JSON line {"latencies_s": [...], "indices": {"msd": [...], ...}, ...}

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <ctime>
#include <exception>
#include <fstream>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "loaded_libraries.h"
#include "npy_reader.h"

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// cv::FileStorage (OpenCV 4.6) can crash or allocate gigabytes on a truncated or hostile
// file (shared/DESIGN.md): hand it only a file of sane size that ends its root element
void CheckOpenCvXml(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::size_t>(in.tellg());
  constexpr std::size_t kMaxBytes = std::size_t{8} << 30;
  if (size < 64 || size > kMaxBytes) {
    throw std::runtime_error(path + ": expected an OpenCV XML file of 64 bytes to 8 GiB, got " +
                             std::to_string(size) + " bytes");
  }
  std::string head(64, '\0');
  in.seekg(0);
  in.read(head.data(), 64);
  const std::size_t tail_len = std::min<std::size_t>(size, 256);
  std::string tail(tail_len, '\0');
  in.seekg(static_cast<std::streamoff>(size - tail_len));
  in.read(tail.data(), static_cast<std::streamsize>(tail_len));
  if (!in) throw std::runtime_error(path + ": could not read");
  const auto last = tail.find_last_not_of(" \t\r\n");
  const std::string closing = "</opencv_storage>";
  if (head.rfind("<?xml", 0) != 0 || last == std::string::npos || last + 1 < closing.size() ||
      tail.compare(last + 1 - closing.size(), closing.size(), closing) != 0) {
    throw std::runtime_error(path +
                             ": expected an OpenCV XML file (<?xml ... </opencv_storage>): "
                             "not one, or truncated");
  }
}

// the seed's eigenspace: mean d x 1, eigenvectors n x d, eigenvalues n x 1, all CV_32F
cv::PCA LoadPca(const std::string& path, int d) {
  CheckOpenCvXml(path);
  cv::FileStorage fs(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_XML);
  if (!fs.isOpened()) throw std::runtime_error(path + ": cv::FileStorage could not open it");
  cv::PCA pca;
  pca.read(fs.root());
  const int n = pca.eigenvectors.rows;
  const auto shape = [](const cv::Mat& m) {
    return std::to_string(m.rows) + " x " + std::to_string(m.cols) + " type " + std::to_string(m.type());
  };
  if (pca.mean.type() != CV_32F || pca.mean.rows != d || pca.mean.cols != 1) {
    throw std::runtime_error(path + ": expected a mean of d x 1 = " + std::to_string(d) +
                             " x 1 CV_32F (DATA_AS_COL), got " + shape(pca.mean));
  }
  if (n < 1 || pca.eigenvectors.type() != CV_32F || pca.eigenvectors.cols != d) {
    throw std::runtime_error(path + ": expected eigenvectors n x " + std::to_string(d) + " CV_32F, got " +
                             shape(pca.eigenvectors));
  }
  if (pca.eigenvalues.type() != CV_32F || pca.eigenvalues.total() != static_cast<std::size_t>(n)) {
    throw std::runtime_error(path + ": expected " + std::to_string(n) + " CV_32F eigenvalues, got " +
                             shape(pca.eigenvalues));
  }
  pca.eigenvalues = pca.eigenvalues.reshape(1, n);  // n x 1, whichever way it was stored
  return pca;
}

struct Match {
  int index[4] = {0, 0, 0, 0};  // msd, smsd, mncs, smcs
};

// the seed's search: per stored sample, the four metrics from cv::Mat expressions (each one
// allocates temporaries); ties go to the lowest index (strict comparisons)
Match Search(const cv::Mat& q, const cv::Mat& stored, const cv::Mat& lambda) {
  Match match;
  double best_msd = std::numeric_limits<double>::infinity();
  double best_smsd = std::numeric_limits<double>::infinity();
  double best_mncs = -std::numeric_limits<double>::infinity();
  double best_smcs = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < stored.cols; ++i) {
    const cv::Mat w = stored.col(i);
    const double msd = cv::norm(q - w);
    const double smsd = cv::norm(q / lambda - w / lambda);
    const double mncs = q.dot(w) / (cv::norm(q) * cv::norm(w));
    const double smcs = (q / lambda).dot(w / lambda);
    if (msd < best_msd) {
      best_msd = msd;
      match.index[0] = i;
    }
    if (smsd < best_smsd) {
      best_smsd = smsd;
      match.index[1] = i;
    }
    if (mncs > best_mncs) {
      best_mncs = mncs;
      match.index[2] = i;
    }
    if (smcs > best_smcs) {
      best_smcs = smcs;
      match.index[3] = i;
    }
  }
  return match;
}

// the seed author's output rule (control/recognizer/output.cpp): the Euclidean and cosine
// matches must agree, else the robot stops; where the scaled pair agrees too, its match
cv::Mat Command(const Match& match, const cv::Mat& outputs) {
  if (match.index[2] != match.index[0]) return cv::Mat::zeros(1, outputs.cols, CV_32F);
  const int chosen = match.index[3] == match.index[1] ? match.index[1] : match.index[0];
  return outputs.row(chosen).clone();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5 || argc > 6) {
    std::cerr << "usage: " << argv[0] << " MODEL.xml SAMPLES.npy OUTPUTS.npy QUERIES.npy [WARMUP=10]\n";
    return 2;
  }
  try {
    const std::string model_path = argv[1];
    const int warmup = argc == 6 ? std::stoi(argv[5]) : 10;
    if (warmup < 0) throw std::invalid_argument("WARMUP must be >= 0, got " + std::to_string(warmup));
    auto samples = mlr_bench::ReadNpyMatrix<std::uint8_t>(argv[2]);
    const auto outputs_file = mlr_bench::ReadNpyMatrix<float>(argv[3]);
    const auto queries = mlr_bench::ReadNpyMatrix<std::uint8_t>(argv[4]);
    const int t = static_cast<int>(samples.rows);
    const int d = static_cast<int>(samples.cols);
    if (outputs_file.rows != samples.rows) {
      throw std::invalid_argument(std::string(argv[3]) + ": expected " + std::to_string(t) +
                                  " commands (one per stored sample), got " +
                                  std::to_string(outputs_file.rows));
    }
    if (queries.cols != samples.cols) {
      throw std::invalid_argument(std::string(argv[4]) + ": queries have " + std::to_string(queries.cols) +
                                  " values, expected " + std::to_string(d));
    }

    const auto load_start = Clock::now();
    const cv::PCA pca = LoadPca(model_path, d);
    const double load_model_seconds = SecondsSince(load_start);
    const int n = pca.eigenvectors.rows;

    // the memory: every stored sample projected once, n x t (one column each)
    const auto project_start = Clock::now();
    cv::Mat stored;
    {
      const cv::Mat rows_u8(t, d, CV_8U, samples.values.data());
      cv::Mat rows_f32, data;
      rows_u8.convertTo(rows_f32, CV_32F);
      cv::transpose(rows_f32, data);
      stored = pca.project(data);
    }
    std::vector<std::uint8_t>().swap(samples.values);
    const double project_stored_seconds = SecondsSince(project_start);

    // the seed divides by Lambda; sqrt of cv::PCA's eigenvalues is Lambda / sqrt(t), a
    // common factor that leaves every argmin and argmax unchanged
    cv::Mat lambda;
    cv::sqrt(pca.eigenvalues, lambda);
    const cv::Mat outputs(t, static_cast<int>(outputs_file.cols), CV_32F,
                          const_cast<float*>(outputs_file.values.data()));

    // one query; `projected` gets the time at which its projection was done
    const auto recognize = [&](std::size_t i, Clock::time_point* projected) {
      const cv::Mat x(d, 1, CV_8U, const_cast<std::uint8_t*>(queries.row(i)));
      cv::Mat xf;
      x.convertTo(xf, CV_32F);
      const cv::Mat q = pca.project(xf);
      *projected = Clock::now();
      const Match match = Search(q, stored, lambda);
      return std::make_pair(match, Command(match, outputs));
    };

    Clock::time_point projected;
    for (int i = 0; i < warmup; ++i) recognize(static_cast<std::size_t>(i) % queries.rows, &projected);

    std::vector<double> latencies;
    std::vector<double> project_latencies;  // the share of each latency spent projecting
    std::vector<int> indices[4];
    std::vector<std::vector<float>> commands;
    latencies.reserve(queries.rows);
    const auto loop_start = Clock::now();
    const std::clock_t cpu_start = std::clock();
    for (std::size_t i = 0; i < queries.rows; ++i) {
      const auto start = Clock::now();
      const auto [match, command] = recognize(i, &projected);
      latencies.push_back(SecondsSince(start));
      project_latencies.push_back(std::chrono::duration<double>(projected - start).count());
      for (int k = 0; k < 4; ++k) indices[k].push_back(match.index[k]);
      commands.emplace_back(command.ptr<float>(), command.ptr<float>() + command.cols);
    }
    // about the cores kept busy, OpenCV's own threads included (not over a loop too short
    // for the CPU clock's granularity)
    const double loop_seconds = SecondsSince(loop_start);
    const double cpu_seconds = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
    const nlohmann::json cpu_per_wall =
        loop_seconds >= 0.1 ? nlohmann::json(cpu_seconds / loop_seconds) : nlohmann::json(nullptr);

    nlohmann::json out;
    out["engine"] = "cv::PCA + cv::Mat loop";
    out["opencv_version"] = CV_VERSION;
    out["threads"] = cv::getNumThreads();
    out["t"] = t;
    out["d"] = d;
    out["n_components"] = n;
    out["queries"] = queries.rows;
    out["warmup"] = warmup;
    out["load_model_seconds"] = load_model_seconds;
    out["project_stored_seconds"] = project_stored_seconds;
    out["setup_seconds"] = load_model_seconds + project_stored_seconds;
    out["latencies_s"] = latencies;
    out["part_latencies_s"] = project_latencies;
    out["cpu_per_wall"] = cpu_per_wall;
    out["indices"] = {{"msd", indices[0]}, {"smsd", indices[1]}, {"mncs", indices[2]}, {"smcs", indices[3]}};
    out["commands"] = commands;
    out["blas_libraries"] = mlr_bench::LoadedBlasLibraries();
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "mlr_seed_recognize: " << error.what() << "\n";
    return 1;
  }
}
