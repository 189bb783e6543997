// ForkliftEnv: the paper's experiment as an environment. A forklift in the warehouse
// hall (warehouse.h) senses a camera image, 8 infra-red distances, its pose and its
// fork height, and is driven by linear velocity, angular velocity and a fork target.
// The observation and action specs are declared here once; Python's gymnasium
// environment (mlr.envs.ForkliftEnv) builds its spaces from them.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mlr/sim/forklift.h"
#include "mlr/sim/route.h"
#include "mlr/sim/variation.h"
#include "mlr/sim/warehouse.h"

namespace mlr::sim {

/// One array of an observation or the action: what a gymnasium Box says.
struct ArraySpec {
  std::string name;
  std::string dtype;            ///< "uint8" or "float32"
  std::vector<int64_t> shape;
  std::vector<double> low, high;  ///< per value, C order
  std::string unit;
  std::vector<std::string> labels;
  int64_t size() const noexcept;
};

struct ForkliftOptions {
  /// "route": from the start zone through the aisles into the goal zone; "pallet":
  /// take a pallet to the drop zone; "tour": laps of the hall's loop (Warehouse::tour)
  /// until the time limit, a free drive in the paper's style.
  std::string task = "route";
  int width = 160, height = 120;  ///< camera image, pixels
  double vertical_fov = 0;        ///< camera, rad; 0: the task's (fov_for_task)
  double control_hz = 10;         ///< steps per simulated second
  double physics_hz = 50;         ///< collision checks per simulated second (a multiple of control_hz)
  double time_limit = 120;        ///< simulated seconds before the episode is truncated
  int pallets = 3;                ///< pallets placed in the right aisle
  bool camera = true;             ///< false: no rendering, the image is black (physics-only runs)
  std::string gl_backend = "auto";  ///< "auto" (OSMesa, then EGL), "osmesa" or "egl"
  /// The scene variation of every episode unless reset() names another (variation.h).
  std::string variation = "none";

  /// The paper's camera: 900 x 700.
  static ForkliftOptions paper();
  /// Throws std::invalid_argument naming the option, what it must be and what it is.
  void validate() const;
  /// The camera's vertical field of view: vertical_fov, or where it is 0 the task's:
  /// 1.0 rad on the route; 1.6 rad for the pallet, whose top leaves a 1.0 rad view in
  /// the last 1.5 m before the tines enter (docs/pallet-task.md).
  double camera_vertical_fov() const noexcept;
};

/// Caller-owned buffers an observation is written into (sizes as in the spec).
struct Observation {
  uint8_t* camera = nullptr;  ///< height x width x 3
  float* ir = nullptr;       ///< 8: front, l, ll, lll, rear, rrr, rr, r (m)
  float* pose = nullptr;     ///< 3: x, y (m), yaw (rad)
  float* fork = nullptr;     ///< 1: the fork's height (m)
};

struct StepInfo {
  bool is_success = false;
  bool collision = false;
  int collided_with = -1;     ///< the obstacle hit (index into obstacles()), -1 if none
  double route_distance = 0;  ///< m from the task's path (the route, or the pallet task's current leg)
  double progress = 0;        ///< fraction of the task done, 0 to 1
  int64_t steps = 0;
  double time = 0;            ///< simulated seconds since reset
  int stage = 0;              ///< pallet task: 0 approach, 1 lift, 2 carry, 3 set down, 4 done
  /// m from the tines' tips to the variation's obstacle (Variation::obstacle_gap); +inf
  /// without one.
  double obstacle_gap = 0;
};

struct StepResult {
  double reward = 0;
  bool terminated = false;  ///< success or collision
  bool truncated = false;   ///< the time limit
  StepInfo info;
};

class Renderer;
class Physics;

class ForkliftEnv {
 public:
  /// Throws std::invalid_argument for bad options (unknown task, sizes, rates).
  explicit ForkliftEnv(ForkliftOptions options = {});
  ~ForkliftEnv();
  ForkliftEnv(ForkliftEnv&&) noexcept;
  ForkliftEnv& operator=(ForkliftEnv&&) noexcept;

  /// The observation's arrays, in order: camera, ir, pose, fork.
  static std::vector<ArraySpec> observation_spec(const ForkliftOptions& options);
  /// The action: velocity in [-0.5, 1.5] m/s, angular velocity in [-1, 1] rad/s, fork
  /// target in [0, 1.5] m. Values outside are clipped.
  static ArraySpec action_spec();

  /// Starts an episode: the world is built anew, the start pose and the pallets come
  /// from the seed, and so does the scene variation (`variation`, or where empty the
  /// options'; Variation::draw throws std::invalid_argument for a bad one, and the
  /// environment is left as it was). Writes the first observation.
  StepInfo reset(uint64_t seed, const Observation& out, const std::string& variation = "");
  /// One control step (1 / control_hz simulated seconds) under the action (3 values,
  /// clipped into the action spec). Throws std::invalid_argument for a value that is
  /// not finite, std::logic_error before reset() or after the episode ended.
  StepResult step(const float* action, const Observation& out);

  /// Puts the forklift at a pose with its fork at a height (for tests, tools and
  /// teleoperation set-ups) and writes what it senses there. Throws
  /// std::invalid_argument if it would overlap an obstacle, std::logic_error before
  /// reset().
  void place(const Pose2& pose, double fork, const Observation& out);

  /// The camera image of the current state (height x width x 3).
  void render(uint8_t* rgb);
  /// A map: the hall from above, width x height pixels, with the route, the zones, the
  /// pallets and the forklift.
  void render_map(int width, int height, uint8_t* rgb);

  const ForkliftOptions& options() const noexcept { return options_; }
  const Warehouse& warehouse() const noexcept { return warehouse_; }
  const Route& route() const noexcept { return route_; }
  const Forklift& forklift() const noexcept { return forklift_; }
  const std::vector<Pallet>& pallets() const noexcept { return pallets_; }
  /// The pallet task's pallet (index into pallets()), -1 for the route task.
  int target_pallet() const noexcept { return target_; }
  /// Whether the forks hold the target pallet.
  bool carrying() const noexcept { return carrying_; }
  /// Arc length along the route reached so far (route task).
  double route_position() const noexcept { return route_s_; }
  /// Every colliding box of the current episode (the static ones, the pallets', then the
  /// variation's obstacle).
  const std::vector<Box>& obstacles() const noexcept { return obstacles_; }
  const StepInfo& info() const noexcept { return info_; }
  /// The episode's scene variation.
  const Variation& variation() const noexcept { return variation_; }

 private:
  void observe(const Observation& out);
  std::vector<Box> dynamic_boxes() const;
  void update_pallet_task(StepResult& r);

  ForkliftOptions options_;
  ForkliftLimits limits_;
  Warehouse warehouse_;
  Route route_;
  Variation variation_;
  Forklift forklift_;
  std::vector<Pallet> pallets_;
  std::vector<Box> obstacles_;
  int pallet_base_ = 0;  // index of the first pallet box in obstacles_
  int target_ = -1;
  bool carrying_ = false;
  Pose2 grip_;                      // the carried pallet in the forklift's frame
  Point2 start_, pick_;             // where the episode started, where the pallet was picked up
  double approach0_ = 1, carry0_ = 1;  // the distances the pallet task's progress is measured on
  double route_s_ = 0;
  bool started_ = false, ended_ = false;
  StepInfo info_;
  std::unique_ptr<Physics> physics_;
  std::unique_ptr<Renderer> renderer_;
};

}  // namespace mlr::sim
