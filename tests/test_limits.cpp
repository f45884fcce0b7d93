#include "ipwalk/limits.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

TEST(Limits, BracketsTheNarrowestGoalSetWithinTenPercent) {
  const Config c = load_config(testing::source_path("grids/ranger-code.yaml"));
  const LimitsReport report = limits(c, {c.targets[1]});
  ASSERT_EQ(report.targets.size(), 1u);
  const TargetLimits& t = report.targets[0];
  ASSERT_TRUE(t.width_bound && t.radius_bound);
  ASSERT_TRUE(t.width_upper() && t.radius_upper());
  EXPECT_LE(t.width_bound->bound, *t.width_upper());
  EXPECT_LE(t.radius_bound->bound, *t.radius_upper());
  EXPECT_LE(*t.width_upper() / t.width_bound->bound, 1.10);
  // The upper-bound controller passes an independent verification.
  ASSERT_TRUE(t.narrowest && t.narrowest->table);
  VerifyOptions o;
  o.seed = 5;
  o.threads = 1;
  const VerifyReport again = verify(c, *t.narrowest->table, t.target, o);
  EXPECT_TRUE(again.certified);
  ASSERT_TRUE(again.goal_set.has_value());
  EXPECT_DOUBLE_EQ((*again.goal_set)[1] - (*again.goal_set)[0], *t.width_upper());
  const nlohmann::json j = to_json(report);
  for (const char* key : {"target", "width_lower_bound", "width_upper_bound", "radius_lower_bound",
                          "radius_upper_bound", "goal_set_upper_bound", "seconds"}) {
    EXPECT_TRUE(j["targets"][0].contains(key)) << key;
  }
  EXPECT_TRUE(j.contains("seconds"));
  EXPECT_TRUE(j.contains("assumptions"));
}

// Near speed_max (ranger-paper 2.55 of 2.557 rad/s) the fine engine finds no
// goal to certify; the upper bounds then come from the design's own
// certified controllers, which re-verify, and still lie above the proved
// lower bounds.
TEST(Limits, NearTopSpeedTheUpperBoundComesFromTheDesign) {
  const Config c = testing::paper_config();
  const double target = 2.55;
  ASSERT_LT(target, c.limits.speed_max);
  const TargetLimits t = limits(c, {target}).targets[0];
  ASSERT_TRUE(t.width_upper() && t.radius_upper());
  ASSERT_TRUE(t.width_bound && t.radius_bound);
  EXPECT_LE(t.width_bound->bound, *t.width_upper());
  EXPECT_LE(t.radius_bound->bound, *t.radius_upper());
  for (const auto* controller : {&t.narrowest, &t.centred}) {
    ASSERT_TRUE(*controller && (*controller)->table);
    const VerifyReport again = verify(c, *(*controller)->table, target);
    EXPECT_TRUE(again.certified);
    ASSERT_TRUE(again.goal_set.has_value());
    EXPECT_LE((*again.goal_set)[0], target);
    EXPECT_GE((*again.goal_set)[1], target);
  }
}

TEST(Limits, RejectsATargetOutsideTheSpeedRange) {
  const Config c = load_config(testing::source_path("grids/ranger-code.yaml"));
  EXPECT_THROW(limits(c, {9.0}), InputError);
}

}  // namespace
}  // namespace ipwalk
