// The scripted experts (see expert.h).
#include "mlr/sim/expert.h"

#include <algorithm>
#include <cmath>

namespace mlr::sim {
namespace {

constexpr double kInsertHeight = 0.03;  // tine bottom while entering the pockets
constexpr double kCarryHeight = 0.3;
constexpr double kReach = 1.23;    // forklift centre to pallet centre with the forks fully in
constexpr double kStraight = 3.0;  // the straight approach along the pallet's axis, m

}  // namespace

Command pure_pursuit(const Route& path, double s, const Pose2& pose, double speed, double lookahead) {
  const double remaining = path.length() - s;
  const Point2 target = path.at(s + lookahead);
  const double alpha = wrap_angle(std::atan2(target.y - pose.y, target.x - pose.x) - pose.yaw);
  const double distance = std::max(1e-6, std::hypot(target.x - pose.x, target.y - pose.y));
  // slow down in sharp turns and at the end
  double v = speed * std::clamp(1.0 - std::abs(alpha) / 1.2, 0.25, 1.0);
  v = std::min(v, std::max(0.15, 1.2 * remaining));
  Command c;
  c.velocity = v;
  c.angular_velocity = 2.0 * v * std::sin(alpha) / distance;
  if (std::abs(alpha) > 1.2) {  // facing away: turn on the spot first
    c.velocity = 0.0;
    c.angular_velocity = alpha > 0 ? 0.8 : -0.8;
  }
  return c;
}

Command Expert::act(const ForkliftEnv& env) {
  if (env.info().steps == 0 || env.info().steps < last_steps_) {  // a new episode
    phase_ = 0;
    path_ = Route();
    path_s_ = 0;
  }
  last_steps_ = env.info().steps;
  return env.target_pallet() < 0 ? route(env) : pallet(env);
}

Command Expert::route(const ForkliftEnv& env) {
  const Pose2& pose = env.forklift().pose;
  Command c = pure_pursuit(env.route(), env.route_position(), pose, options_.speed, options_.lookahead);
  c.fork = 0.0;
  return c;
}

Command Expert::pallet(const ForkliftEnv& env) {
  const Forklift& f = env.forklift();
  const Pallet& p = env.pallets()[env.target_pallet()];
  Command c;
  if (phase_ == 0) {
    // enter from the end the forklift is behind: the insertion direction is the
    // pallet's heading or its opposite, whichever points away from the start
    if (path_.length() == 0) {
      double dir = p.pose.yaw;
      const double to_pallet = std::atan2(p.pose.y - f.pose.y, p.pose.x - f.pose.x);
      if (std::abs(wrap_angle(dir - to_pallet)) > 0.5 * kPi) dir += kPi;
      const double cx = std::cos(dir), cy = std::sin(dir);
      const Point2 pre{p.pose.x - (kReach + kStraight) * cx, p.pose.y - (kReach + kStraight) * cy};
      insert_ = {p.pose.x - kReach * cx, p.pose.y - kReach * cy, dir};
      path_ = Route({{f.pose.x, f.pose.y}, pre, {insert_.x, insert_.y}});
    }
    path_s_ = path_.locate(f.pose.x, f.pose.y, path_s_);
    if (path_.length() - path_s_ > kStraight - 0.3) {
      c = pure_pursuit(path_, path_s_, f.pose, options_.speed, options_.lookahead);
    } else {
      // the straight approach: steer onto the pallet's axis (lateral error e, heading
      // error h; a critically damped pair at this speed) and creep in
      const double cd = std::cos(insert_.yaw), sd = std::sin(insert_.yaw);
      const double dx = f.pose.x - insert_.x, dy = f.pose.y - insert_.y;
      const double along = dx * cd + dy * sd, e = -dx * sd + dy * cd;
      const double h = wrap_angle(f.pose.yaw - insert_.yaw);
      c.velocity = std::clamp(0.5 * -along + 0.08, 0.08, 0.35);
      c.angular_velocity = std::clamp(-(3.3 * e + 2.0 * h), -1.0, 1.0);
      if (along >= -0.01) phase_ = 1;
    }
    c.fork = kInsertHeight;
  }
  if (phase_ == 1) {
    c = Command{0.0, 0.0, kCarryHeight};
    if (env.carrying() && p.lift >= kCarryHeight - Pallet::kPocketTop + Forklift::kTineThickness - 1e-3) {
      phase_ = 2;
      const Zone& drop = env.warehouse().drop_zone();
      // drive so that the pallet's centre ends in the drop zone's
      const double ahead = kReach;
      path_ = Route({{f.pose.x, f.pose.y}, {drop.cx(), f.pose.y + 1.0}, {drop.cx(), drop.cy() - ahead}});
      path_s_ = 0;
    }
  }
  if (phase_ == 2) {
    path_s_ = path_.locate(f.pose.x, f.pose.y, path_s_);
    c = pure_pursuit(path_, path_s_, f.pose, 0.6 * options_.speed, options_.lookahead);
    c.fork = kCarryHeight;
    if (path_.length() - path_s_ < 0.05) phase_ = 3;
  }
  if (phase_ == 3) c = Command{0.0, 0.0, 0.0};
  return c;
}

}  // namespace mlr::sim
