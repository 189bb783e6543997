// ForkliftEnv (see forklift_env.h): kinematic motion checked for collisions at the
// physics rate, sensors read through ray casts, the camera rendered offscreen, and the
// two tasks' bookkeeping.
#include "mlr/sim/forklift_env.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "mlr/sim/physics.h"
#include "mlr/sim/renderer.h"

namespace mlr::sim {
namespace {

std::string number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

// A pose expressed in another's frame, and back.
Pose2 relative(const Pose2& frame, const Pose2& p) {
  const double c = std::cos(frame.yaw), s = std::sin(frame.yaw);
  const double dx = p.x - frame.x, dy = p.y - frame.y;
  return {c * dx + s * dy, -s * dx + c * dy, wrap_angle(p.yaw - frame.yaw)};
}
Pose2 compose(const Pose2& frame, const Pose2& p) {
  const double c = std::cos(frame.yaw), s = std::sin(frame.yaw);
  return {frame.x + c * p.x - s * p.y, frame.y + s * p.x + c * p.y, wrap_angle(frame.yaw + p.yaw)};
}

// A lap of the tour's loop, m (its legs at their middle lines).
constexpr double kTourLap = 2 * (15.3 + 7.0);

// How far ahead of the forklift's centre the tines' tips are.
constexpr double kTipReach = 0.5 * Forklift::kLength + Forklift::kTineLength;

// The distance from a point to the segment a-b.
double segment_distance(double x, double y, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
  const double t = len2 > 0 ? std::clamp(((x - ax) * dx + (y - ay) * dy) / len2, 0.0, 1.0) : 0.0;
  return std::hypot(ax + t * dx - x, ay + t * dy - y);
}

}  // namespace

int64_t ArraySpec::size() const noexcept {
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  return n;
}

ForkliftOptions ForkliftOptions::paper() {
  ForkliftOptions o;
  o.width = 900;
  o.height = 700;
  return o;
}

double ForkliftOptions::camera_vertical_fov() const noexcept {
  if (vertical_fov != 0) return vertical_fov;
  return task == "pallet" ? 1.6 : 1.0;
}

void ForkliftOptions::validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("ForkliftEnv: " + what); };
  if (task != "route" && task != "pallet" && task != "tour") {
    fail("unknown task '" + task + "': expected 'route', 'pallet' or 'tour'");
  }
  if (width < 16 || width > 4096 || height < 16 || height > 4096) {
    fail("expected a camera of 16 to 4096 pixels a side, got " + std::to_string(width) + " x " +
         std::to_string(height));
  }
  if (!(vertical_fov == 0 || (vertical_fov > 0.1 && vertical_fov < 3.0)))
    fail("expected vertical_fov in (0.1, 3.0) rad (or 0 for the task's), got " + number(vertical_fov));
  if (!(control_hz >= 1 && control_hz <= 1000))
    fail("expected control_hz in [1, 1000], got " + number(control_hz));
  const double ratio = physics_hz / control_hz;
  if (!(physics_hz >= control_hz && physics_hz <= 10000) || std::abs(ratio - std::round(ratio)) > 1e-9) {
    fail("expected physics_hz a whole multiple of control_hz (" + number(control_hz) +
         "), at most 10000, got " + number(physics_hz));
  }
  if (!(time_limit > 0 && time_limit <= 86400))
    fail("expected time_limit in (0, 86400] s, got " + number(time_limit));
  if (pallets < 0 || pallets > 6) fail("expected 0 to 6 pallets, got " + std::to_string(pallets));
  if (task == "pallet" && (pallets < 1 || pallets > 5)) {
    fail("the pallet task needs 1 to 5 pallets, got " + std::to_string(pallets));
  }
  if (gl_backend != "auto" && gl_backend != "osmesa" && gl_backend != "egl") {
    fail("unknown gl_backend '" + gl_backend + "': expected 'auto', 'osmesa' or 'egl'");
  }
  Variation::draw(variation, 0, task, Route(Warehouse().route()));  // throws for a bad kind
}

