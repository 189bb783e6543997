// Scene variations: the hall changed at reset, so that what recognition does in a
// situation no demonstration showed can be measured. A variation is a kind and the
// episode's seed: the same seed gives the same change, and "none" gives the hall of
// every demonstration.
//
//   none          the unchanged hall
//   dim, bright   the light level: the camera image times 0.45-0.7, or 1.3-1.6 (clipped)
//   warm          the light's colour: red kept, green times 0.8-0.9, blue 0.55-0.7
//   pallets_moved the route task's pallets in the route's own aisles, beside it (out of
//                 the way); the pallet task's other pallets along the right aisle's west
//                 side (x = 14.75, north of the target) instead of the east wall
//   rack_shifted  the left rack and its loads moved 0.3-0.6 m across the aisle (either way)
//   box           a 0.8 x 0.8 x 1 m stack of cartons on the route (route task)
//   person        a person-sized cylinder (0.25 m radius, 1.75 m tall) on the route
//
// The obstacles stand across the route's line, 5 m or more from its ends and 1.5 m or
// more from its corners.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mlr/sim/route.h"
#include "mlr/sim/scene.h"
#include "mlr/sim/warehouse.h"

namespace mlr::sim {

struct Variation {
  std::string kind = "none";
  Color light{1, 1, 1};         ///< gain per channel on the camera image
  double left_rack_shift = 0;   ///< m along x (Warehouse(left_rack_shift))
  bool pallets_moved = false;
  std::vector<Box> obstacle;    ///< the obstacle's parts (colliding), empty if none
  Point2 obstacle_center;       ///< where it stands on the floor
  double obstacle_radius = 0;   ///< m: its footprint's circumscribed radius

  /// Every kind, "none" first.
  static const std::vector<std::string>& kinds();
  /// The variation of `kind` for an episode. Throws std::invalid_argument for an unknown
  /// kind (naming the kinds), or an obstacle on the pallet task (it has no route).
  static Variation draw(const std::string& kind, uint64_t seed, const std::string& task, const Route& route);

  bool has_obstacle() const noexcept { return !obstacle.empty(); }
  /// The gap from the tines' tips (a point `reach` m ahead of the pose) to the
  /// obstacle's footprint circle, m (0 when inside it); +inf without an obstacle.
  double obstacle_gap(const Pose2& pose, double reach) const noexcept;
  /// The pallets for the route task when moved: `count` of them in the left and middle
  /// aisles, 1.1 m west of the left aisle's route and 2 m east of the middle one's,
  /// lengthwise along the aisle, 2.5 m or more apart.
  static std::vector<Pallet> route_pallets_moved(uint64_t seed, int count);
  /// The pallet task's other pallets when moved: along the right aisle's west side,
  /// north of the target (the first stays).
  static std::vector<Pallet> task_pallets_moved(std::vector<Pallet> pallets);
  /// The camera image (width x height x 3) under the variation's light.
  void light_image(uint8_t* rgb, int64_t pixels) const noexcept;
};

}  // namespace mlr::sim
