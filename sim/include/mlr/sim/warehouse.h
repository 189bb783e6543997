// The warehouse hall the forklift drives in: 20 x 20 m, four walls of distinct colours
// with panels, two rows of shelf racks forming three aisles, floor markings, start,
// goal and drop zones, and pallets. The hall is the same in every episode (recognition
// needs a world that stays put); the seed places the pallets (see place_pallets).
//
//        y = 20 +-------------------------------------------+  north wall (red)
//               |   top passage (route: y = 17.5)           |
//               |      +--+            +--+      drop zone  |
//               |      |  |            |  |        (pallet) |
//       west    | left |R1|   middle   |R2|  right aisle    |  east
//     (orange)  | aisle|  |   aisle    |  |  (pallets)      | (teal)
//               |      +--+            +--+                 |
//               | start      goal                           |
//        y = 0  +-------------------------------------------+  south wall (blue)
//             x = 0                                        x = 20
#pragma once

#include <cstdint>
#include <vector>

#include "mlr/sim/scene.h"

namespace mlr::sim {

/// An axis-aligned rectangle on the floor.
struct Zone {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool contains(double x, double y) const noexcept { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
  double cx() const noexcept { return 0.5 * (x0 + x1); }
  double cy() const noexcept { return 0.5 * (y0 + y1); }
};

struct Point2 {
  double x = 0, y = 0;
};

/// A EUR pallet (1.2 x 0.8 x 0.144 m) lying on the floor: three stringers along its
/// length under a deck, leaving two fork pockets open at both ends.
struct Pallet {
  Pose2 pose;         ///< centre on the floor; yaw is the direction the forks go in
  double lift = 0;    ///< height of its bottom above the floor (0: on the floor)
  static constexpr double kLength = 1.2, kWidth = 0.8, kHeight = 0.144;
  static constexpr double kPocketBottom = 0.022, kPocketTop = 0.122;
  /// The pocket centres' lateral offsets (pallet frame y), and a pocket's width.
  static constexpr double kPocketOffset = 0.175, kPocketWidth = 0.25;
  /// Its parts in the world frame: deck, then the three stringers.
  std::vector<Box> boxes() const;
};

class Warehouse {
 public:
  static constexpr double kSize = 20.0;  ///< the hall is [0, 20] x [0, 20] m

  /// The hall (the same every time). left_rack_shift moves the left rack (R1) and its
  /// loads that far along x (m; a scene variation, see variation.h): its floor lines stay.
  explicit Warehouse(double left_rack_shift = 0.0);
  /// How far the left rack is moved from its place, m.
  double left_rack_shift() const noexcept { return left_rack_shift_; }

  /// Everything that does not move: floor, walls, panels, racks and their loads,
  /// markings. Colliding boxes first.
  const std::vector<Box>& static_boxes() const noexcept { return static_; }
  /// The route task's waypoints: from the start zone up the left aisle, along the top
  /// passage and down the middle aisle into the goal zone.
  const std::vector<Point2>& route() const noexcept { return route_; }
  const Zone& start_zone() const noexcept { return start_; }
  const Zone& goal_zone() const noexcept { return goal_; }
  /// Where the pallet task's pallet goes.
  const Zone& drop_zone() const noexcept { return drop_; }
  /// Where pallets are placed: centres drawn uniformly in this zone.
  const Zone& pallet_zone() const noexcept { return pallet_zone_; }

  /// The route task's pallets for a seed: `count` pallets with centres uniform in
  /// pallet_zone() at least 2.5 m apart, yaw uniform in [-pi, pi).
  std::vector<Pallet> place_pallets(uint64_t seed, int count) const;
  /// The pallet task's: the first (the one to carry) with its centre uniform in x in
  /// [16.2, 17.8], y in [7, 13] and its yaw pi/2 +- 0.35 rad (along the aisle); the
  /// others in a row along the east wall, north of it (x = 19.25, y = 14.3, 15.65, ...;
  /// at most 4 of them).
  std::vector<Pallet> place_task_pallets(uint64_t seed, int count) const;
  /// The start pose for a seed: x, y uniform in the start zone shrunk by 0.5 m, heading
  /// pi/2 (up the left aisle) +- 0.3 rad.
  Pose2 start_pose(uint64_t seed) const;
  /// The pallet task's start: x in [15, 18], y in [1.2, 2.5], heading pi/2 +- 0.2 rad.
  Pose2 pallet_task_start_pose(uint64_t seed) const;
  /// The tour task's path for a seed: from `start`, `laps` laps of the loop through the
  /// left aisle, the top passage, the middle aisle and the bottom passage (x = 3 and 10,
  /// y = 17.5 and 2.2), each leg of each lap moved sideways by up to 0.6 m, the
  /// direction (up the left aisle first, or along the bottom passage first) drawn from
  /// the seed.
  std::vector<Point2> tour(uint64_t seed, int laps, const Pose2& start) const;

 private:
  std::vector<Box> static_;
  std::vector<Point2> route_;
  double left_rack_shift_ = 0;
  Zone start_, goal_, drop_, pallet_zone_;
};

}  // namespace mlr::sim
