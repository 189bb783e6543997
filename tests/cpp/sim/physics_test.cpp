// Tests the collision world (physics.h): ray distances against analytic values and a
// brute-force oracle, collisions with touching allowed, and move/enable/index errors.
#include "mlr/sim/physics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "../test_data.h"

namespace mlr::sim {
namespace {

using mlr::testing::Rng;
using mlr::testing::throws_with;

constexpr double kExactM = 1e-9;  // the ray distances are computed in double

Box box(double cx, double cy, double cz, double hx, double hy, double hz, double yaw = 0) {
  Box b;
  b.cx = cx, b.cy = cy, b.cz = cz;
  b.hx = hx, b.hy = hy, b.hz = hz;
  b.yaw = yaw;
  return b;
}

Box marking(double cx, double cy, double hx, double hy) {
  Box b = box(cx, cy, 0.0005, hx, hy, 0.0005);
  b.collides = false;
  return b;
}

// a wall 1 m thick whose near face is the plane x = near_x
Box wall_at_x(double near_x, double half_width = 5) { return box(near_x + 0.5, 0, 1, 0.5, half_width, 1); }

Vec3 along(double yaw, double pitch = 0) {
  return {std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch)};
}

// a point given in the frame of `pose` (x ahead, y left), in the world frame
Vec3 in_world(const Pose2& pose, double x, double y, double z) {
  return {pose.x + std::cos(pose.yaw) * x - std::sin(pose.yaw) * y,
          pose.y + std::sin(pose.yaw) * x + std::cos(pose.yaw) * y, z};
}

// the oracle for rays: the nearest point on any of the six face rectangles of any
// colliding box, found plane by plane (a different route from the slab test)
double brute_force_ray(const std::vector<Box>& boxes, const Vec3& o, const Vec3& d, double max_range) {
  double nearest = max_range;
  for (const Box& b : boxes) {
    if (!b.collides) continue;
    const double c = std::cos(b.yaw), s = std::sin(b.yaw);
    const double lo[3] = {c * (o.x - b.cx) + s * (o.y - b.cy), -s * (o.x - b.cx) + c * (o.y - b.cy),
                          o.z - b.cz};
    const double ld[3] = {c * d.x + s * d.y, -s * d.x + c * d.y, d.z};
    const double h[3] = {b.hx, b.hy, b.hz};
    if (std::abs(lo[0]) <= h[0] && std::abs(lo[1]) <= h[1] && std::abs(lo[2]) <= h[2]) return 0;
    for (int axis = 0; axis < 3; ++axis) {
      for (double side : {-1.0, 1.0}) {
        if (ld[axis] == 0) continue;
        const double t = (side * h[axis] - lo[axis]) / ld[axis];
        if (t < 0 || t >= nearest) continue;
        bool inside = true;
        for (int other = 0; other < 3; ++other) {
          if (other != axis && std::abs(lo[other] + t * ld[other]) > h[other] + 1e-12) inside = false;
        }
        if (inside) nearest = t;
      }
    }
  }
  return nearest;
}

// the oracle for collisions: how deep two yawed boxes overlap, the smallest overlap
// over the separating axes (both boxes' horizontal face normals and the vertical);
// negative if they are apart
double penetration_depth(const Box& a, const Box& b) {
  const double dx = b.cx - a.cx, dy = b.cy - a.cy;
  double depth = a.hz + b.hz - std::abs(b.cz - a.cz);
  for (const Box* owner : {&a, &b}) {
    for (double angle : {owner->yaw, owner->yaw + M_PI / 2}) {
      const double ux = std::cos(angle), uy = std::sin(angle);
      auto radius = [&](const Box& x) {
        return x.hx * std::abs(std::cos(x.yaw) * ux + std::sin(x.yaw) * uy) +
               x.hy * std::abs(-std::sin(x.yaw) * ux + std::cos(x.yaw) * uy);
      };
      depth = std::min(depth, radius(a) + radius(b) - std::abs(dx * ux + dy * uy));
    }
  }
  return depth;
}

Box placed(const Box& part, const Pose2& pose) {
  const Vec3 centre = in_world(pose, part.cx, part.cy, part.cz);
  Box b = part;
  b.cx = centre.x, b.cy = centre.y, b.yaw = pose.yaw + part.yaw;
  return b;
}

std::vector<Box> random_warehouse(Rng& rng, int count) {
  std::vector<Box> boxes;
  for (int i = 0; i < count; ++i) {
    const double hz = rng.uniform(0.05, 1.5);
    Box b = box(rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(0, 0.5) + hz, rng.uniform(0.02, 1.5),
                rng.uniform(0.02, 1.5), hz, rng.uniform(-M_PI, M_PI));
    b.collides = i % 10 != 3;  // a few floor markings among them
    boxes.push_back(b);
  }
  return boxes;
}

// the forklift of the tests: a body 1.2 x 0.8 m and two forks reaching 0.9 m ahead of
// it, their bottoms at `fork_height_m`
std::vector<Box> forklift(double fork_height_m) {
  return {box(0, 0, 1.0, 0.6, 0.4, 1.0), box(1.05, 0.25, fork_height_m + 0.02, 0.45, 0.05, 0.02),
          box(1.05, -0.25, fork_height_m + 0.02, 0.45, 0.05, 0.02)};
}

TEST(PhysicsRay, ReadsTheNearFaceOfAWallAhead) {
  Physics physics({wall_at_x(2.0)});
  EXPECT_EQ(physics.size(), 1);
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 2.0, kExactM);
  // from anywhere on the floor in front of it, and at any height it covers
  EXPECT_NEAR(physics.ray({-7.25, 3.5, 1.9}, {1, 0, 0}, 30), 9.25, kExactM);
}

