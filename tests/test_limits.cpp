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

TEST(Limits, RejectsATargetOutsideTheSpeedRange) {
  const Config c = load_config(testing::source_path("grids/ranger-code.yaml"));
  EXPECT_THROW(limits(c, {9.0}), InputError);
}

}  // namespace
}  // namespace ipwalk
