// The BLAS and LAPACK libraries this process loaded, read from /proc/self/maps: OpenCV's
// gemm runs in whichever libblas.so.3 the system resolves (reference BLAS is about 20x
// slower than OpenBLAS here), so each baseline reports the one it ran on.
#pragma once

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

namespace mlr_bench {

/// Paths of the mapped shared objects whose name contains "blas" or "lapack", in map order.
inline std::vector<std::string> LoadedBlasLibraries() {
  std::vector<std::string> paths;
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const auto slash = line.find('/');
    if (slash == std::string::npos) continue;
    const std::string path = line.substr(slash);
    const std::string name = path.substr(path.rfind('/') + 1);
    const bool blas = name.find("blas") != std::string::npos || name.find("lapack") != std::string::npos;
    if (blas && std::find(paths.begin(), paths.end(), path) == paths.end()) paths.push_back(path);
  }
  return paths;
}

}  // namespace mlr_bench