TEST(PhysicsRay, ReadsDistanceOverCosineAtAnAngle) {
  Physics physics({wall_at_x(2.0, 50)});
  for (double angle = -1.4; angle <= 1.4; angle += 0.05) {
    EXPECT_NEAR(physics.ray({0, 0, 0.5}, along(angle), 100), 2.0 / std::cos(angle), kExactM)
        << "angle " << angle;
  }
  // looking down at the floor in front of it: the ray meets the wall's top face
  EXPECT_NEAR(physics.ray({2.5, 0, 3}, {0, 0, -1}, 10), 1.0, kExactM);
}

TEST(PhysicsRay, ReadsYawedBoxes) {
  // a box turned by theta, its near face (half extent 0.3 along its own x) 4 m away
  // along the direction theta
  for (double theta : {0.3, -1.1, 2.5}) {
    Physics physics({box(4.3 * std::cos(theta), 4.3 * std::sin(theta), 1, 0.3, 2, 1, theta)});
    EXPECT_NEAR(physics.ray({0, 0, 1}, along(theta), 30), 4.0, kExactM) << "theta " << theta;
    EXPECT_NEAR(physics.ray({0, 0, 1}, along(theta + 0.2), 30), 4.0 / std::cos(0.2), kExactM)
        << "theta " << theta;
  }
  // a square turned by 45 degrees shows a corner: sqrt(2) * 0.5 nearer than its centre
  Physics diamond({box(3, 0, 1, 0.5, 0.5, 1, M_PI / 4)});
  EXPECT_NEAR(diamond.ray({0, 0, 1}, {1, 0, 0}, 30), 3 - 0.5 * std::sqrt(2.0), kExactM);
}

TEST(PhysicsRay, ReturnsMaxRangeWhenNothingIsHit) {
  Physics physics({wall_at_x(2.0), box(0, 0, 0.1, 10, 10, 0.1)});
  EXPECT_EQ(physics.ray({0, 0, 0.5}, {-1, 0, 0}, 30), 30.0);           // away from the wall
  EXPECT_EQ(physics.ray({0, 0, 2.5}, {1, 0, 0}, 30), 30.0);            // over it
  EXPECT_EQ(physics.ray({0, 0, 0.5}, {1, 0, 0}, 1.5), 1.5);            // short of it
  EXPECT_EQ(physics.ray({0, 0, 0.5}, {0, 1, 0}, 8), 8.0);              // along it
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {0, 0, -1}, 8), 0.3, kExactM);  // the slab under it
  Physics empty({});
  EXPECT_EQ(empty.ray({0, 0, 0.5}, {1, 0, 0}, 12), 12.0);
}

TEST(PhysicsRay, IsBlockedAtOnceInsideABoxAndNormalisesTheDirection) {
  Physics physics({wall_at_x(2.0)});
  EXPECT_EQ(physics.ray({2.5, 0, 1}, {1, 0, 0}, 30), 0.0);
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {3, 0, 0}, 30), 2.0, kExactM);
}

