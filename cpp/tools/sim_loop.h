// mlr-recognize --sim: the forklift simulation driven in closed loop by a memory
// index (observation -> the model's preprocessing -> recognition -> action), and its metrics.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>

#include "mlr/recognizer.h"

namespace mlr::tools {

struct SimLoopOptions {
  std::string task = "route";  ///< "route" or "pallet"
  int64_t episodes = 20;       ///< >= 1
  uint64_t first_seed = 0;     ///< episode k uses seed first_seed + k
  int width = 0, height = 0;   ///< the camera; 0: the model's preprocess source size, else 160 x 120
};

/// Runs the episodes, printing one JSON line per episode to `out` and a summary line
/// at the end; messages go to `err`. Returns the exit status: 0 when every episode
/// ran (successful or not), 2 when the options, the model or the index do not fit the
/// environment or no GL context can be made (nothing is run), 1 when the environment
/// fails during a run.
int run_sim_loop(const Recognizer& recognizer, const SimLoopOptions& options, std::ostream& out,
                 std::ostream& err);

}  // namespace mlr::tools
