// The scripted experts (see expert.h).
#include "mlr/sim/expert.h"

#include <algorithm>
#include <cmath>

namespace mlr::sim {
namespace {

// The pallet law's constants (docs/pallet-task.md, "the expert").
constexpr double kInsertHeight = 0.03;  // tine bottom while approaching and entering the pockets, m
constexpr double kCarryHeight = 0.3;    // m
constexpr double kForkTolerance = 0.002;
constexpr double kReach = 1.23;  // forklift centre to pallet centre with the forks fully in, m
// far leg: yaw-free
constexpr double kFar = 4.6;        // beyond this distance to the pallet's centre the yaw is not used, m
constexpr double kStandoff = 4.4;   // the standoff point W: this far due south of the pallet's centre, m
constexpr double kFarSpeed = 0.8;   // m/s
constexpr double kStopGain = 1.0;   // v <= kStopGain * distance to the target, 1/s
constexpr double kStopSpeed = 0.1;  // ... but not below, m/s
constexpr double kTurnAt = 1.2;     // |bearing| above this: turn on the spot, rad
constexpr double kFarTurn = 0.8;    // rad/s
// near leg: to the axis point Q, then onto the axis
constexpr double kViewAngle = 0.8;               // the drive to Q crosses the axis at most this steeply, rad
constexpr double kQFar = -2.6, kQNear = -1.7;    // Q's along (insertion frame), clamped, m
constexpr double kGoBearing = 0.3;               // |bearing to Q| above this: turn on the spot, rad
constexpr double kNearSpeed = 0.35;              // m/s
constexpr double kBearingGain = 2.0;             // 1/s
constexpr double kSpinMax = 0.6, kSpinMin = 0.08;  // on-the-spot turn rates near the pallet, rad/s
constexpr double kOnAxis = 0.08;                 // lateral tolerance of "on the axis", m
constexpr double kSpinRoom = -1.4;               // turning on the spot is clear of the pallet for along < this, m
constexpr double kSpinGain = 1.5;                // 1/s
// the funnel: creep in, or back out
constexpr double kMouth = -1.0;  // the tines' tips at the pocket mouth, m
constexpr double kEMouth = 0.05, kESlope = 0.15, kEMax = 0.35;
constexpr double kHMouth = 0.06, kHSlope = 0.10, kHMax = 0.30;
constexpr double kEGain = 2.5, kHGain = 3.0;  // heading target -atan(kEGain e); heading gain, 1/s
constexpr double kTight = -1.3;               // from here on (tines near or in the pockets): ...
constexpr double kHGainTight = 10.0;          // ... a stiffer heading gain,
constexpr double kEGainTight = 0.8;           // ... a target that keeps the tines' tips near the axis,
constexpr double kTip = 1.6;                  // ... and the tips' offset e + kTip sin h (centre to tips, m)
constexpr double kTipMouth = 0.05, kTipSlope = 0.3;  // within kTipMouth + kTipSlope (kMouth - along), m
constexpr double kCreepGain = 1.0, kCreepMin = 0.05, kCreepMax = 0.35;  // v = clip(-along + min, min, max)
constexpr double kBackRoom = -2.2;  // back out (rather than re-approach by Q) while along > this, m
constexpr double kBackSpeed = -0.2;
constexpr double kToward = 0.2;  // heading onto the axis more steeply than this: on the way to Q, rad
// lift, carry, set down
constexpr double kLiftAlong = -0.01, kLiftE = 0.05, kLiftH = 0.08;
constexpr double kCarrySpeed = 0.6, kCarryLookahead = 1.5, kDropMargin = 0.4;

double clamp1(double w) { return std::clamp(w, -1.0, 1.0); }

// an on-the-spot turn at |rate| within [kSpinMin, kSpinMax]
double spin(double rate) { return std::copysign(std::clamp(std::abs(rate), kSpinMin, kSpinMax), rate); }

// towards (tx, ty): on the spot where |bearing| > turn_at (at turn_rate), else driving
// and slowing to a stop there; bearing set to the bearing
Command go_to(const Pose2& f, double tx, double ty, double speed, double turn_rate, double turn_at, double& bearing) {
  const double distance = std::max(1e-6, std::hypot(tx - f.x, ty - f.y));
  bearing = wrap_angle(std::atan2(ty - f.y, tx - f.x) - f.yaw);
  Command c;
  if (std::abs(bearing) > turn_at) {
    c.angular_velocity = std::copysign(turn_rate, bearing);
    return c;
  }
  c.velocity = std::min(speed * std::clamp(1.0 - std::abs(bearing) / turn_at, 0.0, 1.0),
                        std::max(kStopSpeed, kStopGain * distance));
  c.angular_velocity = kBearingGain * bearing;
  return c;
}

}  // namespace

Command pure_pursuit(const Route& path, double s, const Pose2& pose, double speed, double lookahead) {
  const double remaining = path.length() - s;
  const Point2 target = path.at(s + lookahead);
  const double alpha = wrap_angle(std::atan2(target.y - pose.y, target.x - pose.x) - pose.yaw);
  const double distance = std::max(1e-6, std::hypot(target.x - pose.x, target.y - pose.y));
  // slow down in sharp turns and at the end
  double v = speed * std::clamp(1.0 - std::abs(alpha) / 1.2, 0.25, 1.0);
  v = std::min(v, std::max(0.15, 1.2 * remaining));
  Command c;
  c.velocity = v;
  c.angular_velocity = 2.0 * v * std::sin(alpha) / distance;
  if (std::abs(alpha) > 1.2) {  // facing away: turn on the spot first
    c.velocity = 0.0;
    c.angular_velocity = alpha > 0 ? 0.8 : -0.8;
  }
  return c;
}

Command Expert::act(const ForkliftEnv& env) const {
  return env.target_pallet() < 0 ? route(env) : pallet(env);
}

Command Expert::route(const ForkliftEnv& env) const {
  const Pose2& pose = env.forklift().pose;
  Command c = pure_pursuit(env.route(), env.route_position(), pose, options_.speed, options_.lookahead);
  c.fork = 0.0;
  return c;
}

// The pallet law: the first branch that applies. Frame: the pallet's axis d pointing
// away from the start zone, the insertion pose I = P - kReach d; along = (F - I).d, e
// the forklift's offset to the left of the axis, h its heading error.
Command Expert::pallet(const ForkliftEnv& env) const {
  const Forklift& f = env.forklift();
  const Pallet& p = env.pallets()[env.target_pallet()];
  if (env.carrying()) {
    const Zone& drop = env.warehouse().drop_zone();
    // C1: the pallet's centre well inside the drop zone: set it down
    if (p.pose.x >= drop.x0 + kDropMargin && p.pose.x <= drop.x1 - kDropMargin && p.pose.y >= drop.y0 + kDropMargin &&
        p.pose.y <= drop.y1 - kDropMargin) {
      return Command{0.0, 0.0, 0.0};
    }
    // C2: just picked up: lift to the carry height, standing still
    if (f.fork < kCarryHeight - kForkTolerance) return Command{0.0, 0.0, kCarryHeight};
    // C3: carry: pure pursuit of a carrot on the line x = the drop zone's centre, ahead
    const double tx = drop.cx(), ty = f.pose.y + kCarryLookahead;
    const double b = wrap_angle(std::atan2(ty - f.pose.y, tx - f.pose.x) - f.pose.yaw);
    const double v = kCarrySpeed * std::clamp(1.0 - std::abs(b) / 1.2, 0.25, 1.0);
    return Command{v, clamp1(2.0 * v * std::sin(b) / std::hypot(tx - f.pose.x, ty - f.pose.y)), kCarryHeight};
  }
  // A1: far from the pallet: the standoff point W due south of it, whatever its yaw
  if (std::hypot(p.pose.x - f.pose.x, p.pose.y - f.pose.y) > kFar) {
    double bearing = 0;
    Command c = go_to(f.pose, p.pose.x, p.pose.y - kStandoff, kFarSpeed, kFarTurn, kTurnAt, bearing);
    return Command{c.velocity, clamp1(c.angular_velocity), kInsertHeight};
  }
  const double d = std::sin(p.pose.yaw) > 0 ? p.pose.yaw : p.pose.yaw + kPi;  // the end facing south
  const double cx = std::cos(d), cy = std::sin(d);
  const double ix = p.pose.x - kReach * cx, iy = p.pose.y - kReach * cy;
  const double dx = f.pose.x - ix, dy = f.pose.y - iy;
  const double along = dx * cx + dy * cy, e = -dx * cy + dy * cx, h = wrap_angle(f.pose.yaw - d);
  const bool tight = along > kTight;
  const double target = -std::atan((tight ? kEGainTight : kEGain) * e);  // the creep's heading
  // A2: fully in and aligned: lift, keeping the tines square in the pockets
  if (along >= kLiftAlong && std::abs(e) < kLiftE && std::abs(h) < kLiftH) {
    return Command{0.0, clamp1(kHGainTight * (target - h)), kCarryHeight};
  }
  // A3: in the funnel that narrows to the pocket mouth, or the tips past it: creep in
  const double before_mouth = std::max(0.0, kMouth - along);
  const bool tips_in_line = !tight || std::abs(e + kTip * std::sin(h)) <= kTipMouth + kTipSlope * before_mouth;
  const bool in_funnel = std::abs(e) <= std::min(kEMax, kEMouth + kESlope * before_mouth) &&
                         std::abs(h - target) <= std::min(kHMax, kHMouth + kHSlope * before_mouth) && tips_in_line;
  if ((along > kMouth || in_funnel) && along < kLiftAlong) {
    const double v = std::clamp(kCreepGain * -along + kCreepMin, kCreepMin, kCreepMax);
    return Command{v, clamp1((tight ? kHGainTight : kHGain) * (target - h)), kInsertHeight};
  }
  // A4: on the axis, not facing along it, with room to turn: turn on the spot
  if (std::abs(e) < kOnAxis && along < kSpinRoom) return Command{0.0, spin(kSpinGain * (target - h)), kInsertHeight};
  // A5: near the pallet and outside the funnel: back out, steering so that e shrinks
  // (unless, with room to turn, the forklift is on its way onto the axis)
  const bool toward_axis = e * h < 0 && std::abs(h) > kToward;
  if (along > kSpinRoom || (along > kBackRoom && !toward_axis)) {
    const double w = tight ? kHGainTight * (target - h) : kHGain * (std::atan(kEGain * e) - h);
    return Command{kBackSpeed, clamp1(w), kInsertHeight};
  }
  // A6: off the axis: face the axis point Q and drive to it. Q is where a line from the
  // forklift at kViewAngle meets the axis (the pallet stays in view; a straight drive
  // keeps Q in place), clamped
  const double aq = std::clamp(along + std::abs(e) / std::tan(kViewAngle), kQFar, kQNear);
  double bearing = 0;
  Command c = go_to(f.pose, ix + aq * cx, iy + aq * cy, kNearSpeed, 0.0, kGoBearing, bearing);
  if (c.velocity == 0.0) c.angular_velocity = spin(kSpinGain * bearing);
  return Command{c.velocity, std::clamp(c.angular_velocity, -kSpinMax, kSpinMax), kInsertHeight};
}

}  // namespace mlr::sim