std::vector<ArraySpec> ForkliftEnv::observation_spec(const ForkliftOptions& o) {
  std::vector<ArraySpec> out;
  ArraySpec image{"camera", "uint8", {o.height, o.width, 3}, {0.0}, {255.0}, "", {}};
  image.low.assign(image.size(), 0.0);
  image.high.assign(image.size(), 255.0);
  out.push_back(std::move(image));
  out.push_back({"ir",
                 "float32",
                 {Forklift::kIrCount},
                 std::vector<double>(Forklift::kIrCount, Forklift::kIrMin),
                 std::vector<double>(Forklift::kIrCount, Forklift::kIrRange),
                 "m",
                 {"front", "l", "ll", "lll", "rear", "rrr", "rr", "r"}});
  out.push_back({"pose",
                 "float32",
                 {3},
                 {0.0, 0.0, -kPi},
                 {Warehouse::kSize, Warehouse::kSize, kPi},
                 "m, m, rad",
                 {"x", "y", "yaw"}});
  out.push_back({"fork", "float32", {1}, {0.0}, {ForkliftLimits{}.max_fork}, "m", {"height"}});
  return out;
}

ArraySpec ForkliftEnv::action_spec() {
  const ForkliftLimits l;
  return {"action",
          "float32",
          {3},
          {l.min_velocity, -l.max_angular_velocity, 0.0},
          {l.max_velocity, l.max_angular_velocity, l.max_fork},
          "m/s, rad/s, m",
          {"velocity", "angular_velocity", "fork_position"}};
}

ForkliftEnv::ForkliftEnv(ForkliftOptions options) : options_(std::move(options)) {
  options_.validate();
  route_ = Route(warehouse_.route());
  if (options_.camera) {
    renderer_ = std::make_unique<Renderer>(options_.width, options_.height, options_.gl_backend);
    renderer_->set_static(warehouse_.static_boxes());
  }
}

ForkliftEnv::~ForkliftEnv() = default;
ForkliftEnv::ForkliftEnv(ForkliftEnv&&) noexcept = default;
ForkliftEnv& ForkliftEnv::operator=(ForkliftEnv&&) noexcept = default;

StepInfo ForkliftEnv::reset(uint64_t seed, const Observation& out, const std::string& variation) {
  const bool pallet_task = options_.task == "pallet";
  const Pose2 start = pallet_task ? warehouse_.pallet_task_start_pose(seed) : warehouse_.start_pose(seed);
  // the tour's path is the seed's: long enough for the time limit at 1 m/s, and a lap more
  Route route = options_.task == "tour"
                    ? Route(warehouse_.tour(seed, static_cast<int>(std::ceil(options_.time_limit / kTourLap)) + 1, start))
                    : route_;
  Variation drawn = Variation::draw(variation.empty() ? options_.variation : variation, seed, options_.task, route);
  variation_ = std::move(drawn);
  route_ = std::move(route);
  if (warehouse_.left_rack_shift() != variation_.left_rack_shift) {
    warehouse_ = Warehouse(variation_.left_rack_shift);
    if (renderer_) renderer_->set_static(warehouse_.static_boxes());
  }
  forklift_ = Forklift{};
  forklift_.pose = start;
  if (pallet_task) {
    pallets_ = warehouse_.place_task_pallets(seed, options_.pallets);
    if (variation_.pallets_moved) pallets_ = Variation::task_pallets_moved(std::move(pallets_));
  } else {
    pallets_ = variation_.pallets_moved ? Variation::route_pallets_moved(seed, options_.pallets)
                                        : warehouse_.place_pallets(seed, options_.pallets);
  }
  target_ = pallet_task ? 0 : -1;
  carrying_ = false;
  // the world anew: Bullet's in-place reset is not bit-deterministic
  obstacles_.clear();
  for (const Box& b : warehouse_.static_boxes()) {
    if (b.collides) obstacles_.push_back(b);
  }
  pallet_base_ = static_cast<int>(obstacles_.size());
  for (const Pallet& p : pallets_) {
    for (const Box& b : p.boxes()) obstacles_.push_back(b);
  }
  for (const Box& b : variation_.obstacle) obstacles_.push_back(b);
  physics_ = std::make_unique<Physics>(obstacles_);
  start_ = {forklift_.pose.x, forklift_.pose.y};
  if (pallet_task) {
    const Pose2& p = pallets_[0].pose;
    approach0_ = std::max(0.1, std::hypot(p.x - start_.x, p.y - start_.y) - 1.23);
  }
  route_s_ = route_.locate(forklift_.pose.x, forklift_.pose.y, 0.0, 0.0, 3.0);
  info_ = StepInfo{};
  info_.route_distance = pallet_task ? 0.0 : route_.distance(forklift_.pose.x, forklift_.pose.y);
  info_.obstacle_gap = variation_.obstacle_gap(forklift_.pose, kTipReach);
  started_ = true;
  ended_ = false;
  observe(out);
  return info_;
}

