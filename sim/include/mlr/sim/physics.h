// Collision detection and ray casts for the simulated world, on Bullet's collision
// world. The world is built anew for each episode (Bullet's in-place reset is not
// bit-deterministic); nothing here integrates dynamics: the robot moves kinematically
// and asks whether its new pose collides.
#pragma once

#include <memory>
#include <vector>

#include "mlr/sim/scene.h"

namespace mlr::sim {

/// Not safe to use from several threads at once, const methods included (Bullet keeps
/// scratch state in its dispatcher): one Physics per thread.
class Physics {
 public:
  /// A world of the colliding boxes among `obstacles` (the others are ignored).
  /// Throws std::invalid_argument for a colliding box with a half extent <= 0 or a
  /// coordinate that is not finite.
  explicit Physics(const std::vector<Box>& obstacles);
  ~Physics();
  Physics(Physics&&) noexcept;
  Physics& operator=(Physics&&) noexcept;

  /// Whether a body made of `parts` (boxes in the body's frame: x forward, y left, z up
  /// from the floor under its centre) placed at `pose` overlaps any obstacle by more
  /// than `tolerance` metres (so that touching is not a collision). Index of the first
  /// obstacle hit in *which if not null, -1 if none.
  /// "First" is the lowest index among the obstacles overlapped by more than
  /// `tolerance`. Parts that do not collide are skipped. Throws std::invalid_argument
  /// for a tolerance < 0, a colliding part with a half extent <= 0, or a coordinate
  /// that is not finite.
  bool collides(const std::vector<Box>& parts, const Pose2& pose, double tolerance = 1e-3,
                int* which = nullptr) const;

  /// The distance from `origin` along the unit vector `direction` to the first
  /// obstacle surface, or max_range if there is none closer.
  /// Exact (computed in double); 0 if `origin` is inside an obstacle. A direction
  /// that is not of unit length is normalised; throws std::invalid_argument for a zero
  /// direction or a max_range < 0.
  double ray(const Vec3& origin, const Vec3& direction, double max_range) const;

  /// Moves obstacle i (a pallet being carried, say) to a new place; its size and
  /// colour come from `box` too. Index i counts the boxes given to the constructor.
  /// So does whether it collides (a disabled obstacle stays out until enabled).
  /// Throws std::out_of_range for a bad index, std::invalid_argument as the
  /// constructor does.
  void move(int i, const Box& box);
  /// Takes obstacle i out of (or back into) collision tests and ray casts. Throws
  /// std::out_of_range for a bad index.
  void set_enabled(int i, bool enabled);

  int size() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mlr::sim