TEST(PhysicsRay, AgreesWithABruteForceOracleInAWarehouse) {
  Rng rng(7);
  const std::vector<Box> boxes = random_warehouse(rng, 300);
  Physics physics(boxes);
  int hits = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 origin{rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(0.05, 2.5)};
    const Vec3 direction = along(rng.uniform(-M_PI, M_PI), rng.uniform(-0.3, 0.3));
    const double expected = brute_force_ray(boxes, origin, direction, 20);
    hits += expected < 20;
    ASSERT_NEAR(physics.ray(origin, direction, 20), expected, 1e-9) << "trial " << trial;
  }
  EXPECT_GT(hits, 1500);  // the test means something
}

TEST(PhysicsCollides, TouchingIsNotACollisionTwoMillimetresIs) {
  // index 0 is a floor marking (not in the world), index 2 the wall at x = 2
  Physics physics({marking(0, 0, 5, 5), box(-10, 0, 1, 0.5, 0.5, 1), wall_at_x(2.0)});
  const std::vector<Box> body = {box(0, 0, 0.5, 0.6, 0.4, 0.5)};
  int which = 7;
  EXPECT_FALSE(physics.collides(body, {1.4, 0, 0}, 1e-3, &which));  // front face on x = 2
  EXPECT_EQ(which, -1);
  EXPECT_FALSE(physics.collides(body, {1.4005, 0, 0}, 1e-3, &which));  // within tolerance
  EXPECT_TRUE(physics.collides(body, {1.402, 0, 0}, 1e-3, &which));
  EXPECT_EQ(which, 2);
  EXPECT_TRUE(physics.collides(body, {1.402, 0, 0}));
  // the body straddling the marking does not collide with it
  EXPECT_FALSE(physics.collides(body, {0, 0, 0}, 1e-3, &which));
  EXPECT_FALSE(physics.collides({}, {2.5, 0, 0}, 1e-3, &which));
  EXPECT_EQ(which, -1);
}

TEST(PhysicsCollides, ReportsTheLowestIndexHit) {
  Physics physics({box(5, 5, 1, 1, 1, 1), wall_at_x(2.0), box(1.9, 0, 1, 0.2, 0.2, 1), wall_at_x(2.0)});
  int which = -1;
  EXPECT_TRUE(physics.collides({box(0, 0, 0.5, 0.6, 0.4, 0.5)}, {1.45, 0, 0}, 1e-3, &which));
  EXPECT_EQ(which, 1);
}

TEST(PhysicsCollides, YawedCornersAreExact) {
  // a corner of a body turned by yaw reaches 0.6 cos(yaw) + 0.4 sin(yaw) ahead of its
  // centre; margins must not round it off
  Physics physics({wall_at_x(2.0)});
  const std::vector<Box> body = {box(0, 0, 0.5, 0.6, 0.4, 0.5)};
  for (double yaw : {0.2, M_PI / 4, 1.2, -0.7}) {
    const double reach = 0.6 * std::cos(yaw) + 0.4 * std::abs(std::sin(yaw));
    EXPECT_FALSE(physics.collides(body, {2.0 - reach, 0.3, yaw})) << "yaw " << yaw;
    EXPECT_FALSE(physics.collides(body, {2.0 - reach + 0.0008, 0.3, yaw})) << "yaw " << yaw;
    EXPECT_TRUE(physics.collides(body, {2.0 - reach + 0.0015, 0.3, yaw})) << "yaw " << yaw;
  }
}

TEST(PhysicsCollides, ForksPassUnderAShelfUntilRaisedIntoIt) {
  for (const Pose2 pose : {Pose2{0, 0, 0}, Pose2{3.5, -2, 0.7}, Pose2{-1, 4, -2.6}}) {
    // a shelf board 4 cm thick, its bottom 0.5 m over the floor, its near edge 0.3 m
    // ahead of the body (the forks reach 0.9 m ahead), turned with the forklift
    const Vec3 centre = in_world(pose, 0.6 + 0.3 + 0.5, 0, 0.52);
    Physics physics({box(centre.x, centre.y, centre.z, 0.5, 1, 0.02, pose.yaw)});
    int which = -1;
    EXPECT_FALSE(physics.collides(forklift(0.1), pose, 1e-3, &which));
    EXPECT_FALSE(physics.collides(forklift(0.46), pose, 1e-3, &which));  // fork tops touch the board
    EXPECT_TRUE(physics.collides(forklift(0.5), pose, 1e-3, &which));
    EXPECT_EQ(which, 0);
    // the board over the body height is clear of it too, but the body hits a board
    // lower than its top
    EXPECT_FALSE(physics.collides(forklift(0.6), pose));
    EXPECT_TRUE(physics.collides(
        forklift(0.46), {pose.x + 0.4 * std::cos(pose.yaw), pose.y + 0.4 * std::sin(pose.yaw), pose.yaw}));
  }
}

