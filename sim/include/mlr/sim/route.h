// A route: a polyline of waypoints, how far along it a robot has come and how far off
// it it is. Progress is tracked locally (never jumping to a part of the route that
// merely passes nearby), so it grows only by driving along the route.
#pragma once

#include <vector>

#include "mlr/sim/warehouse.h"

namespace mlr::sim {

class Route {
 public:
  Route() = default;
  explicit Route(std::vector<Point2> waypoints);

  double length() const noexcept { return length_; }
  const std::vector<Point2>& waypoints() const noexcept { return points_; }

  /// The arc length of the closest point to (x, y) among those within
  /// [near - behind, near + ahead] of arc length `near`.
  double locate(double x, double y, double near, double behind = 1.0, double ahead = 3.0) const;
  /// The distance from (x, y) to the route (the whole polyline).
  double distance(double x, double y) const;
  /// The point at arc length s (clamped to the route).
  Point2 at(double s) const;

 private:
  std::vector<Point2> points_;
  std::vector<double> start_;  // arc length at each waypoint
  double length_ = 0;
};

}  // namespace mlr::sim