StepResult ForkliftEnv::step(const float* action, const Observation& out) {
  if (!started_) throw std::logic_error("ForkliftEnv: step() before reset()");
  if (ended_) throw std::logic_error("ForkliftEnv: step() after the episode ended; call reset()");
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(action[k])) {
      throw std::invalid_argument("ForkliftEnv: expected finite action values, got " + number(action[k]) +
                                  " at position " + std::to_string(k) +
                                  " (velocity, angular_velocity, fork_position)");
    }
  }
  const Command command = limits_.clip({action[0], action[1], action[2]});
  const int substeps = static_cast<int>(std::lround(options_.physics_hz / options_.control_hz));
  const double dt = 1.0 / options_.physics_hz;
  StepResult r;
  const double progress_before = info_.progress;
  for (int k = 0; k < substeps; ++k) {
    const Forklift before = forklift_;
    // only the pallet task moves pallets: the route task has nothing else to restore
    std::vector<Pallet> pallets_before;
    if (target_ >= 0) pallets_before = pallets_;
    const bool carrying_before = carrying_;
    forklift_.advance(command, dt, limits_);
    if (target_ >= 0) update_pallet_task(r);
    // the body and, when carried, the pallet must not overlap anything
    std::vector<Box> parts = forklift_.parts();
    if (carrying_) {
      const Pallet& p = pallets_[target_];
      const Pose2 rel = relative(forklift_.pose, p.pose);
      for (Box b : p.boxes()) {
        const Pose2 local = relative(forklift_.pose, {b.cx, b.cy, b.yaw});
        b.cx = local.x;
        b.cy = local.y;
        b.yaw = rel.yaw;
        parts.push_back(b);
      }
    }
    int which = -1;
    if (physics_->collides(parts, forklift_.pose, 1e-3, &which)) {
      forklift_ = before;
      if (target_ >= 0) pallets_ = pallets_before;
      carrying_ = carrying_before;
      r.info.collision = true;
      r.info.collided_with = which;
      break;
    }
  }
  info_.collision = r.info.collision;
  info_.collided_with = r.info.collided_with;
  info_.obstacle_gap = variation_.obstacle_gap(forklift_.pose, kTipReach);
  info_.steps += 1;
  info_.time = static_cast<double>(info_.steps) / options_.control_hz;
  const double x = forklift_.pose.x, y = forklift_.pose.y;
  if (target_ < 0) {
    const double before = route_s_;
    route_s_ = route_.locate(x, y, route_s_);
    const Point2 closest = route_.at(route_s_);
    info_.route_distance = std::hypot(closest.x - x, closest.y - y);
    info_.progress = route_s_ / route_.length();
    if (options_.task == "tour") {
      // a tour succeeds by driving it until the time limit (or its end) without a collision
      info_.is_success = !info_.collision && (info_.time >= options_.time_limit - 1e-9 || info_.progress >= 0.999);
    } else {
      info_.is_success = warehouse_.goal_zone().contains(x, y) && info_.progress >= 0.9;
    }
    r.reward = route_s_ - before;
  } else {
    r.reward = 10.0 * (info_.progress - progress_before);
  }
  r.reward -= 0.01;
  if (info_.is_success) r.reward += 10.0;
  if (info_.collision) r.reward -= 10.0;
  const bool at_limit = info_.time >= options_.time_limit - 1e-9;
  const bool tour_done = options_.task == "tour" && info_.progress >= 0.999;
  r.terminated = info_.collision || (options_.task == "tour" ? tour_done : info_.is_success);
  r.truncated = !r.terminated && at_limit;
  ended_ = r.terminated || r.truncated;
  r.info = info_;
  observe(out);
  return r;
}

