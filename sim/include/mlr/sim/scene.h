// What the simulated world is made of, shared by physics and rendering: coloured
// boxes in the world frame (x, y on the floor in metres, z up), and planar poses.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

namespace mlr::sim {

inline constexpr double kPi = 3.14159265358979323846;

/// An angle brought into [-pi, pi).
inline double wrap_angle(double angle) {
  angle = std::fmod(angle + kPi, 2 * kPi);
  if (angle < 0) angle += 2 * kPi;
  return angle - kPi;
}

struct Color {
  float r = 0, g = 0, b = 0;  ///< each in [0, 1]
};

/// A box: its centre, half extents along its own axes, a rotation (yaw) about the
/// vertical axis, and a colour. Boxes that do not collide (floor markings, the route
/// drawn on a map) say so.
struct Box {
  double cx = 0, cy = 0, cz = 0;  ///< centre, m
  double hx = 0, hy = 0, hz = 0;  ///< half extents, m
  double yaw = 0;                 ///< rad, about z
  Color color;
  bool collides = true;

  /// The axis-aligned box between two corners.
  static Box between(double x0, double y0, double z0, double x1, double y1, double z1, Color color,
                     bool collides = true) {
    return {0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1), 0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.5 * (z1 - z0),
            0.0,             color,           collides};
  }
};

/// A pose on the floor: position in metres, heading in radians (0 along +x,
/// counter-clockwise positive).
struct Pose2 {
  double x = 0, y = 0, yaw = 0;
};

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

/// Where a camera is and where it looks.
struct Camera {
  Vec3 position;             ///< m
  double yaw = 0;            ///< heading, rad
  double pitch = 0;          ///< rad, negative looks down
  double vertical_fov = 0.9; ///< rad
  double near = 0.05, far = 60.0;
};

}  // namespace mlr::sim
