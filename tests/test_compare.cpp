#include "ipwalk/compare.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

TEST(Compare, MeasuresEveryMethodOnTheSameScale) {
  Config c = load_config(testing::source_path("grids/ranger-code.yaml"));
  c.targets = {c.targets[1]};
  c.engine = EngineSettings{128, 24, 32};
  c.verify_cells = 300;
  c.table_points = 12;
  CompareOptions o;
  o.simulate = {100, 200, 1, 0};
  o.markov_bins = 100;
  const ControllerTable constant = testing::constant_table(c, 6.0, 0.3);
  const auto result = compare(c, o, {constant}, "constant.csv");
  ASSERT_EQ(result.size(), 1u);
  const TargetComparison& t = result[0];
  ASSERT_EQ(t.methods.size(), 3u);
  EXPECT_EQ(t.methods[0].method, "engine");
  EXPECT_EQ(t.methods[1].method, "NLP");
  EXPECT_EQ(t.methods[2].method, "constant.csv");
  EXPECT_TRUE(t.methods[0].certified);
  EXPECT_EQ(t.methods[0].mc_falls, 0);
  EXPECT_FALSE(t.methods[2].certified);
  EXPECT_GT(t.methods[2].fails_fraction, 0.0);
  // The chain's bounds: a certified table cannot fall (infinite expected
  // steps, proved); the constant table never falls from its viable set
  // either (infinite mean), but surely falls below it (a positive chance).
  ASSERT_TRUE(t.methods[0].steps_to_fall && t.methods[2].steps_to_fall && t.methods[0].steps_to_goal);
  EXPECT_EQ(t.methods[0].steps_to_fall->lower, std::numeric_limits<double>::infinity());
  for (const MethodMeasure& m : t.methods) {
    if (!m.steps_to_fall) continue;
    EXPECT_LE(m.steps_to_fall->lower, m.steps_to_fall->upper) << m.method;
    if (m.steps_to_goal) {
      EXPECT_LE(m.steps_to_goal->lower, m.steps_to_goal->upper) << m.method;
    }
  }
  EXPECT_GE(t.methods[0].steps_to_goal->lower, 0.0);
  for (const MethodMeasure& m : t.methods) {
    EXPECT_NEAR(m.safe_fraction + m.fails_fraction + m.unknown_fraction, 1.0, 1e-12);
  }
  const nlohmann::json j = to_json(t);
  for (const char* side : {"engine", "nlp", "table"})
    for (const char* key : {"certified", "safe_fraction", "fails_fraction", "unknown_fraction", "goal_set", "goal_set_width",
                            "max_steps_to_goal", "mc_falls", "mc_steps", "design_seconds", "steps_to_fall",
                            "steps_to_goal"})
      EXPECT_TRUE(j[side].contains(key)) << side << "." << key;
  const std::string md = to_markdown(t);
  EXPECT_NE(md.find("| certified over all of `[0, speed_max]` | yes |"), std::string::npos) << md;
  EXPECT_THROW(compare(c, o, {constant, constant}), InputError);
}

}  // namespace
}  // namespace ipwalk
