// ForkliftEnv without a camera: kinematics against the unicycle's closed form, the
// infra-red rangers against analytic distances in the known hall, collisions ending
// the episode, options and actions refused with clear errors, determinism, and the
// experts' success rates.
#include "mlr/sim/forklift_env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "mlr/sim/expert.h"
#include "sim_test_env.h"
#include "mlr/sim/random.h"

namespace mlr::sim {
namespace {

using testing::blind;
using testing::Obs;

StepResult step(ForkliftEnv& env, Obs& obs, double v, double w, double fork = 0) {
  const float a[3] = {static_cast<float>(v), static_cast<float>(w), static_cast<float>(fork)};
  return env.step(a, obs.out());
}

TEST(ForkliftKinematics, StraightAndArcMatchTheClosedForm) {
  Forklift f;
  f.pose = {5, 5, 0.3};
  const ForkliftLimits limits;
  for (int k = 0; k < 50; ++k) f.advance({1.0, 0.0, 0.0}, 0.02, limits);
  EXPECT_NEAR(f.pose.x, 5 + std::cos(0.3), 1e-12);
  EXPECT_NEAR(f.pose.y, 5 + std::sin(0.3), 1e-12);
  // a quarter circle of radius v / w = 2 m
  f.pose = {5, 5, 0};
  for (int k = 0; k < 100; ++k) f.advance({1.0, 0.5, 0.0}, 0.01 * kPi, limits);
  EXPECT_NEAR(f.pose.x, 5 + 2 * std::sin(kPi / 2), 1e-9);
  EXPECT_NEAR(f.pose.y, 5 + 2 * (1 - std::cos(kPi / 2)), 1e-9);
  EXPECT_NEAR(f.pose.yaw, kPi / 2, 1e-12);
  // the fork moves at its speed towards the target, and stops there
  f.fork = 0;
  f.advance({0, 0, 1.0}, 1.0, limits);
  EXPECT_NEAR(f.fork, 0.3, 1e-12);
  for (int k = 0; k < 10; ++k) f.advance({0, 0, 1.0}, 1.0, limits);
  EXPECT_DOUBLE_EQ(f.fork, 1.0);
}

TEST(ForkliftKinematics, CommandsAreClippedToTheLimits) {
  const ForkliftLimits l;
  const Command c = l.clip({9, -9, 9});
  EXPECT_EQ(c.velocity, 1.5);
  EXPECT_EQ(c.angular_velocity, -1.0);
  EXPECT_EQ(c.fork, 1.5);
  EXPECT_EQ(l.clip({-9, 9, -1}).velocity, -0.5);
  EXPECT_EQ(l.clip({-9, 9, -1}).fork, 0.0);
}

TEST(ForkliftSensors, FacingAWallTwoMetresAwayReadsTwo) {
  // the west wall's inner face is at x = 0.2; the front sensor sits 0.6 m ahead of
  // the centre
  ForkliftEnv env(blind());
  Obs obs(env.options());
  env.reset(0, obs.out());
  env.place({0.2 + 2.0 + 0.6, 10.0, kPi}, 0.0, obs.out());
  EXPECT_NEAR(obs.ir[0], 2.0, 0.01);
  // turned by 30 degrees the same sensor reads 2.0 / cos(30 degrees)
  env.place({0.2 + 2.0 + 0.6 * std::cos(kPi / 6), 10.0, kPi - kPi / 6}, 0.0, obs.out());
  EXPECT_NEAR(obs.ir[0], 2.0 / std::cos(kPi / 6), 0.01);
  // nothing within range reads the range; a wall closer than the minimum reads it
  env.place({10.0, 17.5, 0.0}, 0.0, obs.out());
  EXPECT_NEAR(obs.ir[3], 20.0 - 0.2 - 17.5 - 0.4, 0.01);  // left: the north wall, 1.9 m
  env.place({0.2 + 0.4 + 0.02, 10.0, kPi / 2}, 0.0, obs.out());  // along the west wall, 2 cm off it
  EXPECT_EQ(obs.ir[3], static_cast<float>(Forklift::kIrMin));
  env.place({10.0, 10.0, kPi / 2}, 0.0, obs.out());
  EXPECT_EQ(obs.ir[0], static_cast<float>(Forklift::kIrRange));  // 9.2 m of open aisle ahead
  // a pose inside a wall is refused
  EXPECT_THROW(env.place({0.1, 10.0, 0.0}, 0.0, obs.out()), std::invalid_argument);
}

TEST(ForkliftSensors, AtTheStartTheRearSensorSeesTheSouthWall) {
  ForkliftEnv env(blind());
  Obs obs(env.options());
  for (uint64_t seed : {0, 1, 2, 3}) {
    env.reset(seed, obs.out());
    const Pose2 p = env.forklift().pose;
    // the rear sensor sits 0.6 m behind the centre, looking back; the south wall's
    // inner face is y = 0.2
    const double sy = p.y - 0.6 * std::sin(p.yaw);
    const double expected = (sy - 0.2) / std::abs(std::sin(p.yaw));
    EXPECT_NEAR(obs.ir[4], expected, 0.01) << "seed " << seed;
    // the sensors are within their range
    for (float d : obs.ir) {
      EXPECT_GE(d, Forklift::kIrMin);
      EXPECT_LE(d, Forklift::kIrRange);
    }
  }
}


TEST(ForkliftEnv, DrivingIntoAWallIsACollisionThatEndsTheEpisode) {
  ForkliftEnv env(blind());
  Obs obs(env.options());
  env.reset(1, obs.out());
  // straight down: the south wall is behind the start
  StepResult r;
  for (int k = 0; k < 100; ++k) {
    r = step(env, obs, -0.5, 0.0);
    if (r.terminated) break;
  }
  EXPECT_TRUE(r.terminated);
  EXPECT_TRUE(r.info.collision);
  EXPECT_FALSE(r.info.is_success);
  EXPECT_EQ(r.info.collided_with, 0);  // the south wall is obstacle 0
  EXPECT_LT(r.reward, -9);
  // the forklift stopped where it was before the overlap: the wall face at y = 0.2
  // is not crossed by the body's rear corners
  const Pose2 p = env.forklift().pose;
  const double c = std::cos(p.yaw), s = std::sin(p.yaw);
  for (double side : {-0.4, 0.4}) EXPECT_GT(p.y - 0.6 * s + side * c, 0.2 - 0.002);
  EXPECT_THROW(step(env, obs, 0, 0), std::logic_error);
}

TEST(ForkliftEnv, BadOptionsAndActionsSayWhatWasExpected) {
  auto bad = [](ForkliftOptions o, const std::string& message) {
    try {
      ForkliftEnv env(o);
      ADD_FAILURE() << "accepted options that should fail with " << message;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  };
  ForkliftOptions o = blind();
  o.task = "fly";
  bad(o, "unknown task 'fly'");
  o = blind();
  o.width = 3;
  bad(o, "16 to 4096 pixels");
  o = blind();
  o.physics_hz = 15;
  bad(o, "whole multiple of control_hz");
  o = blind();
  o.pallets = 9;
  bad(o, "0 to 6 pallets");
  o = blind();
  o.gl_backend = "vulkan";
  bad(o, "unknown gl_backend 'vulkan'");

  ForkliftEnv env(blind());
  Obs obs(env.options());
  const float a[3] = {0, 0, 0};
  EXPECT_THROW(env.step(a, obs.out()), std::logic_error);  // before reset
  env.reset(0, obs.out());
  const float nan[3] = {0, std::nanf(""), 0};
  try {
    env.step(nan, obs.out());
    ADD_FAILURE() << "a NaN action was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at position 1"), std::string::npos) << e.what();
  }
  // the refused action changed nothing
  EXPECT_EQ(env.info().steps, 0);
}

TEST(ForkliftEnv, SameSeedAndActionsGiveTheSameEpisode) {
  auto run = [](uint64_t seed) {
    ForkliftEnv env(blind());
    Obs obs(env.options());
    env.reset(seed, obs.out());
    std::vector<float> trace;
    for (int k = 0; k < 300; ++k) {
      const StepResult r = step(env, obs, 0.8, 0.3 * std::sin(0.05 * k), 0.5);
      trace.insert(trace.end(), obs.ir, obs.ir + 8);
      trace.insert(trace.end(), obs.pose, obs.pose + 3);
      trace.push_back(obs.fork[0]);
      trace.push_back(static_cast<float>(r.reward));
      if (r.terminated || r.truncated) break;
    }
    return trace;
  };
  const std::vector<float> a = run(7), b = run(7), c = run(8);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
  EXPECT_NE(a, c);
}

TEST(ForkliftEnv, StartPosesAndPalletsStayInTheirDocumentedRanges) {
  const Warehouse w;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    const Pose2 p = w.start_pose(seed);
    EXPECT_TRUE(w.start_zone().contains(p.x, p.y));
    EXPECT_LE(std::abs(p.yaw - kPi / 2), 0.3 + 1e-12);
    const auto pallets = w.place_pallets(seed, 3);
    ASSERT_EQ(pallets.size(), 3u);
    for (size_t i = 0; i < pallets.size(); ++i) {
      EXPECT_TRUE(w.pallet_zone().contains(pallets[i].pose.x, pallets[i].pose.y));
      for (size_t j = 0; j < i; ++j) {
        EXPECT_GE(std::hypot(pallets[i].pose.x - pallets[j].pose.x, pallets[i].pose.y - pallets[j].pose.y), 2.5);
      }
    }
  }
}

