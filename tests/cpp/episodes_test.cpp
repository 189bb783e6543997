// Tests the closed loop's statistics (episodes.h): intervals, quantiles, and what a
// summary counts when an environment reports no success, collision or route.
#include "mlr/episodes.h"

#include <gtest/gtest.h>

#include <cmath>

#include "test_data.h"

namespace mlr {
namespace {

TEST(Episodes, Intervals) {
  const auto [low, high] = wilson_interval(50, 50);
  EXPECT_NEAR(low, 0.9287, 1e-4);
  EXPECT_EQ(high, 1.0);
  const auto [l2, h2] = wilson_interval(10, 20);
  EXPECT_NEAR(l2, 0.2993, 1e-4);
  EXPECT_NEAR(h2, 0.7007, 1e-4);
  EXPECT_NEAR(t_quantile_975(1), 12.7062, 1e-4);
  EXPECT_NEAR(t_quantile_975(31), 2.0395, 1e-4);  // the expansion takes over
  EXPECT_NEAR(t_quantile_975(1000000), 1.959964, 1e-5);
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([] { t_quantile_975(0); }, "df >= 1, got 0"));
  EXPECT_DOUBLE_EQ(quantile({4, 1, 3, 2}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile({4, 1, 3, 2}, 1.0), 4);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
}

TEST(Episodes, SummaryCountsWhatIsReported) {
  std::vector<Episode> episodes(3);
  for (int i = 0; i < 3; ++i) {
    episodes[i].steps = 10 * (i + 1);
    episodes[i].time_s = i + 1;
    episodes[i].episode_return = 2.0 * i;
    episodes[i].gated = i;
    episodes[i].latency_ms = {1.0 * i, 2.0 * i};
  }
  // nothing reported: no success rate, no collisions, no route
  EpisodeSummary s = summarize(episodes);
  EXPECT_EQ(s.successes, -1);
  EXPECT_TRUE(std::isnan(s.success_rate));
  EXPECT_EQ(s.collisions, -1);
  EXPECT_TRUE(std::isnan(s.mean_route_distance_m));
  EXPECT_DOUBLE_EQ(s.return_mean, 2);
  EXPECT_DOUBLE_EQ(s.return_sd, 2);
  EXPECT_NEAR(s.return_ci95.second - s.return_mean, 4.3027 * 2 / std::sqrt(3.0), 1e-9);
  EXPECT_EQ(s.steps, 60);
  EXPECT_DOUBLE_EQ(s.gate_fire_rate, 3.0 / 60);
  EXPECT_DOUBLE_EQ(s.latency_ms_p50, 1.5);  // over every step: 0, 0, 1, 2, 2, 4
  // one episode reports success and a route: the others count as failures
  episodes[1].success = 1;
  episodes[2].mean_route_distance_m = 0.25;
  s = summarize(episodes);
  EXPECT_EQ(s.successes, 1);
  EXPECT_DOUBLE_EQ(s.success_rate, 1.0 / 3);
  EXPECT_DOUBLE_EQ(s.mean_route_distance_m, 0.25);
  EXPECT_TRUE(std::isnan(summarize({episodes[0]}).return_ci95.first));  // one return: no interval
  EXPECT_TRUE(testing::throws_with<std::invalid_argument>([] { summarize({}); }, "at least one episode"));
}

}  // namespace
}  // namespace mlr
