// mlr-recognize --sim: the forklift simulation driven in closed loop by a memory
// index (observation -> the model's preprocessing -> recognition -> action), and its metrics.
#include "sim_loop.h"

#include <mlr/episodes.h>
#include <mlr/preprocess.h>
#include <mlr/sim/forklift_env.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace mlr::tools {
namespace {

using Clock = std::chrono::steady_clock;

// One observation, in buffers sized by the environment's spec, and the same as a Sample.
class ObservationBuffers {
 public:
  explicit ObservationBuffers(const std::vector<sim::ArraySpec>& spec) : spec_(spec) {
    for (const sim::ArraySpec& s : spec) {
      if (s.dtype == "uint8") {
        image_.resize(s.size());
        camera_ = s.name;
      } else {
        values_[s.name].resize(s.size());
      }
    }
  }
  sim::Observation pointers() {
    return {image_.data(), values_["ir"].data(), values_["pose"].data(), values_["fork"].data()};
  }
  // the observation's channels under the spec's names
  Sample sample() const {
    Sample out;
    for (const sim::ArraySpec& s : spec_) {
      if (s.dtype == "uint8") {
        out.add_image(s.name, static_cast<int>(s.shape[0]), static_cast<int>(s.shape[1]), static_cast<int>(s.shape[2]),
                      image_.data());
      } else {
        out.add(s.name, ValueType::kF32, s.shape, values_.at(s.name).data());
      }
    }
    return out;
  }
  const std::string& camera() const { return camera_; }

 private:
  std::vector<sim::ArraySpec> spec_;
  std::vector<uint8_t> image_;
  std::map<std::string, std::vector<float>> values_;
  std::string camera_;
};

// The model's preprocessing applied to an observation, by Preprocess::apply(Sample), the
// path every caller takes.
class ObservationFeatures {
 public:
  // Throws std::invalid_argument, saying what the model expects and what the
  // environment gives, when the preprocessing does not fit its observation.
  ObservationFeatures(const Preprocess& pre, const ObservationBuffers& obs) : pre_(pre) {
    const Sample sample = obs.sample();
    for (const PreprocessPart& part : pre.parts()) {
      try {
        camera_ = camera_ || sample.channel_for(part.channel, part.image).name == obs.camera();
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(std::string("the model's preprocessing does not fit the observation: ") + e.what());
      }
    }
    bytes_ = pre.outputs_uint8(sample);
    if (bytes_) {
      u8_.resize(pre.output_size());
    } else {
      f32_.resize(pre.output_size());
    }
    try {
      apply(sample);  // the transform checks every channel it reads
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string(e.what()) + " (the camera's size is set by --height and --width)");
    }
  }

  // Whether any part reads the camera (if none does, the environment need not render).
  bool needs_camera() const { return camera_; }

  Recognition recognize(const Recognizer& recognizer, const ObservationBuffers& obs) {
    apply(obs.sample());
    if (bytes_) return recognizer.recognize(u8_.data(), static_cast<int64_t>(u8_.size()));
    return recognizer.recognize(f32_.data(), static_cast<int64_t>(f32_.size()));
  }

 private:
  void apply(const Sample& sample) {
    if (bytes_) {
      pre_.apply(sample, u8_.data());
    } else {
      pre_.apply(sample, f32_.data());
    }
  }

  const Preprocess& pre_;
  bool camera_ = false, bytes_ = false;
  std::vector<uint8_t> u8_;
  std::vector<float> f32_;
};

// The camera a model was learned on: its image part's source size.
void default_camera(const Preprocess& pre, int& width, int& height) {
  for (const PreprocessPart& part : pre.parts()) {
    if (part.image && (part.channel.empty() || part.channel == "camera")) {
      if (width == 0) width = part.source_width;
      if (height == 0) height = part.source_height;
    }
  }
  if (width == 0) width = 160;
  if (height == 0) height = 120;
}

// an interval, or null when it is not defined (fewer than 2 episodes)
nlohmann::ordered_json finite_pair(const std::pair<double, double>& p) {
  if (std::isnan(p.first)) return nullptr;
  return {p.first, p.second};
}

}  // namespace

