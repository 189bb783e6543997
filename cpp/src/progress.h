// Internal: a slice [begin, end] of an operation's progress, reported on thread 0.
#pragma once

#include <functional>

namespace mlr::detail {

struct Progress {
  const std::function<void(double)>* callback = nullptr;
  double begin = 0.0, end = 1.0;

  /// Reports `fraction` of this slice (clamped to [0, 1]).
  void report(double fraction) const {
    if (callback == nullptr || !*callback) return;
    fraction = fraction < 0 ? 0 : (fraction > 1 ? 1 : fraction);
    (*callback)(begin + (end - begin) * fraction);
  }
  /// The part [a, b] (fractions of this slice) as a slice of its own.
  Progress slice(double a, double b) const {
    return {callback, begin + (end - begin) * a, begin + (end - begin) * b};
  }
};

}  // namespace mlr::detail
