// The warehouse hall (see warehouse.h). Racks carry cartons in a fixed pseudo-random
// pattern and the walls carry coloured panels, so that views from different places
// differ: a recognizer has nothing to go on in a hall of identical aisles.
#include "mlr/sim/warehouse.h"

#include <cmath>

#include "mlr/sim/random.h"

namespace mlr::sim {
namespace {

constexpr double kWallHeight = 3.0;
constexpr double kWallThickness = 0.2;

// A rack along y from y0 to y1, x from x0 to x1: a plinth, uprights every 2.4 m, beams
// at two levels, and cartons of varied colours and sizes on the floor level and both
// beams.
void add_rack(std::vector<Box>& out, std::vector<Box>& loads, double x0, double x1, double y0, double y1,
              Random& pattern) {
  const Color upright{0.15, 0.25, 0.55}, beam{0.9, 0.45, 0.1}, plinth{0.35, 0.35, 0.38};
  out.push_back(Box::between(x0, y0, 0.0, x1, y1, 0.15, plinth));
  const int bays = static_cast<int>(std::round((y1 - y0) / 2.4));
  const double bay = (y1 - y0) / bays;
  for (int k = 0; k <= bays; ++k) {
    const double y = y0 + k * bay;
    for (double x : {x0 + 0.05, x1 - 0.05}) {
      out.push_back(Box::between(x - 0.05, y - 0.05, 0.15, x + 0.05, y + 0.05, 2.6, upright));
    }
  }
  for (double z : {0.9, 1.75}) {
    for (double x : {x0 + 0.05, x1 - 0.05}) out.push_back(Box::between(x - 0.04, y0, z - 0.06, x + 0.04, y1, z, beam));
  }
  // cartons: per bay and level, two to four of them, colours from a palette
  const Color palette[] = {{0.72, 0.55, 0.35}, {0.6, 0.42, 0.25}, {0.85, 0.8, 0.7}, {0.2, 0.5, 0.3},
                           {0.75, 0.2, 0.2},   {0.25, 0.35, 0.7}, {0.9, 0.85, 0.3}, {0.5, 0.5, 0.5}};
  for (int k = 0; k < bays; ++k) {
    for (double base : {0.15, 0.9, 1.75}) {
      const int n = 2 + pattern.below(3);
      const double width = (bay - 0.2) / n;
      for (int j = 0; j < n; ++j) {
        if (base > 0.2 && pattern.uniform() < 0.15) continue;  // an empty slot now and then
        const double ya = y0 + k * bay + 0.1 + j * width + 0.03;
        const double yb = ya + width - 0.06;
        const double h = base < 0.2 ? pattern.uniform(0.45, 0.7) : pattern.uniform(0.3, 0.7);
        const double inset = pattern.uniform(0.05, 0.15);
        const Color c = palette[pattern.below(8)];
        loads.push_back(Box::between(x0 + inset, ya, base, x1 - inset, yb, base + h, c));
      }
    }
  }
}

// Panels on a wall, a pattern per wall: doors, windows and signs of varied colours.
void add_panels(std::vector<Box>& out, int wall, Random& pattern) {
  const Color colors[] = {{0.95, 0.95, 0.95}, {0.1, 0.1, 0.1}, {0.95, 0.8, 0.1}, {0.1, 0.6, 0.3},
                          {0.6, 0.1, 0.6},    {0.1, 0.4, 0.8}, {0.9, 0.3, 0.1},  {0.4, 0.25, 0.1}};
  double s = 0.8;
  while (s < Warehouse::kSize - 1.5) {
    const double w = pattern.uniform(0.6, 2.2);
    const double z0 = pattern.uniform(0.2, 1.4),
                 z1 = std::min(kWallHeight - 0.1, z0 + pattern.uniform(0.4, 1.4));
    const Color c = colors[pattern.below(8)];
    const double a = s, b = std::min(s + w, Warehouse::kSize - 0.5);
    const double d = 0.02;  // in front of the wall's inner face
    switch (wall) {
      case 0:
        out.push_back(Box::between(a, kWallThickness, z0, b, kWallThickness + d, z1, c, false));
        break;
      case 1:
        out.push_back(Box::between(20 - kWallThickness - d, a, z0, 20 - kWallThickness, b, z1, c, false));
        break;
      case 2:
        out.push_back(Box::between(a, 20 - kWallThickness - d, z0, b, 20 - kWallThickness, z1, c, false));
        break;
      default:
        out.push_back(Box::between(kWallThickness, a, z0, kWallThickness + d, b, z1, c, false));
        break;
    }
    s = b + pattern.uniform(0.3, 1.6);
  }
}

}  // namespace

std::vector<Box> Pallet::boxes() const {
  const Color wood{0.78, 0.62, 0.4};
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  auto place = [&](double lx, double ly, double z0, double z1, double hx, double hy) {
    Box b;
    b.cx = pose.x + c * lx - s * ly;
    b.cy = pose.y + s * lx + c * ly;
    b.cz = lift + 0.5 * (z0 + z1);
    b.hx = hx;
    b.hy = hy;
    b.hz = 0.5 * (z1 - z0);
    b.yaw = pose.yaw;
    b.color = wood;
    return b;
  };
  std::vector<Box> out;
  out.push_back(place(0, 0, kPocketTop, kHeight, 0.5 * kLength, 0.5 * kWidth));
  // stringers: 0.1 m wide at the middle and the edges, leaving pockets of kPocketWidth
  for (double y : {-0.35, 0.0, 0.35}) out.push_back(place(0, y, 0.0, kPocketTop, 0.5 * kLength, 0.05));
  return out;
}

Warehouse::Warehouse(double left_rack_shift) : left_rack_shift_(left_rack_shift) {
  // the layout's own pattern: fixed, whatever the episode's seed
  Random pattern(20261213);
  const double t = kWallThickness, n = kSize;
  const Color south{0.2, 0.35, 0.75}, east{0.15, 0.6, 0.6}, north{0.7, 0.25, 0.2}, west{0.85, 0.55, 0.2};
  static_.push_back(Box::between(0, 0, 0, n, t, kWallHeight, south));
  static_.push_back(Box::between(n - t, 0, 0, n, n, kWallHeight, east));
  static_.push_back(Box::between(0, n - t, 0, n, n, kWallHeight, north));
  static_.push_back(Box::between(0, 0, 0, t, n, kWallHeight, west));
  std::vector<Box> loads;
  add_rack(static_, loads, 6.0 + left_rack_shift, 7.2 + left_rack_shift, 4.0, 16.0, pattern);
  add_rack(static_, loads, 12.8, 14.0, 4.0, 16.0, pattern);
  static_.insert(static_.end(), loads.begin(), loads.end());

  // what does not collide: floor, panels, markings
  static_.push_back(Box::between(-1, -1, -0.05, n + 1, n + 1, 0.0, {0.55, 0.55, 0.52}, false));
  for (int wall = 0; wall < 4; ++wall) add_panels(static_, wall, pattern);
  const Color yellow{0.95, 0.8, 0.1}, white{0.92, 0.92, 0.92}, green{0.2, 0.7, 0.3}, red{0.8, 0.2, 0.2};
  const double z = 0.002, w = 0.05;
  // aisle edge lines beside the racks
  for (double x : {5.8, 7.4, 12.6, 14.2})
    static_.push_back(Box::between(x - w, 4.0, 0, x + w, 16.0, z, yellow, false));
  // cross lines every 3 m along the aisles, of differing lengths, so that places differ
  for (int k = 0; k < 5; ++k) {
    const double y = 4.5 + 3.0 * k;
    static_.push_back(Box::between(0.6, y - w, 0, 1.2 + 0.6 * k, y + w, z, white, false));
    static_.push_back(Box::between(11.8 - 0.5 * k, y - w, 0, 12.4, y + w, z, white, false));
    static_.push_back(Box::between(18.8 - 0.4 * k, y - w, 0, 19.4, y + w, z, white, false));
  }
  start_ = Zone{1.5, 0.8, 4.5, 3.2};
  goal_ = Zone{8.5, 0.8, 11.5, 3.5};
  drop_ = Zone{15.5, 17.0, 18.5, 19.2};
  pallet_zone_ = Zone{15.8, 5.0, 18.2, 14.0};
  auto outline = [&](const Zone& zone, Color c) {
    static_.push_back(Box::between(zone.x0, zone.y0, 0, zone.x1, zone.y0 + 2 * w, z, c, false));
    static_.push_back(Box::between(zone.x0, zone.y1 - 2 * w, 0, zone.x1, zone.y1, z, c, false));
    static_.push_back(Box::between(zone.x0, zone.y0, 0, zone.x0 + 2 * w, zone.y1, z, c, false));
    static_.push_back(Box::between(zone.x1 - 2 * w, zone.y0, 0, zone.x1, zone.y1, z, c, false));
  };
  outline(start_, green);
  outline(goal_, red);
  outline(drop_, yellow);
  route_ = {{3.0, 2.0}, {3.0, 17.5}, {10.0, 17.5}, {10.0, 2.2}};
}

Pose2 Warehouse::start_pose(uint64_t seed) const {
  Random r(seed * 2 + 1);
  Pose2 p;
  p.x = r.uniform(start_.x0 + 0.5, start_.x1 - 0.5);
  p.y = r.uniform(start_.y0 + 0.5, start_.y1 - 0.5);
  p.yaw = 0.5 * kPi + r.uniform(-0.3, 0.3);
  return p;
}

std::vector<Pallet> Warehouse::place_pallets(uint64_t seed, int count) const {
  Random r(seed * 2 + 2);
  std::vector<Pallet> out;
  for (int attempt = 0; static_cast<int>(out.size()) < count && attempt < 1000; ++attempt) {
    Pallet p;
    p.pose.x = r.uniform(pallet_zone_.x0, pallet_zone_.x1);
    p.pose.y = r.uniform(pallet_zone_.y0, pallet_zone_.y1);
    p.pose.yaw = r.uniform(-kPi, kPi);
    bool apart = true;
    for (const Pallet& q : out) apart = apart && std::hypot(p.pose.x - q.pose.x, p.pose.y - q.pose.y) >= 2.5;
    if (apart) out.push_back(p);
  }
  return out;
}

std::vector<Pallet> Warehouse::place_task_pallets(uint64_t seed, int count) const {
  Random r(seed * 2 + 2);
  std::vector<Pallet> out;
  if (count < 1) return out;
  Pallet target;
  target.pose.x = r.uniform(16.2, 17.8);
  target.pose.y = r.uniform(7.0, 13.0);
  target.pose.yaw = 0.5 * kPi + r.uniform(-0.35, 0.35);
  out.push_back(target);
  // the others out of the way: a row along the east wall, north of the target
  for (int k = 1; k < count; ++k) {
    Pallet p;
    p.pose = {19.25, 14.3 + 1.35 * (k - 1), 0.5 * kPi};
    out.push_back(p);
  }
  return out;
}

Pose2 Warehouse::pallet_task_start_pose(uint64_t seed) const {
  Random r(seed * 2 + 1);
  Pose2 p;
  p.x = r.uniform(15.0, 18.0);
  p.y = r.uniform(1.2, 2.5);
  p.yaw = 0.5 * kPi + r.uniform(-0.2, 0.2);
  return p;
}

std::vector<Point2> Warehouse::tour(uint64_t seed, int laps, const Pose2& start) const {
  Random r(seed * 2 + 3);
  const bool up_first = r.uniform() < 0.5;
  // the loop's legs as lines: x = const (aisles) or y = const (passages), in driving order
  struct Leg {
    bool vertical;
    double at;
  };
  const Leg up_left{true, 3.0}, top{false, 17.5}, down_middle{true, 10.0}, bottom{false, 2.2};
  const std::vector<Leg> order = up_first ? std::vector<Leg>{up_left, top, down_middle, bottom}
                                          : std::vector<Leg>{bottom, down_middle, top, up_left};
  std::vector<Point2> out = {{start.x, start.y}};
  std::vector<Leg> legs;
  for (int lap = 0; lap < laps; ++lap) {
    for (Leg leg : order) {
      leg.at += r.uniform(-0.6, 0.6);
      legs.push_back(leg);
    }
  }
  // each corner: where a leg's line meets the next one's
  for (size_t i = 0; i + 1 < legs.size(); ++i) {
    const Leg& a = legs[i];
    const Leg& b = legs[i + 1];
    out.push_back(a.vertical ? Point2{a.at, b.at} : Point2{b.at, a.at});
  }
  // the last leg ends at the middle of its line's span
  const Leg& last = legs.back();
  out.push_back(last.vertical ? Point2{last.at, 10.0} : Point2{6.5, last.at});
  return out;
}

}  // namespace mlr::sim
