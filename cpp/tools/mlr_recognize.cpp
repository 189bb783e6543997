// mlr-recognize: the standalone recognizer. Loads a model and a memory index,
// recognises each query (image files, folders of images, or raw float32 vectors on
// standard input) and prints one JSON line per query, or drives the forklift
// simulation with them (--sim). No Python involved.
#include <mlr/mlr.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#ifdef MLR_WITH_SIM
#include "sim_loop.h"
#endif

namespace {

constexpr const char* kUsage = R"(usage: mlr-recognize --model MODEL [options] [QUERY ...]
       mlr-recognize --model MODEL --sim [sim options] [options]

Recognises each query against a model's memory and prints one JSON line per query:
each metric's best stored sample and score, the consensus, how many metrics agree,
the novelty, the command to give and where the matched sample came from.

queries:
  QUERY ...                image files, or folders of images (taken in name order);
                           the model's preprocessing (gray, resize) is applied
  --stdin                  read raw queries from standard input instead: float32
                           vectors of the model's d values, back to back
  --projected              with --stdin: the vectors are n coordinates, not d values

closed loop (--sim): drive the forklift simulation with the index
  --sim                    each step: the observation -> the model's preprocessing
                           (the camera image, or a fused transform's channels image,
                           ir, pose, fork) -> recognition -> its output as the action
                           (velocity, angular velocity, fork target); when the novelty
                           gate fires or the rule chooses no sample, the index's safe
                           output (a stop). An episode ends on success, a collision or
                           the time limit. MLR_GL_BACKEND=osmesa|egl picks the
                           renderer (default: OSMesa, else EGL).
  --task TASK              route or pallet (default: the task the model's memory
                           was recorded on, else route)
  --episodes N             how many episodes (default 20)
  --seed S                 the first episode's seed; the next use S+1, S+2, ... (default 0)
  --width W, --height H    the camera in pixels (default: the size the model's
                           preprocessing takes, else 160 x 120)
  It prints one JSON line per episode (episode, seed, success, collision, steps,
  time in simulated s, return, mean_route_distance in m, progress, gate_fires: steps
  given the safe action (novel, or no agreement), no_agreement, latency_ms_p50/_p99:
  observation to command, in milliseconds), then a summary line with the statistics
  mlr evaluate reports (episodes, successes, success_rate, success_ci95: the 95%
  Wilson interval, return_mean, return_ci95: the 95% t-interval, collisions,
  mean_route_distance, mean_time, steps, gate_fire_rate: per step, wall_s,
  steps_per_s, latency_ms_p50/_p99 over all steps, and the task, seed, camera, rule
  and novelty_threshold used). Equal runs differ only in wall_s, steps_per_s and the
  latencies.

options:
  --model MODEL            the model file (mlr.Model.save, `mlr learn ROOT`); a model
                           in the three-file layout (model.mlr with model.idx and
                           model.json beside it) loads too
  --index INDEX            an eigenspace given as MODEL (.mlr, or a cv::PCA .xml with
                           mlr_n_samples) with its memory index apart (Recognizer.save)
  --rule RULE              vote, agree, agree:msd,mncs,..., or a metric name
                           (default: the index's own)
  --novelty-threshold X    a number, or "none" to disable the gate (default: the index's)
  --json                   accepted and changes nothing: every mode prints JSON lines
  -h, --help               this text
  --version                the version

exit status: 0 if every query was recognised (--sim: every episode ran, whatever its
outcome), 1 if any failed (its line holds "error"; --sim: the simulation failed), 2 for
a usage error, an unreadable model or index, or with --sim a model or index that does
not fit the environment (the message says what it expects and what it got), or no GL
context.
)";

struct Arguments {
  std::string model, index, rule, threshold;
  bool use_stdin = false, projected = false;
  std::vector<std::string> queries;
  bool sim = false;
  std::string task;  // default: the model's card, else route
  int64_t episodes = 20;
  uint64_t seed = 0;
  int width = 0, height = 0;
};

[[noreturn]] void usage_error(const std::string& message) {
  std::cerr << "mlr-recognize: " << message << "\n(see mlr-recognize --help)\n";
  std::exit(2);
}

// A whole number in [low, high], or a usage error naming the option and the value.
int64_t parse_integer(const std::string& name, const std::string& text, int64_t low, int64_t high) {
  size_t used = 0;
  long long v = 0;
  try {
    v = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || v < low || v > high) {
    usage_error(name + " expects a whole number from " + std::to_string(low) + " to " + std::to_string(high) +
                ", got '" + text + "'");
  }
  return v;
}

Arguments parse(int argc, char** argv) {
  Arguments a;
  bool sim_option = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) usage_error(std::string(name) + " needs a value");
      return argv[++i];
    };
    auto integer = [&](const char* name, int64_t low, int64_t high) {
      sim_option = true;
      return parse_integer(name, value(name), low, high);
    };
    if (arg == "-h" || arg == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (arg == "--version") {
      std::cout << "mlr-recognize " << mlr::version() << "\n";
      std::exit(0);
    } else if (arg == "--model") {
      a.model = value("--model");
    } else if (arg == "--index") {
      a.index = value("--index");
    } else if (arg == "--rule") {
      a.rule = value("--rule");
    } else if (arg == "--novelty-threshold") {
      a.threshold = value("--novelty-threshold");
    } else if (arg == "--stdin") {
      a.use_stdin = true;
    } else if (arg == "--projected") {
      a.projected = true;
    } else if (arg == "--json") {
      // every mode prints JSON lines already
    } else if (arg == "--sim") {
      a.sim = true;
    } else if (arg == "--task") {
      a.task = value("--task");
      sim_option = true;
    } else if (arg == "--episodes") {
      a.episodes = integer("--episodes", 1, 1'000'000'000);
    } else if (arg == "--seed") {
      a.seed = static_cast<uint64_t>(integer("--seed", 0, INT64_MAX));
    } else if (arg == "--width") {
      a.width = static_cast<int>(integer("--width", 1, 1 << 20));
    } else if (arg == "--height") {
      a.height = static_cast<int>(integer("--height", 1, 1 << 20));
    } else if (!arg.empty() && arg[0] == '-') {
      usage_error("unknown option " + arg);
    } else {
      a.queries.push_back(arg);
    }
  }
  if (a.model.empty()) usage_error("--model is required");
  if (a.sim) {
    if (a.use_stdin || !a.queries.empty()) usage_error("--sim takes no queries (no files, no --stdin)");
  } else if (sim_option) {
    usage_error("--task, --episodes, --seed, --width and --height go with --sim");
  } else if (a.use_stdin == !a.queries.empty()) {
    usage_error("give query files, --stdin or --sim (one of them)");
  }
  if (a.projected && !a.use_stdin) usage_error("--projected goes with --stdin");
  return a;
}

nlohmann::json to_json(const mlr::Recognition& r) {
  nlohmann::json best = nlohmann::json::object();
  for (int m = 0; m < mlr::kMetrics; ++m) {
    best[mlr::metric_name(static_cast<mlr::Metric>(m))] = {{"index", r.best[m].index},
                                                           {"score", r.best[m].score}};
  }
  nlohmann::json out = {{"best", best},
                        {"consensus", r.consensus >= 0 ? nlohmann::json(r.consensus) : nlohmann::json()},
                        {"agreement", r.agreement},
                        {"novelty", std::isfinite(r.novelty) ? nlohmann::json(r.novelty) : nlohmann::json()},
                        {"reason", mlr::reason_name(r.reason)},
                        {"output", r.output}};
  if (r.consensus >= 0 && (!r.provenance.recording.empty() || r.provenance.index >= 0)) {
    out["provenance"] = {
        {"recording", r.provenance.recording},
        {"index", r.provenance.index},
        {"time_stamp", std::isfinite(r.provenance.time_stamp) ? nlohmann::json(r.provenance.time_stamp)
                                                              : nlohmann::json()}};
  } else {
    out["provenance"] = nlohmann::json();
  }
  return out;
}

// The feature vector of an image file under the model's preprocessing.
std::vector<uint8_t> image_query(const std::string& path, const mlr::Eigenspace& e) {
  const mlr::Image image = mlr::read_image(path);
  const mlr::Preprocess& pre = e.preprocess();
  std::vector<uint8_t> x(e.n_features());
  if (pre.is_image()) {
    pre.apply(image.pixels.data(), image.height, image.width, image.channels, x.data());
  } else {
    if (static_cast<int64_t>(image.pixels.size()) != e.n_features()) {
      throw std::invalid_argument("expected an image of " + std::to_string(e.n_features()) + " values, got " +
                                  std::to_string(image.height) + " x " + std::to_string(image.width) + " x " +
                                  std::to_string(image.channels));
    }
    x = image.pixels;
  }
  return x;
}

std::vector<std::string> expand(const std::vector<std::string>& queries) {
  std::vector<std::string> files;
  for (const std::string& q : queries) {
    if (std::filesystem::is_directory(q)) {
      std::vector<std::string> inside;
      for (const auto& entry : std::filesystem::directory_iterator(q)) {
        std::string ext = entry.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
        if (entry.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" ||
                                        ext == ".pgm" || ext == ".ppm" || ext == ".tif" || ext == ".tiff")) {
          inside.push_back(entry.path().string());
        }
      }
      std::sort(inside.begin(), inside.end());
      files.insert(files.end(), inside.begin(), inside.end());
    } else {
      files.push_back(q);
    }
  }
  return files;
}

}  // namespace

