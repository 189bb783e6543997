// The forklift's geometry, motion and sensor placement (see forklift.h).
#include "mlr/sim/forklift.h"

#include <algorithm>
#include <cmath>

namespace mlr::sim {

Command ForkliftLimits::clip(const Command& c) const {
  Command out;
  out.velocity = std::clamp(c.velocity, min_velocity, max_velocity);
  out.angular_velocity = std::clamp(c.angular_velocity, -max_angular_velocity, max_angular_velocity);
  out.fork = std::clamp(c.fork, 0.0, max_fork);
  return out;
}

std::vector<Box> Forklift::parts() const {
  const double front = 0.5 * kLength;
  const Color body{0.95, 0.7, 0.05}, mast{0.2, 0.2, 0.2}, tine{0.3, 0.3, 0.32};
  std::vector<Box> out;
  // the body stands 0.05 m off the floor (its wheels are inside it)
  out.push_back(Box::between(-front, -0.5 * kWidth, 0.05, front - 0.1, 0.5 * kWidth, kHeight, body));
  out.push_back(Box::between(front - 0.1, -0.5 * kWidth + 0.05, 0.05, front, 0.5 * kWidth - 0.05, 2.0, mast));
  for (double y : {-kTineOffset, kTineOffset}) {
    out.push_back(Box::between(front, y - 0.5 * kTineWidth, fork, front + kTineLength, y + 0.5 * kTineWidth,
                       fork + kTineThickness, tine));
  }
  return out;
}

std::vector<Box> Forklift::world_parts() const {
  std::vector<Box> out = parts();
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  for (Box& b : out) {
    const double x = b.cx, y = b.cy;
    b.cx = pose.x + c * x - s * y;
    b.cy = pose.y + s * x + c * y;
    b.yaw = pose.yaw;
  }
  return out;
}

void Forklift::advance(const Command& u, double dt, const ForkliftLimits& limits) {
  const double w = u.angular_velocity, v = u.velocity;
  if (std::abs(w) < 1e-9) {
    pose.x += v * dt * std::cos(pose.yaw);
    pose.y += v * dt * std::sin(pose.yaw);
  } else {
    const double yaw1 = pose.yaw + w * dt;
    pose.x += v / w * (std::sin(yaw1) - std::sin(pose.yaw));
    pose.y -= v / w * (std::cos(yaw1) - std::cos(pose.yaw));
    pose.yaw = yaw1;
  }
  pose.yaw = wrap_angle(pose.yaw);
  const double step = limits.fork_speed * dt;
  fork += std::clamp(u.fork - fork, -step, step);
}

const std::array<double, Forklift::kIrCount>& Forklift::ir_angles() {
  static const std::array<double, kIrCount> angles = {0.0, kPi / 6,  kPi / 3,  kPi / 2,
                                                      kPi, -kPi / 2, -kPi / 3, -kPi / 6};
  return angles;
}

std::pair<Vec3, Vec3> Forklift::ir_ray(int i) const {
  // each sensor sits where its ray leaves the body's outline (a 1.2 x 0.8 rectangle)
  const double a = ir_angles()[i];
  const double dx = std::cos(a), dy = std::sin(a);
  const double hx = 0.5 * kLength, hy = 0.5 * kWidth;
  const double tx = std::abs(dx) > 1e-12 ? hx / std::abs(dx) : 1e30;
  const double ty = std::abs(dy) > 1e-12 ? hy / std::abs(dy) : 1e30;
  const double t = std::min(tx, ty);
  const double lx = dx * t, ly = dy * t;
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  Vec3 origin{pose.x + c * lx - s * ly, pose.y + s * lx + c * ly, kIrHeight};
  Vec3 direction{c * dx - s * dy, s * dx + c * dy, 0.0};
  return {origin, direction};
}

Camera Forklift::camera(double vertical_fov) const {
  Camera cam;
  const double ahead = 0.5 * kLength + 0.02;  // on the mast, above the tines
  cam.position = {pose.x + ahead * std::cos(pose.yaw), pose.y + ahead * std::sin(pose.yaw), kCameraHeight};
  cam.yaw = pose.yaw;
  cam.pitch = kCameraPitch;
  cam.vertical_fov = vertical_fov;
  return cam;
}

}  // namespace mlr::sim