// Runs the expert for an episode; returns the last step's result.
StepResult run_expert(ForkliftEnv& env, uint64_t seed) {
  Obs obs(env.options());
  env.reset(seed, obs.out());
  Expert expert;
  StepResult r;
  do {
    const Command c = expert.act(env);
    r = step(env, obs, c.velocity, c.angular_velocity, c.fork);
  } while (!r.terminated && !r.truncated);
  return r;
}

TEST(ForkliftExpert, DrivesTheRouteOnAtLeast98OfAHundredSeeds) {
  ForkliftEnv env(blind());
  int successes = 0;
  std::string failures;
  for (uint64_t seed = 0; seed < 100; ++seed) {
    const StepResult r = run_expert(env, seed);
    if (r.info.is_success) {
      ++successes;
      EXPECT_LT(r.info.time, env.options().time_limit);
    } else {
      failures += " " + std::to_string(seed) + (r.info.collision ? "(collision)" : "(time)");
    }
  }
  EXPECT_GE(successes, 98) << "failed seeds:" << failures;
}

TEST(ForkliftExpert, CarriesThePalletToTheDropZoneOnAtLeast95OfAHundredSeeds) {
  ForkliftEnv env(blind("pallet"));
  int successes = 0;
  std::string failures;
  for (uint64_t seed = 0; seed < 100; ++seed) {
    const StepResult r = run_expert(env, seed);
    if (r.info.is_success) {
      ++successes;
      EXPECT_EQ(r.info.stage, 4);
      EXPECT_TRUE(env.warehouse().drop_zone().contains(env.pallets()[0].pose.x, env.pallets()[0].pose.y));
    } else {
      failures += " " + std::to_string(seed) + "(stage " + std::to_string(r.info.stage) +
                  (r.info.collision ? ", collision)" : ", time)");
    }
  }
  EXPECT_GE(successes, 95) << "failed seeds:" << failures;
}

