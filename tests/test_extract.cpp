#include "ipwalk/extract.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

/// Whether the table serves the level sets at true speed w: for measurements
/// across [w - dw, w + dw] and every corner of D, the step is fall-free and
/// lands in the set one level in (the goal for the goal), to `slack`.
bool serves(const Config& c, const ControllerTable& table, const LevelSets& levels, double w, double slack) {
  const Disturbance& d = c.disturbance;
  std::size_t level = 0;
  while (level < levels.sets.size() && !(w >= levels.sets[level][0] && w <= levels.sets[level][1])) ++level;
  if (level == levels.sets.size()) return true;
  const Range into = levels.sets[level == 0 ? 0 : level - 1];
  for (int i = 0; i <= 16; ++i) {
    const Control<double> u = table.at(w + d.speed * (i / 8.0 - 1.0));
    for (double sp : {-1.0, 1.0})
      for (double sa : {-1.0, 1.0})
        for (double sl : {-1.0, 1.0}) {
          const Step<double> s = step(w, u.push_off + sp * d.push_off, u.step_angle + sa * d.step_angle,
                                      c.walker.leg_length + sl * d.leg_length, c.walker);
          if (first_failure(s) || s.speed_next < into[0] - slack || s.speed_next > into[1] + slack) return false;
        }
  }
  return true;
}

TEST(Extract, TheTableServesTheLevelSetsItWasBuiltFor) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64, DesignMargins{0.02, 0.02});
  const Synthesis s(model, {0.5, 1.05});
  const LevelSets levels = s.levels();
  ASSERT_TRUE(levels.complete);
  const std::optional<ExtractedTable> x = extract_table(s, levels);
  ASSERT_TRUE(x.has_value());
  const ControllerTable& t = x->table;
  EXPECT_LE(static_cast<int>(t.size()), 100);
  EXPECT_EQ(x->unserved, 0);
  EXPECT_NO_THROW(t.check_limits(c.limits, "extracted"));
  int failures = 0;
  for (int i = 0; i <= 400; ++i) failures += !serves(c, t, levels, c.limits.speed_max * i / 400, 1e-6);
  EXPECT_EQ(failures, 0);
}

TEST(Extract, RefusesATableBeyondTheNodeBudget) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64);
  const Synthesis s(model, {0.5, 1.05});
  const LevelSets levels = s.levels();
  ExtractOptions o;
  o.max_nodes = 3;
  EXPECT_FALSE(extract_table(s, levels, o).has_value());
  o.max_nodes = 100;
  EXPECT_TRUE(extract_table(s, levels, o).has_value());
}

}  // namespace
}  // namespace ipwalk
