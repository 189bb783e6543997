// The scripted experts that make demonstrations: pure pursuit along the route, and an
// approach - insert - lift - carry - set down sequence for the pallet task. They read
// the environment's true state (pose, route, pallet), as a teacher may.
#pragma once

#include "mlr/sim/forklift.h"
#include "mlr/sim/forklift_env.h"

namespace mlr::sim {

struct ExpertOptions {
  double speed = 1.0;      ///< cruising speed, m/s
  double lookahead = 1.2;  ///< pure pursuit's look-ahead distance, m
};

/// Pure pursuit: the command that steers from `pose` towards the point `lookahead`
/// ahead along `path` from arc length `s`, at up to `speed` (slower in sharp turns).
Command pure_pursuit(const Route& path, double s, const Pose2& pose, double speed, double lookahead);

class Expert {
 public:
  explicit Expert(ExpertOptions options = {}) : options_(options) {}
  /// The expert's command for the environment's current state. Call after every
  /// reset() and step(), in order (the pallet sequence keeps its place).
  Command act(const ForkliftEnv& env);

 private:
  Command route(const ForkliftEnv& env);
  Command pallet(const ForkliftEnv& env);

  ExpertOptions options_;
  int64_t last_steps_ = -1;
  int phase_ = 0;  // pallet: 0 approach, 1 lift, 2 carry, 3 set down
  Route path_;
  double path_s_ = 0;
  Pose2 insert_;  // where the forklift stands with the forks fully in, facing the pallet
};

}  // namespace mlr::sim