void ForkliftEnv::place(const Pose2& pose, double fork, const Observation& out) {
  if (!started_) throw std::logic_error("ForkliftEnv: place() before reset()");
  Forklift moved = forklift_;
  moved.pose = pose;
  moved.fork = std::clamp(fork, 0.0, limits_.max_fork);
  int which = -1;
  if (physics_->collides(moved.parts(), moved.pose, 1e-3, &which)) {
    throw std::invalid_argument("ForkliftEnv.place: the forklift at (" + number(pose.x) + ", " +
                                number(pose.y) + ", " + number(pose.yaw) + ") would overlap obstacle " +
                                std::to_string(which));
  }
  forklift_ = moved;
  if (target_ < 0) route_s_ = route_.locate(pose.x, pose.y, 0.0, 0.0, route_.length());
  observe(out);
}

// The pallet task, after each motion substep: the forks enter the pockets, pick the
// pallet up when they rise to its deck, carry it, and set it down; stages and progress.
void ForkliftEnv::update_pallet_task(StepResult&) {
  Pallet& p = pallets_[target_];
  const double tine_top = forklift_.fork + Forklift::kTineThickness;
  if (!carrying_) {
    // the tines in the pockets: heading along the pallet (either end), both tines'
    // centres within their pockets, and reaching at least 0.8 m into the pallet
    const Pose2 in_pallet = relative(p.pose, forklift_.pose);
    const double along = std::abs(wrap_angle(forklift_.pose.yaw - p.pose.yaw)) < 0.5 * kPi ? 1.0 : -1.0;
    const double heading_error =
        std::abs(wrap_angle(forklift_.pose.yaw - (along > 0 ? p.pose.yaw : p.pose.yaw + kPi)));
    // the tines' tips (pallet frame, along the insertion direction)
    const double tip = along * in_pallet.x + 0.5 * Forklift::kLength + Forklift::kTineLength;
    const double depth = tip + 0.5 * Pallet::kLength;  // how far the tips are past the near end
    const double lateral = along * in_pallet.y;
    const bool aligned =
        heading_error < 0.1 && std::abs(lateral) < 0.5 * (Pallet::kPocketWidth - Forklift::kTineWidth);
    const bool inserted = aligned && depth >= 0.8;
    if (inserted && p.lift == 0.0 && tine_top >= Pallet::kPocketTop - 1e-9) {
      carrying_ = true;
      grip_ = relative(forklift_.pose, p.pose);
      pick_ = {p.pose.x, p.pose.y};
      const Zone& drop = warehouse_.drop_zone();
      carry0_ = std::max(0.1, std::hypot(drop.cx() - p.pose.x, drop.cy() - p.pose.y));
      info_.stage = std::max(info_.stage, 1);
    }
    if (info_.stage == 0) {
      const double d = std::hypot(p.pose.x - forklift_.pose.x, p.pose.y - forklift_.pose.y);
      info_.progress =
          std::max(info_.progress, 0.4 * std::clamp(1.0 - (d - 1.23) / std::max(approach0_, 1e-9), 0.0, 1.0));
      info_.route_distance =
          segment_distance(forklift_.pose.x, forklift_.pose.y, start_.x, start_.y, p.pose.x, p.pose.y);
      if (inserted) info_.progress = std::max(info_.progress, 0.45);
    }
  }
  if (carrying_) {
    p.pose = compose(forklift_.pose, grip_);
    p.lift = std::max(0.0, tine_top - Pallet::kPocketTop);
    if (p.lift >= 0.1) info_.stage = std::max(info_.stage, 2);
    const Zone& drop = warehouse_.drop_zone();
    const double d = std::hypot(drop.cx() - p.pose.x, drop.cy() - p.pose.y);
    info_.progress = std::max(info_.progress,
                              info_.stage >= 2 ? 0.6 + 0.3 * std::clamp(1.0 - d / carry0_, 0.0, 1.0) : 0.5);
    info_.route_distance = segment_distance(p.pose.x, p.pose.y, pick_.x, pick_.y, drop.cx(), drop.cy());
    if (info_.stage >= 2 && drop.contains(p.pose.x, p.pose.y)) info_.stage = std::max(info_.stage, 3);
    if (p.lift <= 0.0 && info_.stage >= 2) {
      // set down
      carrying_ = false;
      p.lift = 0.0;
      if (drop.contains(p.pose.x, p.pose.y)) {
        info_.stage = 4;
        info_.progress = 1.0;
        info_.is_success = true;
      }
    }
    const std::vector<Box> boxes = p.boxes();
    for (int k = 0; k < 4; ++k) {
      physics_->move(pallet_base_ + 4 * target_ + k, boxes[k]);
      physics_->set_enabled(pallet_base_ + 4 * target_ + k, !carrying_);
    }
  }
}

