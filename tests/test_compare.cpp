#include "ipwalk/compare.hpp"

#include <gtest/gtest.h>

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
  for (const MethodMeasure& m : t.methods) {
    EXPECT_NEAR(m.safe_fraction + m.fails_fraction + m.unknown_fraction, 1.0, 1e-12);
  }
  const nlohmann::json j = to_json(t);
  for (const char* side : {"engine", "nlp", "table"})
    for (const char* key : {"certified", "safe_fraction", "fails_fraction", "unknown_fraction", "goal_set", "goal_set_width",
                            "max_steps_to_goal", "mc_falls", "mc_steps", "design_seconds"})
      EXPECT_TRUE(j[side].contains(key)) << side << "." << key;
  const std::string md = to_markdown(t);
  EXPECT_NE(md.find("| certified over all of `[0, speed_max]` | yes |"), std::string::npos) << md;
  EXPECT_THROW(compare(c, o, {constant, constant}), InputError);
}

}  // namespace
}  // namespace ipwalk