int run_sim_loop(const Recognizer& recognizer, const SimLoopOptions& options, std::ostream& out,
                 std::ostream& err) {
  const Preprocess& pre = recognizer.eigenspace().preprocess();
  sim::ForkliftOptions env_options;
  env_options.task = options.task;
  env_options.width = options.width;
  env_options.height = options.height;
  default_camera(pre, env_options.width, env_options.height);

  // everything that can refuse the run is checked before the first episode
  std::unique_ptr<ObservationBuffers> buffers;
  std::unique_ptr<ObservationFeatures> features;
  std::unique_ptr<sim::ForkliftEnv> env;
  try {
    if (options.episodes < 1) {
      throw std::invalid_argument("--episodes must be at least 1, got " + std::to_string(options.episodes));
    }
    env_options.validate();
    const std::vector<sim::ArraySpec> spec = sim::ForkliftEnv::observation_spec(env_options);
    buffers = std::make_unique<ObservationBuffers>(spec);
    const sim::ArraySpec action = sim::ForkliftEnv::action_spec();
    if (recognizer.output_size() != action.size()) {
      throw std::invalid_argument("the index's outputs have " + std::to_string(recognizer.output_size()) +
                                  " values, the forklift's action has " + std::to_string(action.size()) +
                                  " (velocity, angular velocity, fork target)");
    }
    features = std::make_unique<ObservationFeatures>(pre, *buffers);
    env_options.camera = features->needs_camera();
    // llvmpipe drawing on the stepping thread is the fastest at small images (docs/simulation.md)
    setenv("LP_NUM_THREADS", "0", 0);
    env = std::make_unique<sim::ForkliftEnv>(env_options);
    // the first frame makes the GL context: without one the run is refused here
    env->reset(options.first_seed, buffers->pointers());
  } catch (const std::exception& e) {
    err << "mlr-recognize --sim: " << e.what() << "\n";
    return 2;
  }

  ObservationBuffers& obs = *buffers;
  std::vector<Episode> episodes;
  const Clock::time_point start = Clock::now();
  try {
    for (int64_t k = 0; k < options.episodes; ++k) {
      Episode episode;
      episode.seed = options.first_seed + static_cast<uint64_t>(k);
      env->reset(episode.seed, obs.pointers());
      int64_t no_agreement = 0;
      double route_distance = 0;
      sim::StepResult step;
      do {
        // latency: from the observation to the command (preprocessing and recognition)
        const Clock::time_point t0 = Clock::now();
        const Recognition r = features->recognize(recognizer, obs);
        episode.latency_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        episode.gated += r.reason != Reason::kMatch;  // the safe action was given
        no_agreement += r.reason == Reason::kNoAgreement;
        step = env->step(r.output.data(), obs.pointers());
        episode.episode_return += step.reward;
        route_distance += step.info.route_distance;
        ++episode.steps;
      } while (!step.terminated && !step.truncated);

      const sim::StepInfo& info = step.info;
      episode.success = info.is_success;
      episode.collision = info.collision;
      episode.time_s = info.time;
      episode.mean_route_distance_m = route_distance / static_cast<double>(episode.steps);
      nlohmann::ordered_json line = {{"episode", k},
                                     {"seed", episode.seed},
                                     {"success", info.is_success},
                                     {"collision", info.collision},
                                     {"steps", episode.steps},
                                     {"time", info.time},
                                     {"return", episode.episode_return},
                                     {"mean_route_distance", episode.mean_route_distance_m},
                                     {"progress", info.progress},
                                     {"gate_fires", episode.gated},
                                     {"no_agreement", no_agreement},
                                     {"latency_ms_p50", quantile(episode.latency_ms, 0.5)},
                                     {"latency_ms_p99", quantile(episode.latency_ms, 0.99)}};
      if (options.task == "pallet") line["stage"] = info.stage;
      out << line.dump() << "\n" << std::flush;
      episodes.push_back(std::move(episode));
    }
  } catch (const std::exception& e) {
    err << "mlr-recognize --sim: " << e.what() << "\n";
    return 1;
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - start).count();

  // the outcome first, then what gave it; the statistics are the ones mlr evaluate reports
  const EpisodeSummary s = summarize(episodes);
  const double threshold = recognizer.options().novelty_threshold;
  const nlohmann::ordered_json summary = {
      {"episodes", s.episodes},
      {"successes", s.successes},
      {"success_rate", s.success_rate},
      {"success_ci95", {s.success_ci95.first, s.success_ci95.second}},
      {"return_mean", s.return_mean},
      {"return_ci95", finite_pair(s.return_ci95)},
      {"collisions", s.collisions},
      {"mean_route_distance", s.mean_route_distance_m},
      {"mean_time", s.mean_time_s},
      {"steps", s.steps},
      {"gate_fire_rate", s.gate_fire_rate},
      {"wall_s", wall_s},
      {"steps_per_s", static_cast<double>(s.steps) / wall_s},
      {"latency_ms_p50", s.latency_ms_p50},
      {"latency_ms_p99", s.latency_ms_p99},
      {"task", options.task},
      {"seed", options.first_seed},
      {"camera", env_options.camera ? nlohmann::ordered_json{env_options.height, env_options.width}
                                    : nlohmann::ordered_json()},
      {"rule", recognizer.options().rule.to_string()},
      {"novelty_threshold",
       std::isfinite(threshold) ? nlohmann::ordered_json(threshold) : nlohmann::ordered_json()}};
  out << summary.dump() << "\n" << std::flush;
  return 0;
}

}  // namespace mlr::tools
