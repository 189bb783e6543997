// The scripted experts that make demonstrations: pure pursuit along the route, and an
// approach - insert - lift - carry - set down law for the pallet task. They read the
// environment's true state (pose, route, pallet), as a teacher may, and nothing else:
// the command is a function of the present state, with no plan or phase kept, so the
// expert labels any state a learner leads it to (DAgger) and recovers from where a
// disturbance left it. Beyond 4.6 m from the pallet its command does not depend on the
// pallet's yaw, which the camera cannot resolve from there (docs/pallet-task.md).
#pragma once

#include "mlr/sim/forklift.h"
#include "mlr/sim/forklift_env.h"

namespace mlr::sim {

struct ExpertOptions {
  double speed = 1.0;      ///< route: cruising speed, m/s (the pallet law has its own)
  double lookahead = 1.2;  ///< route: pure pursuit's look-ahead distance, m
};

/// Pure pursuit: the command that steers from `pose` towards the point `lookahead`
/// ahead along `path` from arc length `s`, at up to `speed` (slower in sharp turns).
Command pure_pursuit(const Route& path, double s, const Pose2& pose, double speed, double lookahead);

class Expert {
 public:
  explicit Expert(ExpertOptions options = {}) : options_(options) {}
  /// The expert's command for the environment's current state (any state, in any
  /// order: it keeps nothing between calls).
  Command act(const ForkliftEnv& env) const;

 private:
  Command route(const ForkliftEnv& env) const;
  Command pallet(const ForkliftEnv& env) const;

  ExpertOptions options_;
};

}  // namespace mlr::sim
