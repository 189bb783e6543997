// Routes (see route.h): closest points on a polyline, by segment.
#include "mlr/sim/route.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace mlr::sim {

Route::Route(std::vector<Point2> waypoints) : points_(std::move(waypoints)) {
  if (points_.size() < 2) throw std::invalid_argument("Route: expected at least 2 waypoints");
  start_.push_back(0);
  for (size_t i = 1; i < points_.size(); ++i) {
    length_ += std::hypot(points_[i].x - points_[i - 1].x, points_[i].y - points_[i - 1].y);
    start_.push_back(length_);
  }
}

double Route::locate(double x, double y, double near, double behind, double ahead) const {
  const double lo = std::max(0.0, near - behind), hi = std::min(length_, near + ahead);
  double best = lo, best_d2 = 1e300;
  for (size_t i = 0; i + 1 < points_.size(); ++i) {
    const double s0 = start_[i], s1 = start_[i + 1];
    if (s1 < lo || s0 > hi || s1 <= s0) continue;
    const double ax = points_[i].x, ay = points_[i].y;
    const double dx = points_[i + 1].x - ax, dy = points_[i + 1].y - ay;
    const double len = s1 - s0;
    double t = ((x - ax) * dx + (y - ay) * dy) / (len * len);
    // keep the point inside the window and the segment
    t = std::clamp(t, std::max(0.0, (lo - s0) / len), std::min(1.0, (hi - s0) / len));
    const double px = ax + t * dx - x, py = ay + t * dy - y;
    const double d2 = px * px + py * py;
    if (d2 < best_d2) {
      best_d2 = d2;
      best = s0 + t * len;
    }
  }
  return best;
}

double Route::distance(double x, double y) const {
  const double s = locate(x, y, 0.0, 0.0, length_);
  const Point2 p = at(s);
  return std::hypot(p.x - x, p.y - y);
}

Point2 Route::at(double s) const {
  s = std::clamp(s, 0.0, length_);
  for (size_t i = 0; i + 1 < points_.size(); ++i) {
    if (s <= start_[i + 1] || i + 2 == points_.size()) {
      const double len = start_[i + 1] - start_[i];
      const double t = len > 0 ? (s - start_[i]) / len : 0;
      return {points_[i].x + t * (points_[i + 1].x - points_[i].x),
              points_[i].y + t * (points_[i + 1].y - points_[i].y)};
    }
  }
  return points_.back();
}

}  // namespace mlr::sim