TEST(PhysicsCollides, ThinBoardsAreExact) {
  // half a centimetre thick, far below Bullet's default margin of 4 cm
  Physics physics({box(1, 0, 1.0, 1, 1, 0.005)});
  EXPECT_FALSE(physics.collides({box(0, 0, 0.5, 0.5, 0.5, 0.495)}, {1, 0, 0}));
  EXPECT_TRUE(physics.collides({box(0, 0, 0.5, 0.5, 0.5, 0.4975)}, {1, 0, 0}, 1e-3));
  EXPECT_NEAR(physics.ray({1, 0, 0.2}, {0, 0, 1}, 5), 0.795, kExactM);
}

TEST(PhysicsCollides, AgreesWithABruteForceOracleInAWarehouse) {
  Rng rng(11);
  const std::vector<Box> boxes = random_warehouse(rng, 300);
  Physics physics(boxes);
  const std::vector<Box> parts = forklift(0.3);
  int collisions = 0, compared = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Pose2 pose{rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(-M_PI, M_PI)};
    const double tolerance = 1e-3;
    // the deepest overlap of any part with each box; the first box past the tolerance
    int expected = -1;
    bool near_the_tolerance = false;
    for (size_t i = 0; i < boxes.size() && expected < 0; ++i) {
      if (!boxes[i].collides) continue;
      double deepest = -1;
      for (const Box& part : parts)
        deepest = std::max(deepest, penetration_depth(placed(part, pose), boxes[i]));
      if (std::abs(deepest - tolerance) < 1e-5) near_the_tolerance = true;  // float's to say
      if (deepest > tolerance) expected = static_cast<int>(i);
    }
    if (near_the_tolerance) continue;
    int which = -2;
    ++compared;
    collisions += expected >= 0;
    ASSERT_EQ(physics.collides(parts, pose, tolerance, &which), expected >= 0) << "trial " << trial;
    ASSERT_EQ(which, expected) << "trial " << trial;
  }
  EXPECT_GT(compared, 2900);
  EXPECT_GT(collisions, 300);
  EXPECT_LT(collisions, compared - 300);
}

TEST(PhysicsMove, MovesAndResizesAnObstacle) {
  Physics physics({wall_at_x(2.0), wall_at_x(6.0)});
  physics.move(0, wall_at_x(3.0));
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 3.0, kExactM);
  EXPECT_FALSE(physics.collides({box(0, 0, 0.5, 0.6, 0.4, 0.5)}, {1.9, 0, 0}));
  // a pallet carried: same centre, longer
  physics.move(0, box(3.5, 0, 1, 1.25, 5, 1));
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 2.25, kExactM);
  int which = -1;
  EXPECT_TRUE(physics.collides({box(0, 0, 0.5, 0.6, 0.4, 0.5)}, {1.9, 0, 0}, 1e-3, &which));
  EXPECT_EQ(which, 0);
  // taken out of collisions by its new description, then back in
  Box ghost = wall_at_x(1.0);
  ghost.collides = false;
  physics.move(0, ghost);
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 6.0, kExactM);
  physics.move(0, wall_at_x(4.0));
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 4.0, kExactM);
}

TEST(PhysicsMove, BringsANonCollidingBoxIntoTheWorld) {
  Physics physics({marking(2.5, 0, 0.5, 0.5)});
  EXPECT_EQ(physics.ray({0, 0, 0.0005}, {1, 0, 0}, 30), 30.0);
  physics.move(0, wall_at_x(2.0));
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 2.0, kExactM);
}

TEST(PhysicsSetEnabled, TakesAnObstacleOutAndBack) {
  Physics physics({wall_at_x(2.0), wall_at_x(6.0)});
  const std::vector<Box> body = {box(0, 0, 0.5, 0.6, 0.4, 0.5)};
  physics.set_enabled(0, false);
  physics.set_enabled(0, false);  // twice is fine
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 6.0, kExactM);
  EXPECT_FALSE(physics.collides(body, {2.5, 0, 0}));
  physics.set_enabled(0, true);
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 2.0, kExactM);
  EXPECT_TRUE(physics.collides(body, {2.5, 0, 0}));
  // a disabled obstacle that is moved stays disabled
  physics.set_enabled(0, false);
  physics.move(0, wall_at_x(1.0));
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 6.0, kExactM);
  physics.set_enabled(0, true);
  EXPECT_NEAR(physics.ray({0, 0, 0.5}, {1, 0, 0}, 30), 1.0, kExactM);
}

