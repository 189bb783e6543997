// Provenance: where a sample came from (its recording, its index there, its time), kept
// with every row a memory gives and every sample a recognizer stores.
#pragma once

#include <cstdint>
#include <limits>
#include <string>

namespace mlr {

/// Where a sample came from.
struct Provenance {
  std::string recording;  ///< the recording's name (for example its time-stamp label)
  int64_t index = -1;     ///< the sample's index within its recording
  double time_stamp = std::numeric_limits<double>::quiet_NaN();  ///< seconds, if known
};

}  // namespace mlr
