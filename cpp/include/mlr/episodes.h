// The statistics of a closed loop's episodes, defined once: what mlr-recognize --sim
// and mlr evaluate report (success with its Wilson interval, return with its
// t-interval, collisions, route distance, gate, latency quantiles in milliseconds).
#pragma once

#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

namespace mlr {

/// One episode as a closed loop records it.
struct Episode {
  uint64_t seed = 0;
  int success = -1;    ///< 1 or 0; -1 when the environment never reported success
  int collision = -1;  ///< 1 or 0; -1 when the environment never reported collisions
  int64_t steps = 0;
  double time_s = 0;   ///< simulated seconds
  double episode_return = 0;
  /// The mean distance from the route (m); NaN when the environment reports none.
  double mean_route_distance_m = std::numeric_limits<double>::quiet_NaN();
  /// Steps whose action was the safe action because the memory gave no match: the
  /// novelty gate fired, or the consensus rule chose no sample.
  int64_t gated = 0;
  /// Observation to action, each step, in milliseconds.
  std::vector<double> latency_ms;
};

/// What a run of episodes came to. Counts are -1 and values NaN where the episodes
/// give nothing to count (no success or collision reported, fewer than 2 returns).
struct EpisodeSummary {
  int64_t episodes = 0;
  int64_t successes = -1;  ///< once any episode reported success, the others count as failures
  double success_rate = std::numeric_limits<double>::quiet_NaN();
  std::pair<double, double> success_ci95{std::numeric_limits<double>::quiet_NaN(),
                                         std::numeric_limits<double>::quiet_NaN()};
  double return_mean = std::numeric_limits<double>::quiet_NaN();
  double return_sd = std::numeric_limits<double>::quiet_NaN();
  std::pair<double, double> return_ci95{std::numeric_limits<double>::quiet_NaN(),
                                        std::numeric_limits<double>::quiet_NaN()};
  int64_t collisions = -1;
  double mean_route_distance_m = std::numeric_limits<double>::quiet_NaN();  ///< over episodes that report it
  double mean_time_s = std::numeric_limits<double>::quiet_NaN();
  int64_t steps = 0;
  double gate_fire_rate = 0;  ///< gated steps / steps
  double latency_ms_p50 = std::numeric_limits<double>::quiet_NaN();  ///< over every step of every episode
  double latency_ms_p99 = std::numeric_limits<double>::quiet_NaN();
};

/// The summary of a run. Throws std::invalid_argument for no episodes.
EpisodeSummary summarize(const std::vector<Episode>& episodes);

/// The 95% Wilson score interval of k successes in n trials (n >= 1).
std::pair<double, double> wilson_interval(int64_t k, int64_t n);
/// Student's t 97.5% quantile for df >= 1: a table to 30, then the Cornish-Fisher
/// expansion (within 2e-6). Throws std::invalid_argument for df < 1.
double t_quantile_975(int64_t df);
/// The q-quantile (0 to 1) by linear interpolation between order statistics (numpy's
/// default); NaN for no values.
double quantile(std::vector<double> values, double q);

}  // namespace mlr
