// Scene variations (see variation.h): each drawn from the episode's seed on a stream of
// its own, so that a variation never changes the start pose or the pallets it leaves be.
#include "mlr/sim/variation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "mlr/sim/random.h"

namespace mlr::sim {
namespace {

constexpr double kEndMargin = 5.0, kCornerMargin = 1.5;

// An arc length on the route away from its ends and corners.
double obstacle_arc(const Route& route, Random& r) {
  const auto& w = route.waypoints();
  std::vector<double> corners;
  double s = 0;
  for (size_t i = 1; i + 1 < w.size(); ++i) {
    s += std::hypot(w[i].x - w[i - 1].x, w[i].y - w[i - 1].y);
    corners.push_back(s);
  }
  const double lo = kEndMargin, hi = route.length() - kEndMargin;
  for (int attempt = 0; attempt < 1000; ++attempt) {
    const double t = r.uniform(lo, hi);
    bool clear = true;
    for (double c : corners) clear = clear && std::abs(t - c) >= kCornerMargin;
    if (clear) return t;
  }
  return 0.5 * (lo + hi);
}

// A vertical cylinder of radius r from z0 to z1 as four square boxes turned by 22.5
// degrees each (their union: a 16-sided prism).
void add_cylinder(std::vector<Box>& out, double x, double y, double r, double z0, double z1, Color c) {
  for (int k = 0; k < 4; ++k) {
    Box b = Box::between(x - r, y - r, z0, x + r, y + r, z1, c);
    b.yaw = k * kPi / 8;
    out.push_back(b);
  }
}

}  // namespace

const std::vector<std::string>& Variation::kinds() {
  static const std::vector<std::string> all = {"none",         "dim", "bright", "warm", "pallets_moved",
                                               "rack_shifted", "box", "person"};
  return all;
}

Variation Variation::draw(const std::string& kind, uint64_t seed, const std::string& task, const Route& route) {
  const auto& all = kinds();
  if (std::find(all.begin(), all.end(), kind) == all.end()) {
    std::string names;
    for (const auto& k : all) names += (names.empty() ? "" : ", ") + k;
    throw std::invalid_argument("ForkliftEnv: unknown variation '" + kind + "': expected one of " + names);
  }
  if ((kind == "box" || kind == "person") && task == "pallet") {
    throw std::invalid_argument("ForkliftEnv: the variation '" + kind +
                                "' stands on the route; the '" + task + "' task has none");
  }
  Variation v;
  v.kind = kind;
  Random r(~(seed * 2 + 1));  // a stream of its own (start and pallets use seed * 2 + 1, + 2)
  if (kind == "dim") {
    const float g = static_cast<float>(r.uniform(0.45, 0.7));
    v.light = {g, g, g};
  } else if (kind == "bright") {
    const float g = static_cast<float>(r.uniform(1.3, 1.6));
    v.light = {g, g, g};
  } else if (kind == "warm") {
    v.light = {1.0f, static_cast<float>(r.uniform(0.8, 0.9)), static_cast<float>(r.uniform(0.55, 0.7))};
  } else if (kind == "pallets_moved") {
    v.pallets_moved = true;
  } else if (kind == "rack_shifted") {
    const double d = r.uniform(0.3, 0.6);
    v.left_rack_shift = r.uniform() < 0.5 ? -d : d;
  } else if (kind == "box" || kind == "person") {
    const Point2 p = route.at(obstacle_arc(route, r));
    v.obstacle_center = p;
    if (kind == "box") {
      const Color carton{0.72, 0.55, 0.35}, tape{0.85, 0.8, 0.7};
      const double yaw = r.uniform(-0.4, 0.4);
      Box lower = Box::between(p.x - 0.4, p.y - 0.4, 0.0, p.x + 0.4, p.y + 0.4, 0.55, carton);
      Box upper = Box::between(p.x - 0.35, p.y - 0.35, 0.55, p.x + 0.35, p.y + 0.35, 1.0, tape);
      lower.yaw = upper.yaw = yaw;
      v.obstacle = {lower, upper};
      v.obstacle_radius = 0.4 * std::sqrt(2.0);
    } else {
      const Color clothes{0.2, 0.25, 0.5}, skin{0.85, 0.65, 0.5};
      add_cylinder(v.obstacle, p.x, p.y, 0.25, 0.0, 1.5, clothes);
      add_cylinder(v.obstacle, p.x, p.y, 0.12, 1.5, 1.75, skin);
      v.obstacle_radius = 0.25 / std::cos(kPi / 16);
    }
  }
  return v;
}

double Variation::obstacle_gap(const Pose2& pose, double reach) const noexcept {
  if (!has_obstacle()) return std::numeric_limits<double>::infinity();
  const double tx = pose.x + reach * std::cos(pose.yaw), ty = pose.y + reach * std::sin(pose.yaw);
  return std::max(0.0, std::hypot(tx - obstacle_center.x, ty - obstacle_center.y) - obstacle_radius);
}

std::vector<Pallet> Variation::route_pallets_moved(uint64_t seed, int count) {
  Random r(~(seed * 2 + 2));
  std::vector<Pallet> out;
  for (int attempt = 0; static_cast<int>(out.size()) < count && attempt < 1000; ++attempt) {
    Pallet p;
    p.pose.x = r.uniform() < 0.5 ? 1.1 : 12.0;
    p.pose.y = r.uniform(5.0, 15.0);
    p.pose.yaw = 0.5 * kPi;
    bool apart = true;
    for (const Pallet& q : out) apart = apart && std::hypot(p.pose.x - q.pose.x, p.pose.y - q.pose.y) >= 2.5;
    if (apart) out.push_back(p);
  }
  return out;
}

std::vector<Pallet> Variation::task_pallets_moved(std::vector<Pallet> pallets) {
  for (size_t k = 1; k < pallets.size(); ++k) pallets[k].pose = {14.75, 14.3 + 1.4 * (k - 1), 0.5 * kPi};
  return pallets;
}

void Variation::light_image(uint8_t* rgb, int64_t pixels) const noexcept {
  if (light.r == 1.0f && light.g == 1.0f && light.b == 1.0f) return;
  const float gain[3] = {light.r, light.g, light.b};
  for (int64_t i = 0; i < pixels; ++i) {
    for (int c = 0; c < 3; ++c) {
      const float v = rgb[3 * i + c] * gain[c] + 0.5f;
      rgb[3 * i + c] = static_cast<uint8_t>(std::min(255.0f, v));
    }
  }
}

}  // namespace mlr::sim
