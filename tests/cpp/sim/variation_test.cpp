// Scene variations: drawn from the seed alone, obstacles on the route and in the way,
// the rest out of it (the expert still succeeds), the light applied per channel, and
// bad kinds refused with the kinds named and the environment left as it was.
#include "mlr/sim/variation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "mlr/sim/expert.h"
#include "sim_test_env.h"
#include "mlr/sim/forklift_env.h"

namespace mlr::sim {
namespace {

using testing::blind;
using testing::Obs;

StepResult run_expert(ForkliftEnv& env, uint64_t seed, const std::string& variation, double* closest = nullptr) {
  Obs obs(env.options());
  env.reset(seed, obs.out(), variation);
  const Expert expert;
  StepResult r;
  if (closest) *closest = env.info().obstacle_gap;
  do {
    const Command c = expert.act(env);
    const float a[3] = {static_cast<float>(c.velocity), static_cast<float>(c.angular_velocity),
                        static_cast<float>(c.fork)};
    r = env.step(a, obs.out());
    if (closest) *closest = std::min(*closest, r.info.obstacle_gap);
  } while (!r.terminated && !r.truncated);
  return r;
}

const Route& hall_route() {
  static const Route route(Warehouse().route());
  return route;
}

TEST(Variation, UnknownKindsAndObstaclesWithoutARouteAreRefused) {
  try {
    Variation::draw("fog", 1, "route", hall_route());
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'fog'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("none, dim, bright, warm, pallets_moved, rack_shifted, box, person"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Variation::draw("box", 1, "pallet", hall_route()), std::invalid_argument);
  ForkliftOptions o = blind();
  o.variation = "Box";
  EXPECT_THROW(ForkliftEnv{o}, std::invalid_argument);
}

TEST(Variation, TheSameSeedGivesTheSameChangeAndSeedsDiffer) {
  for (const std::string& kind : Variation::kinds()) {
    const Variation a = Variation::draw(kind, 7, "route", hall_route());
    const Variation b = Variation::draw(kind, 7, "route", hall_route());
    EXPECT_EQ(a.kind, kind);
    EXPECT_EQ(a.light.r, b.light.r);
    EXPECT_EQ(a.light.b, b.light.b);
    EXPECT_EQ(a.left_rack_shift, b.left_rack_shift);
    EXPECT_EQ(a.obstacle_center.x, b.obstacle_center.x);
    EXPECT_EQ(a.obstacle_center.y, b.obstacle_center.y);
  }
  std::vector<double> along, gains, shifts;
  for (uint64_t seed = 0; seed < 50; ++seed) {
    along.push_back(Variation::draw("box", seed, "route", hall_route()).obstacle_center.y);
    gains.push_back(Variation::draw("dim", seed, "route", hall_route()).light.g);
    shifts.push_back(Variation::draw("rack_shifted", seed, "route", hall_route()).left_rack_shift);
  }
  for (const auto* values : {&along, &gains, &shifts}) {
    const auto [lo, hi] = std::minmax_element(values->begin(), values->end());
    EXPECT_GT(*hi - *lo, 0.1);
  }
  int negative = 0;
  for (double s : shifts) {
    EXPECT_GE(std::abs(s), 0.3);
    EXPECT_LE(std::abs(s), 0.6);
    negative += s < 0;
  }
  EXPECT_GT(negative, 10);
  EXPECT_LT(negative, 40);
}

TEST(Variation, ObstaclesStandOnTheRouteAwayFromItsEndsAndCorners) {
  const Route& route = hall_route();
  const auto& w = route.waypoints();
  for (const std::string kind : {"box", "person"}) {
    for (uint64_t seed = 0; seed < 200; ++seed) {
      const Variation v = Variation::draw(kind, seed, "route", route);
      ASSERT_TRUE(v.has_obstacle());
      EXPECT_LT(route.distance(v.obstacle_center.x, v.obstacle_center.y), 1e-9);
      for (const Point2& p : {w.front(), w.back()}) {
        EXPECT_GE(std::hypot(p.x - v.obstacle_center.x, p.y - v.obstacle_center.y), 4.99);
      }
      for (size_t i = 1; i + 1 < w.size(); ++i) {
        EXPECT_GE(std::hypot(w[i].x - v.obstacle_center.x, w[i].y - v.obstacle_center.y), 1.49);
      }
      EXPECT_GT(v.obstacle_radius, 0.2);
    }
  }
  EXPECT_FALSE(Variation::draw("none", 3, "route", route).has_obstacle());
  EXPECT_TRUE(std::isinf(Variation::draw("none", 3, "route", route).obstacle_gap({3, 2, 0}, 1.6)));
}

TEST(Variation, ItLeavesTheStartAndTheUnmovedPalletsAsTheSeedPlacesThem) {
  ForkliftEnv env(blind());
  Obs obs(env.options());
  env.reset(11, obs.out());
  const Pose2 start = env.forklift().pose;
  const std::vector<Pallet> pallets = env.pallets();
  for (const std::string& kind : Variation::kinds()) {
    env.reset(11, obs.out(), kind);
    EXPECT_EQ(env.variation().kind, kind);
    EXPECT_EQ(env.forklift().pose.x, start.x);
    EXPECT_EQ(env.forklift().pose.yaw, start.yaw);
    if (kind != "pallets_moved") {
      ASSERT_EQ(env.pallets().size(), pallets.size());
      for (size_t k = 0; k < pallets.size(); ++k) EXPECT_EQ(env.pallets()[k].pose.x, pallets[k].pose.x);
    }
    EXPECT_EQ(env.warehouse().left_rack_shift(), env.variation().left_rack_shift);
  }
  // a bad kind at reset: refused, and the episode so far untouched
  env.reset(11, obs.out(), "box");
  const StepInfo before = env.info();
  EXPECT_THROW(env.reset(12, obs.out(), "boxes"), std::invalid_argument);
  EXPECT_EQ(env.variation().kind, "box");
  EXPECT_EQ(env.forklift().pose.x, start.x);
  EXPECT_EQ(env.info().obstacle_gap, before.obstacle_gap);
}

TEST(Variation, AnObstacleOnTheRouteStopsTheBlindExpertWithACollisionAtIt) {
  ForkliftEnv env(blind());
  for (const std::string kind : {"box", "person"}) {
    for (uint64_t seed = 0; seed < 10; ++seed) {
      double closest = 0;
      const StepResult r = run_expert(env, seed, kind, &closest);
      EXPECT_TRUE(r.info.collision) << kind << " seed " << seed;
      // the obstacle's boxes come after the hall's and the pallets'
      EXPECT_GE(r.info.collided_with, static_cast<int>(env.obstacles().size() - env.variation().obstacle.size()));
      EXPECT_LT(closest, 0.4) << kind << " seed " << seed;
    }
  }
}

TEST(Variation, TheExpertStillSucceedsWhereNothingBlocksTheWay) {
  for (const std::string task : {"route", "pallet"}) {
    ForkliftEnv env(blind(task));
    for (const std::string kind : {"pallets_moved", "rack_shifted"}) {
      int successes = 0;
      for (uint64_t seed = 0; seed < 20; ++seed) successes += run_expert(env, seed, kind).info.is_success;
      EXPECT_GE(successes, 19) << task << " " << kind;
    }
  }
}

TEST(Variation, TheLightScalesEachChannelRoundedAndClipped) {
  Variation v;
  v.light = {0.5f, 1.0f, 1.5f};
  std::vector<uint8_t> rgb = {100, 100, 100, 255, 255, 255, 1, 0, 171};
  v.light_image(rgb.data(), 3);
  EXPECT_EQ(rgb, (std::vector<uint8_t>{50, 100, 150, 128, 255, 255, 1, 0, 255}));
  Variation none;
  std::vector<uint8_t> same = {1, 2, 3};
  none.light_image(same.data(), 1);
  EXPECT_EQ(same, (std::vector<uint8_t>{1, 2, 3}));
}

}  // namespace
}  // namespace mlr::sim

namespace mlr::sim {
namespace {

// The tour: laps of the hall's loop from the start, legs in the aisles and passages,
// drawn from the seed in both directions, driven by the expert until the time limit
// (its success), and an obstacle may stand on it too.
TEST(Tour, LapsOfTheLoopDrivenUntilTheTimeLimit) {
  ForkliftOptions o = blind("tour");
  o.time_limit = 150;
  ForkliftEnv env(o);
  int up_first = 0;
  for (uint64_t seed = 0; seed < 8; ++seed) {
    Obs obs(env.options());
    env.reset(seed, obs.out());
    const auto& w = env.route().waypoints();
    EXPECT_EQ(w.front().x, env.forklift().pose.x);
    EXPECT_GE(env.route().length(), 150.0 + 44.0);  // more than the time limit at 1 m/s
    for (size_t i = 1; i < w.size(); ++i) {
      const bool in_an_aisle = std::abs(w[i].x - 3.0) <= 0.6 || std::abs(w[i].x - 10.0) <= 0.6;
      const bool in_a_passage = std::abs(w[i].y - 2.2) <= 0.6 || std::abs(w[i].y - 17.5) <= 0.6;
      EXPECT_TRUE(in_an_aisle || in_a_passage) << "waypoint " << i << " (" << w[i].x << ", " << w[i].y << ")";
    }
    up_first += std::abs(w[1].x - 3.0) <= 0.6;
    const StepResult r = run_expert(env, seed, "");
    EXPECT_TRUE(r.info.is_success) << "seed " << seed;
    EXPECT_TRUE(r.truncated && !r.terminated);
    EXPECT_NEAR(r.info.time, 150.0, 1e-9);
    EXPECT_LT(r.info.route_distance, 0.5);
    // the same seed, the same tour
    std::vector<Point2> first = w;
    env.reset(seed, obs.out());
    ASSERT_EQ(env.route().waypoints().size(), first.size());
    EXPECT_EQ(env.route().waypoints()[3].x, first[3].x);
  }
  EXPECT_GT(up_first, 0);
  EXPECT_LT(up_first, 8);
  // an obstacle stands on the tour; the blind expert meets it
  const StepResult hit = run_expert(env, 2, "box");
  EXPECT_TRUE(hit.info.collision);
  EXPECT_FALSE(hit.info.is_success);
}

}  // namespace
}  // namespace mlr::sim
