// mlr-recognize --sim: the forklift simulation driven in closed loop by a memory
// index (observation -> the model's preprocessing -> recognition -> action), and its metrics.
#include "sim_loop.h"

#include <mlr/preprocess.h>
#include <mlr/sim/forklift_env.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace mlr::tools {
namespace {

using Clock = std::chrono::steady_clock;

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s;
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? " x " : "") + std::to_string(shape[i]);
  return s;
}

// A channel's spec by name; a vector or image transform's unnamed channel is the camera.
const sim::ArraySpec* find_channel(const std::vector<sim::ArraySpec>& spec, const std::string& channel) {
  const std::string name = channel.empty() ? "image" : channel;
  for (const sim::ArraySpec& s : spec) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

std::string channel_names(const std::vector<sim::ArraySpec>& spec) {
  std::string s;
  for (const sim::ArraySpec& c : spec) s += (s.empty() ? "" : ", ") + c.name;
  return s;
}

// One observation, in buffers sized by the environment's spec.
struct ObservationBuffers {
  explicit ObservationBuffers(const std::vector<sim::ArraySpec>& spec) {
    for (const sim::ArraySpec& s : spec) {
      if (s.name == "image") image.resize(s.size());
      if (s.name == "ir") ir.resize(s.size());
      if (s.name == "pose") pose.resize(s.size());
      if (s.name == "fork") fork.resize(s.size());
    }
  }
  sim::Observation pointers() { return {image.data(), ir.data(), pose.data(), fork.data()}; }
  const std::vector<float>& values(const std::string& channel) const {
    return channel == "ir" ? ir : channel == "pose" ? pose : fork;
  }
  std::vector<uint8_t> image;
  std::vector<float> ir, pose, fork;
};

// The model's preprocessing applied to an observation: the camera image through an
// image transform, or each part of a fused transform from the channel it names (as
// Preprocess.apply_sample does in Python).
class ObservationFeatures {
 public:
  // Throws std::invalid_argument, saying what the model expects and what the
  // environment gives, when the preprocessing does not fit its observation.
  ObservationFeatures(const Preprocess& pre, const std::vector<sim::ArraySpec>& spec) : pre_(pre) {
    for (const PreprocessPart& part : pre.parts()) {
      const sim::ArraySpec* channel = find_channel(spec, part.channel);
      if (!channel) {
        throw std::invalid_argument("the model's preprocess reads channel '" + part.channel +
                                    "', the environment's observation has " + channel_names(spec));
      }
      const bool is_image = channel->dtype == "uint8";
      if (part.image || pre.is_image()) {
        if (!is_image) {
          throw std::invalid_argument("the model's preprocess reads channel '" + channel->name +
                                      "' as an image, the environment's '" + channel->name + "' is " +
                                      shape_text(channel->shape) + " " + channel->dtype + " values");
        }
        const std::vector<int64_t> expected = {part.source_height, part.source_width, part.source_channels};
        if (expected != channel->shape) {
          throw std::invalid_argument(
              "the model's preprocess expects the '" + channel->name + "' channel as " +
              shape_text(expected) + " (height x width x channels), the environment gives " +
              shape_text(channel->shape) + " (--height " + std::to_string(channel->shape[0]) + " --width " +
              std::to_string(channel->shape[1]) + ")");
        }
      } else if (part.size != channel->size()) {
        throw std::invalid_argument("the model's preprocess expects " + std::to_string(part.size) +
                                    " values from channel '" + channel->name + "', the environment's '" +
                                    channel->name + "' has " + std::to_string(channel->size()));
      }
      channels_.push_back(channel->name);
      camera_ = camera_ || channel->name == "image";
    }
    if (pre.is_fused()) {
      numbers_.resize(pre.parts().size());
      floats_.resize(pre.output_size());
    } else if (channels_[0] != "image") {
      floats_.resize(pre.output_size());
    } else {
      bytes_.resize(pre.output_size());
    }
  }

  // Whether any part reads the camera (if none does, the environment need not render).
  bool needs_camera() const { return camera_; }

  Recognition recognize(const Recognizer& recognizer, const ObservationBuffers& obs) {
    const auto& image = obs.image;
    if (pre_.is_fused()) {
      std::vector<Preprocess::PartInput> inputs(channels_.size());
      for (size_t i = 0; i < channels_.size(); ++i) {
        const PreprocessPart& part = pre_.parts()[i];
        if (part.image) {
          inputs[i].image = image.data();
          inputs[i].height = part.source_height;
          inputs[i].width = part.source_width;
          inputs[i].channels = part.source_channels;
        } else if (channels_[i] == "image") {
          numbers_[i].assign(image.begin(), image.end());
        } else {
          const std::vector<float>& v = obs.values(channels_[i]);
          numbers_[i].assign(v.begin(), v.end());
        }
        if (!part.image) {
          inputs[i].values = numbers_[i].data();
          inputs[i].size = static_cast<int64_t>(numbers_[i].size());
        }
      }
      pre_.apply(inputs, floats_.data());
      return recognizer.recognize(floats_.data(), static_cast<int64_t>(floats_.size()));
    }
    if (pre_.is_image()) {
      pre_.apply(image.data(), pre_.source_height(), pre_.source_width(), pre_.source_channels(),
                 bytes_.data());
      return recognizer.recognize(bytes_.data(), static_cast<int64_t>(bytes_.size()));
    }
    // a plain vector: the camera's bytes, or a numeric channel's values, unchanged
    if (channels_[0] == "image") {
      return recognizer.recognize(image.data(), static_cast<int64_t>(image.size()));
    }
    const std::vector<float>& v = obs.values(channels_[0]);
    return recognizer.recognize(v.data(), static_cast<int64_t>(v.size()));
  }

 private:
  const Preprocess& pre_;
  std::vector<std::string> channels_;  // the observation channel of each part
  bool camera_ = false;
  std::vector<std::vector<double>> numbers_;
  std::vector<uint8_t> bytes_;
  std::vector<float> floats_;
};

// The camera a model was learned on: its image part's source size.
void default_camera(const Preprocess& pre, int& width, int& height) {
  for (const PreprocessPart& part : pre.parts()) {
    if ((part.image || pre.is_image()) && (part.channel.empty() || part.channel == "image")) {
      if (width == 0) width = part.source_width;
      if (height == 0) height = part.source_height;
    }
  }
  if (width == 0) width = 160;
  if (height == 0) height = 120;
}

// The q-quantile (0 to 1) by linear interpolation between order statistics (numpy's default).
double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// The 95% Wilson score interval of k successes in n trials.
std::pair<double, double> wilson_interval(int64_t k, int64_t n) {
  const double z = 1.959963984540054, z2 = z * z, nn = static_cast<double>(n);
  const double p = static_cast<double>(k) / nn;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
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
    features = std::make_unique<ObservationFeatures>(pre, spec);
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
  std::vector<double> all_latencies;
  int64_t successes = 0, collisions = 0, total_steps = 0, total_gate_fires = 0;
  double route_distance_sum = 0, time_sum = 0;
  const Clock::time_point start = Clock::now();
  try {
    for (int64_t k = 0; k < options.episodes; ++k) {
      const uint64_t seed = options.first_seed + static_cast<uint64_t>(k);
      env->reset(seed, obs.pointers());
      std::vector<double> latencies;
      int64_t gate_fires = 0, no_agreement = 0;
      double route_distance = 0;
      sim::StepResult step;
      do {
        // latency: from the observation to the command (preprocessing and recognition)
        const Clock::time_point t0 = Clock::now();
        const Recognition r = features->recognize(recognizer, obs);
        latencies.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
        gate_fires += r.reason == "novel";
        no_agreement += r.reason == "no agreement";
        step = env->step(r.output.data(), obs.pointers());
        route_distance += step.info.route_distance;
      } while (!step.terminated && !step.truncated);

      const sim::StepInfo& info = step.info;
      const double mean_route_distance = route_distance / static_cast<double>(latencies.size());
      successes += info.is_success;
      collisions += info.collision;
      total_steps += static_cast<int64_t>(latencies.size());
      total_gate_fires += gate_fires;
      route_distance_sum += mean_route_distance;
      time_sum += info.time;
      all_latencies.insert(all_latencies.end(), latencies.begin(), latencies.end());
      nlohmann::ordered_json line = {{"episode", k},
                                     {"seed", seed},
                                     {"success", info.is_success},
                                     {"collision", info.collision},
                                     {"steps", static_cast<int64_t>(latencies.size())},
                                     {"time", info.time},
                                     {"mean_route_distance", mean_route_distance},
                                     {"progress", info.progress},
                                     {"gate_fires", gate_fires},
                                     {"no_agreement", no_agreement},
                                     {"latency_us_p50", quantile(latencies, 0.5)},
                                     {"latency_us_p99", quantile(latencies, 0.99)}};
      if (options.task == "pallet") line["stage"] = info.stage;
      out << line.dump() << "\n" << std::flush;
    }
  } catch (const std::exception& e) {
    err << "mlr-recognize --sim: " << e.what() << "\n";
    return 1;
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - start).count();

  const double n = static_cast<double>(options.episodes);
  const auto [low, high] = wilson_interval(successes, options.episodes);
  // the outcome first, then what gave it
  const double threshold = recognizer.options().novelty_threshold;
  const nlohmann::ordered_json summary = {
      {"episodes", options.episodes},
      {"successes", successes},
      {"success_rate", static_cast<double>(successes) / n},
      {"success_ci95", {low, high}},
      {"collisions", collisions},
      {"mean_route_distance", route_distance_sum / n},
      {"mean_time", time_sum / n},
      {"steps", total_steps},
      {"gate_fire_rate", static_cast<double>(total_gate_fires) / static_cast<double>(total_steps)},
      {"wall_s", wall_s},
      {"steps_per_s", static_cast<double>(total_steps) / wall_s},
      {"latency_us_p50", quantile(all_latencies, 0.5)},
      {"latency_us_p99", quantile(all_latencies, 0.99)},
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