void ForkliftEnv::observe(const Observation& out) {
  for (int i = 0; i < Forklift::kIrCount; ++i) {
    const auto [origin, direction] = forklift_.ir_ray(i);
    const double d = physics_->ray(origin, direction, Forklift::kIrRange);
    out.ir[i] = static_cast<float>(std::clamp(d, Forklift::kIrMin, Forklift::kIrRange));
  }
  out.pose[0] = static_cast<float>(forklift_.pose.x);
  out.pose[1] = static_cast<float>(forklift_.pose.y);
  out.pose[2] = static_cast<float>(forklift_.pose.yaw);
  out.fork[0] = static_cast<float>(forklift_.fork);
  render(out.camera);
}

std::vector<Box> ForkliftEnv::dynamic_boxes() const {
  std::vector<Box> out;
  for (const Pallet& p : pallets_) {
    for (const Box& b : p.boxes()) out.push_back(b);
  }
  out.insert(out.end(), variation_.obstacle.begin(), variation_.obstacle.end());
  return out;
}

void ForkliftEnv::render(uint8_t* rgb) {
  if (!renderer_) {
    std::memset(rgb, 0, static_cast<size_t>(options_.width) * options_.height * 3);
    return;
  }
  renderer_->render(forklift_.camera(options_.camera_vertical_fov()), dynamic_boxes(), rgb);
  variation_.light_image(rgb, static_cast<int64_t>(options_.width) * options_.height);
}

void ForkliftEnv::render_map(int width, int height, uint8_t* rgb) {
  Renderer map(width, height, options_.gl_backend);
  map.set_static(warehouse_.static_boxes());
  std::vector<Box> boxes = dynamic_boxes();
  for (const Box& b : forklift_.world_parts()) boxes.push_back(b);
  // the route as a thin magenta band above the floor
  const auto& w = route_.waypoints();
  for (size_t i = 0; i + 1 < w.size(); ++i) {
    Box b;
    b.cx = 0.5 * (w[i].x + w[i + 1].x);
    b.cy = 0.5 * (w[i].y + w[i + 1].y);
    b.cz = 0.01;
    b.hx = 0.5 * std::hypot(w[i + 1].x - w[i].x, w[i + 1].y - w[i].y) + 0.06;
    b.hy = 0.06;
    b.hz = 0.005;
    b.yaw = std::atan2(w[i + 1].y - w[i].y, w[i + 1].x - w[i].x);
    b.color = {0.9, 0.1, 0.8};
    b.collides = false;
    boxes.push_back(b);
  }
  map.render_top_down(0, 0, Warehouse::kSize, Warehouse::kSize, boxes, rgb);
}

}  // namespace mlr::sim
