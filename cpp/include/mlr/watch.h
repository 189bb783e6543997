// The watch: what the recognised memory says other sensors should read now. Each
// stored sample keeps the values of some numeric channels (the infra-red distances,
// say, of a model learned from the camera); when a query is recognised as stored
// sample i, its own values of those channels are compared with sample i's. Where one
// is further off than the memory itself ever is (each value's discrepancy divided by
// a reference: the 99th percentile of the same discrepancy between stored samples and
// their matches in other recordings), the situation is not the one recognised: an
// obstacle the rangers see nearer than the memory says, a place mistaken for another.
// A policy stops there, or, with a clearance, once the value furthest off also reads
// below it: an obstacle the rangers saw far off stops the robot when it is near
// (docs/experiments.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "mlr/sample.h"

namespace mlr {

class Watch {
 public:
  /// A watched channel: its name and number of values.
  struct Channel {
    std::string name;
    int64_t size = 0;
    bool operator==(const Channel&) const = default;
  };
  /// judge()'s answer.
  struct Verdict {
    float discrepancy = 0;  ///< the largest |value - stored| / reference
    int64_t value = -1;     ///< which watched value (flat index over the channels) it was
    float reading = 0;      ///< what that value reads now
  };

  /// channels (at least one, distinct names, sizes >= 1), values: K x N (one column per
  /// stored sample, K the channels' total size; the bytes of a C-order (N, K) array),
  /// reference: K positive finite values, threshold > 0 (infinity: watch without
  /// stopping), steps >= 1: how many queries in a row must be above the threshold
  /// before a policy stops (one reading off alone is a glitch; an obstacle stays),
  /// clearance: the policy stops only once the value furthest off also reads below it,
  /// in that value's units (the rangers' metres: something unexpected stops the robot
  /// when it is near, not where it is first seen); infinity: wherever. Not NaN.
  /// Throws std::invalid_argument naming what is wrong.
  Watch(std::vector<Channel> channels, Eigen::MatrixXf values, Eigen::VectorXf reference, double threshold,
        int steps = 1, double clearance = std::numeric_limits<double>::infinity());

  const std::vector<Channel>& channels() const noexcept { return channels_; }
  int64_t size() const noexcept { return values_.cols(); }   ///< stored samples N
  int64_t values_per_sample() const noexcept { return values_.rows(); }
  const Eigen::MatrixXf& values() const noexcept { return values_; }
  const Eigen::VectorXf& reference() const noexcept { return reference_; }
  double threshold() const noexcept { return threshold_; }
  int steps() const noexcept { return steps_; }
  double clearance() const noexcept { return clearance_; }
  /// The channel and the value within it of flat index k ("ir[0]").
  std::string value_name(int64_t k) const;

  /// The discrepancy of a sample's watched channels with stored sample `match`. Throws
  /// std::invalid_argument if a channel is missing or of another size, a value is not
  /// finite, or match is not a stored sample.
  Verdict judge(const Sample& sample, int64_t match) const;
  /// Whether a verdict is above the threshold (a policy stops after steps() of them in a row).
  bool alarms(const Verdict& v) const noexcept { return v.discrepancy > threshold_; }
  /// Whether the value furthest off reads below the clearance (a policy in alarm stops then).
  bool near(const Verdict& v) const noexcept { return v.reading < clearance_; }

  std::string serialize() const;
  /// Throws FormatError naming `name` for anything inconsistent.
  static Watch deserialize(const std::string& bytes, const std::string& name);

 private:
  std::vector<Channel> channels_;
  Eigen::MatrixXf values_;
  Eigen::VectorXf reference_;
  double threshold_;
  int steps_;
  double clearance_;
};

}  // namespace mlr
