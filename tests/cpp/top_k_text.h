// Shared by the scan kernels' tests: a top-k list as text, for failure messages.
#pragma once

#include <sstream>
#include <string>
#include <vector>

#include "kernels/scan_kernels.h"

namespace mlr::testing {

// "(key, index) " for each entry, in order
inline std::string describe(const std::vector<detail::TopK::Entry>& entries) {
  std::ostringstream out;
  for (const auto& e : entries) out << "(" << e.key << ", " << e.index << ") ";
  return out.str();
}

}  // namespace mlr::testing