TEST(PhysicsIndex, OutOfRangeNamesTheIndexAndTheSize) {
  Physics physics({wall_at_x(2.0), marking(0, 0, 1, 1)});
  EXPECT_EQ(physics.size(), 2);
  physics.move(1, marking(1, 1, 1, 1));  // a non-colliding box has an index too
  physics.set_enabled(1, false);
  EXPECT_TRUE(
      throws_with<std::out_of_range>([&] { physics.move(2, wall_at_x(1)); }, "index 2 out of range for 2"));
  EXPECT_TRUE(
      throws_with<std::out_of_range>([&] { physics.move(-1, wall_at_x(1)); }, "index -1 out of range"));
  EXPECT_TRUE(
      throws_with<std::out_of_range>([&] { physics.set_enabled(5, true); }, "index 5 out of range for 2"));
}

TEST(PhysicsArguments, BadValuesSayWhatWasExpected) {
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Physics({wall_at_x(1), box(0, 0, 0, 1, 0, 1)}); },
                                                 "obstacle 1 has half extents (1, 0, 1), expected each > 0"));
  Box nowhere = wall_at_x(1);
  nowhere.cx = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { Physics({nowhere}); }, "not finite"));
  Box flat_marking = marking(0, 0, 1, 1);
  flat_marking.hz = 0;
  EXPECT_NO_THROW(Physics({flat_marking}));  // not in the world, so anything goes

  Physics physics({wall_at_x(2.0)});
  const std::vector<Box> body = {box(0, 0, 0.5, 0.6, 0.4, 0.5)};
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { physics.collides(body, {0, 0, 0}, -1e-3); },
                                                 "expected a tolerance >= 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { physics.collides({box(0, 0, 0.5, -0.6, 0.4, 0.5)}, {0, 0, 0}); }, "part 0 has half extents"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { physics.ray({0, 0, 0}, {0, 0, 0}, 10); },
                                                 "expected a unit direction"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { physics.ray({0, 0, 0}, {1, 0, 0}, -1); },
                                                 "expected a max_range >= 0"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { physics.move(0, box(0, 0, 0, 1, 1, -1)); },
                                                 "obstacle 0 has half extents"));
}

TEST(PhysicsDeterminism, SameBoxesGiveBitIdenticalAnswers) {
  Rng rng(3);
  const std::vector<Box> boxes = random_warehouse(rng, 300);
  Physics first(boxes), second(boxes);
  // a world that went through moves and toggles back to the same boxes answers alike
  Physics shuffled(boxes);
  for (int i = 0; i < 300; i += 7) {
    shuffled.move(i, box(0, 0, 1, 2, 2, 1));
    shuffled.set_enabled(i, false);
  }
  for (int i = 0; i < 300; i += 7) {
    shuffled.move(i, boxes[i]);
    shuffled.set_enabled(i, true);
  }
  const std::vector<Box> parts = forklift(0.3);
  for (int trial = 0; trial < 1000; ++trial) {
    const Vec3 origin{rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(0.05, 2.5)};
    const Vec3 direction = along(rng.uniform(-M_PI, M_PI), rng.uniform(-0.3, 0.3));
    const double distance = first.ray(origin, direction, 20);
    ASSERT_EQ(second.ray(origin, direction, 20), distance);
    ASSERT_EQ(shuffled.ray(origin, direction, 20), distance);
    const Pose2 pose{rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(-M_PI, M_PI)};
    int a = -2, b = -2, c = -2;
    const bool hit = first.collides(parts, pose, 1e-3, &a);
    ASSERT_EQ(second.collides(parts, pose, 1e-3, &b), hit);
    ASSERT_EQ(shuffled.collides(parts, pose, 1e-3, &c), hit);
    ASSERT_EQ(a, b);
    ASSERT_EQ(a, c);
  }
}

TEST(PhysicsMoveSemantics, AMovedWorldAnswersAsBefore) {
  Physics physics({wall_at_x(2.0)});
  Physics moved(std::move(physics));
  EXPECT_NEAR(moved.ray({0, 0, 0.5}, {1, 0, 0}, 30), 2.0, kExactM);
  Physics assigned({});
  assigned = std::move(moved);
  EXPECT_EQ(assigned.size(), 1);
  EXPECT_TRUE(assigned.collides({box(0, 0, 0.5, 0.6, 0.4, 0.5)}, {1.5, 0, 0}));
}

}  // namespace
}  // namespace mlr::sim
