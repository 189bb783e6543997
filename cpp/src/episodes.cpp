// Episode statistics: the one definition both closed loops report.
#include "mlr/episodes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace mlr {
namespace {

// Student's t, 97.5% quantile, for 1..30 degrees of freedom (scipy.stats.t.ppf)
constexpr std::array<double, 30> kT975 = {
    12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.306,  2.2622, 2.2281,
    2.201,   2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.093,  2.086,
    2.0796,  2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423};
constexpr double kZ975 = 1.959963984540054;

}  // namespace

double t_quantile_975(int64_t df) {
  if (df < 1) throw std::invalid_argument("t_quantile_975: expected df >= 1, got " + std::to_string(df));
  if (df <= static_cast<int64_t>(kT975.size())) return kT975[df - 1];
  const double z = kZ975, v = static_cast<double>(df);
  return z + (z * z * z + z) / (4 * v) + (5 * std::pow(z, 5) + 16 * z * z * z + 3 * z) / (96 * v * v) +
         (3 * std::pow(z, 7) + 19 * std::pow(z, 5) + 17 * z * z * z - 15 * z) / (384 * v * v * v);
}

std::pair<double, double> wilson_interval(int64_t k, int64_t n) {
  if (n < 1) throw std::invalid_argument("wilson_interval: expected n >= 1, got " + std::to_string(n));
  const double z = kZ975, z2 = z * z, nn = static_cast<double>(n);
  const double p = static_cast<double>(k) / nn;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

EpisodeSummary summarize(const std::vector<Episode>& episodes) {
  if (episodes.empty()) throw std::invalid_argument("summarize: expected at least one episode, got none");
  EpisodeSummary s;
  const int64_t n = static_cast<int64_t>(episodes.size());
  s.episodes = n;
  int64_t successes = 0, collisions = 0, gated = 0, with_distance = 0;
  bool success_reported = false, collision_reported = false;
  double returns = 0, time = 0, distance = 0;
  std::vector<double> latencies;
  for (const Episode& e : episodes) {
    success_reported = success_reported || e.success >= 0;
    collision_reported = collision_reported || e.collision >= 0;
    successes += e.success == 1;
    collisions += e.collision == 1;
    s.steps += e.steps;
    gated += e.gated;
    returns += e.episode_return;
    time += e.time_s;
    if (!std::isnan(e.mean_route_distance_m)) {
      distance += e.mean_route_distance_m;
      ++with_distance;
    }
    latencies.insert(latencies.end(), e.latency_ms.begin(), e.latency_ms.end());
  }
  if (success_reported) {
    s.successes = successes;
    s.success_rate = static_cast<double>(successes) / static_cast<double>(n);
    s.success_ci95 = wilson_interval(successes, n);
  }
  if (collision_reported) s.collisions = collisions;
  s.return_mean = returns / static_cast<double>(n);
  if (n > 1) {
    double squares = 0;
    for (const Episode& e : episodes) squares += (e.episode_return - s.return_mean) * (e.episode_return - s.return_mean);
    s.return_sd = std::sqrt(squares / static_cast<double>(n - 1));
    const double half = t_quantile_975(n - 1) * s.return_sd / std::sqrt(static_cast<double>(n));
    s.return_ci95 = {s.return_mean - half, s.return_mean + half};
  }
  if (with_distance > 0) s.mean_route_distance_m = distance / static_cast<double>(with_distance);
  s.mean_time_s = time / static_cast<double>(n);
  s.gate_fire_rate = s.steps > 0 ? static_cast<double>(gated) / static_cast<double>(s.steps) : 0.0;
  s.latency_ms_p50 = quantile(latencies, 0.5);
  s.latency_ms_p99 = quantile(latencies, 0.99);
  return s;
}

}  // namespace mlr