// The pallet law labels states, not a plan: with every executed command perturbed
// (uniform noise of std 0.05 m/s and 0.15 rad/s) it still succeeds nearly always, and
// it recovers from a 1 s swerve at the start of the insertion.
TEST(ForkliftExpert, PalletLawRecoversFromNoiseAndDisturbances) {
  ForkliftEnv env(blind("pallet"));
  const Expert expert;
  const double half_v = 0.05 * std::sqrt(3.0), half_w = 0.15 * std::sqrt(3.0);
  int noisy = 0, swerved = 0;
  std::string failures;
  for (uint64_t seed = 0; seed < 100; ++seed) {
    Obs obs(env.options());
    env.reset(seed, obs.out());
    Random rng(seed);
    StepResult r;
    do {
      const Command c = expert.act(env);
      r = step(env, obs, c.velocity + rng.uniform(-half_v, half_v), c.angular_velocity + rng.uniform(-half_w, half_w),
               c.fork);
    } while (!r.terminated && !r.truncated);
    noisy += r.info.is_success;
    if (!r.info.is_success) failures += " " + std::to_string(seed);
  }
  EXPECT_GE(noisy, 85) << "failed seeds under noise:" << failures;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    Obs obs(env.options());
    env.reset(seed, obs.out());
    int swerve = -1;  // steps of the swerve done; it starts 3 m from the pallet's centre
    StepResult r;
    do {
      Command c = expert.act(env);
      const Pose2& f = env.forklift().pose;
      const Pose2& p = env.pallets()[0].pose;
      if (swerve < 0 && std::hypot(p.x - f.x, p.y - f.y) < 3.0) swerve = 0;
      if (swerve >= 0 && swerve < 10) {
        c.angular_velocity = seed % 2 ? 0.4 : -0.4;
        ++swerve;
      }
      r = step(env, obs, c.velocity, c.angular_velocity, c.fork);
    } while (!r.terminated && !r.truncated);
    EXPECT_EQ(swerve, 10) << "seed " << seed;
    swerved += r.info.is_success;
  }
  EXPECT_GE(swerved, 18);
}

}  // namespace
}  // namespace mlr::sim
