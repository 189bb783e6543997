// What the simulation's tests share: an environment without a camera, and the buffers
// of one observation.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mlr/sim/forklift_env.h"

namespace mlr::sim::testing {

/// Options of a task without rendering (the image is black), 16 x 16.
inline ForkliftOptions blind(const std::string& task = "route") {
  ForkliftOptions o;
  o.task = task;
  o.camera = false;
  o.width = 16;
  o.height = 16;
  return o;
}

/// Buffers for one observation.
struct Obs {
  std::vector<uint8_t> image;
  float ir[8], pose[3], fork[1];
  explicit Obs(const ForkliftOptions& o) : image(static_cast<size_t>(o.width) * o.height * 3) {}
  Observation out() { return {image.data(), ir, pose, fork}; }
};

}  // namespace mlr::sim::testing
