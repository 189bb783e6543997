// The forklift: its shape, its kinematic differential drive, the fork, and where its
// sensors sit. Units: metres, seconds, radians.
//
//   body 1.2 m long x 0.8 m wide x 1.0 m high, its centre at the pose; the mast at the
//   front; two tines 1.0 m long reaching ahead of the body, 0.04 m thick, their bottom
//   at the fork height (0 to 1.5 m); the camera on the roof's front edge at 1.4 m,
//   looking ahead and 0.15 rad down; eight infra-red rangers at 0.3 m on the body's
//   outline (front, three on the left at 30, 60 and 90 degrees, rear, three on the
//   right), each reading 0.05 to 5.0 m.
#pragma once

#include <array>
#include <vector>

#include "mlr/sim/scene.h"

namespace mlr::sim {

/// The command: linear velocity (m/s), angular velocity (rad/s), fork height target (m).
struct Command {
  double velocity = 0, angular_velocity = 0, fork = 0;
};

struct ForkliftLimits {
  double min_velocity = -0.5, max_velocity = 1.5;  ///< m/s
  double max_angular_velocity = 1.0;               ///< rad/s, either way
  double max_fork = 1.5;                           ///< m
  double fork_speed = 0.3;                         ///< m/s the fork moves at towards its target
  /// The command clipped into the limits.
  Command clip(const Command& c) const;
};

struct Forklift {
  static constexpr double kLength = 1.2, kWidth = 0.8, kHeight = 1.0;
  static constexpr double kTineLength = 1.0, kTineWidth = 0.1, kTineThickness = 0.04;
  static constexpr double kTineOffset = 0.175;  ///< lateral offset of each tine's centre
  static constexpr double kCameraHeight = 1.4, kCameraPitch = -0.15;
  static constexpr double kIrHeight = 0.3, kIrMin = 0.05, kIrRange = 5.0;
  static constexpr int kIrCount = 8;

  Pose2 pose;
  double fork = 0;  ///< the tines' bottom above the floor

  /// The body and mast (one box each) in the body frame, then the two tines.
  std::vector<Box> parts() const;
  /// The parts in the world frame, for drawing.
  std::vector<Box> world_parts() const;

  /// Moves for dt seconds under a clipped command: exact unicycle motion, the fork
  /// towards its target at fork_speed.
  void advance(const Command& clipped, double dt, const ForkliftLimits& limits);

  /// Sensor i's position (world frame) and unit direction, in the order front, l, ll,
  /// lll, rear, rrr, rr, r.
  std::pair<Vec3, Vec3> ir_ray(int i) const;
  /// The sensors' angles from the heading, in that order.
  static const std::array<double, kIrCount>& ir_angles();
  /// The camera at the current pose.
  Camera camera(double vertical_fov) const;
};

}  // namespace mlr::sim