int main(int argc, char** argv) {
  const Arguments args = parse(argc, argv);
#ifndef MLR_WITH_SIM
  if (args.sim) {
    std::cerr << "mlr-recognize: --sim: this binary was built without the simulation (MLR_BUILD_SIM=OFF)\n";
    return 2;
  }
#endif
  std::shared_ptr<const mlr::Eigenspace> eigenspace;
  std::unique_ptr<mlr::Recognizer> recognizer;
  std::string task = args.task;
  try {
    const std::string ext = std::filesystem::path(args.model).extension().string();
    if (args.index.empty()) {
      // one model file (or the three-file layout beside it)
      const mlr::Model model = mlr::Model::load(args.model);
      eigenspace = model.eigenspace_ptr();
      recognizer = std::make_unique<mlr::Recognizer>(model.recognizer());
      if (task.empty()) task = model.card_string("task");
    } else {
      // an eigenspace (or a cv::PCA file) and a memory index given apart
      eigenspace = std::make_shared<mlr::Eigenspace>(ext == ".xml" ? mlr::import_opencv_pca(args.model)
                                                                   : mlr::Eigenspace::load(args.model));
      recognizer = std::make_unique<mlr::Recognizer>(mlr::Recognizer::load(args.index, eigenspace));
    }
    mlr::RecognizerOptions options = recognizer->options();
    if (!args.rule.empty()) options.rule = mlr::ConsensusRule::parse(args.rule);
    if (!args.threshold.empty()) {
      if (args.threshold == "none") {
        options.novelty_threshold = INFINITY;
      } else {
        size_t used = 0;
        options.novelty_threshold = std::stod(args.threshold, &used);
        if (used != args.threshold.size()) throw std::invalid_argument("--novelty-threshold: not a number");
      }
    }
    recognizer->set_options(options);
  } catch (const std::exception& e) {
    std::cerr << "mlr-recognize: " << e.what() << "\n";
    return 2;
  }
#ifdef MLR_WITH_SIM
  if (args.sim) {
    return mlr::tools::run_sim_loop(
        *recognizer, {task.empty() ? "route" : task, args.episodes, args.seed, args.width, args.height}, std::cout, std::cerr);
  }
#endif
  bool failed = false;
  auto emit = [&](nlohmann::json line) { std::cout << line.dump() << "\n"; };
  if (args.use_stdin) {
    const int64_t length = args.projected ? eigenspace->n_components() : eigenspace->n_features();
    std::vector<float> x(length);
    for (int64_t q = 0;; ++q) {
      const size_t got = std::fread(x.data(), sizeof(float), x.size(), stdin);
      if (got == 0 && std::feof(stdin)) break;
      nlohmann::json line = {{"query", q}};
      if (got != x.size()) {
        line["error"] = "standard input ended inside query " + std::to_string(q) + " (" +
                        std::to_string(got) + " of " + std::to_string(x.size()) + " float32 values)";
        emit(line);
        failed = true;
        break;
      }
      try {
        const mlr::Recognition r = args.projected ? recognizer->recognize_projected(x.data(), length)
                                                  : recognizer->recognize(x.data(), length);
        line.update(to_json(r));
      } catch (const std::exception& e) {
        line["error"] = e.what();
        failed = true;
      }
      emit(line);
    }
  } else {
    const std::vector<std::string> files = expand(args.queries);
    if (files.empty()) {
      std::cerr << "mlr-recognize: no image files in the given folders\n";
      return 2;
    }
    for (const std::string& file : files) {
      nlohmann::json line = {{"query", file}};
      try {
        const std::vector<uint8_t> x = image_query(file, *eigenspace);
        line.update(to_json(recognizer->recognize(x.data(), static_cast<int64_t>(x.size()))));
      } catch (const std::exception& e) {
        line["error"] = e.what();
        failed = true;
      }
      emit(line);
    }
  }
  std::cout.flush();
  return failed ? 1 : 0;
}
