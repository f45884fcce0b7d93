#include "ipwalk/front.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/bounds.hpp"

namespace ipwalk {
namespace {

Config code_config() { return load_config(testing::source_path("grids/ranger-code.yaml")); }

// The design engine cannot beat the proof: its narrowest invariant goal is
// at least as wide as the proved lower bound (and not far above it).
TEST(Front, NarrowestInvariantGoalRespectsTheProvedBound) {
  const Config c = code_config();
  const WindowModel model(c, 128);
  FrontOptions o;
  o.synthesis.piece_width = c.disturbance.speed / 16;
  for (double target : {c.targets[0], c.targets[2]}) {
    const std::optional<Range> g = narrowest_invariant_goal(model, target, o);
    ASSERT_TRUE(g.has_value());
    EXPECT_LE((*g)[0], target);
    EXPECT_GE((*g)[1], target);
    const std::optional<GoalBound> b = width_lower_bound(c, target);
    ASSERT_TRUE(b.has_value());
    EXPECT_GE((*g)[1] - (*g)[0], b->bound);
    EXPECT_LT((*g)[1] - (*g)[0], 1.1 * b->bound);
  }
}

TEST(Front, FewerStepsCostWidth) {
  const Config c = code_config();
  const WindowModel model(c, 64);
  const FrontOptions o;
  const double target = c.targets[1];
  const std::optional<Range> n = narrowest_invariant_goal(model, target, o);
  ASSERT_TRUE(n.has_value());
  const std::vector<GoalChoice> front = goal_front(model, target, *n, {0.02, 0.1, 0.3, 1.0}, o);
  ASSERT_GE(front.size(), 2u);
  for (std::size_t k = 0; k < front.size(); ++k) {
    const GoalChoice& g = front[k];
    EXPECT_LE(g.goal[0], target);
    EXPECT_GE(g.goal[1], target);
    EXPECT_GE(g.goal[1] - g.goal[0], (*n)[1] - (*n)[0] - 1e-12);
    if (k > 0) {
      EXPECT_GT(g.steps, front[k - 1].steps);
      EXPECT_LT(g.goal[1] - g.goal[0], front[k - 1].goal[1] - front[k - 1].goal[0]);
    }
    // Each point is what best_goal_of_width finds at its width.
    const std::optional<GoalChoice> again = best_goal_of_width(model, target, g.goal[1] - g.goal[0], o);
    ASSERT_TRUE(again.has_value());
    EXPECT_EQ(again->steps, g.steps);
  }
}

TEST(Front, MeasuresWidthAndRadius) {
  EXPECT_DOUBLE_EQ(measure_of({1.0, 1.5}, 1.1, GoalMeasure::width), 0.5);
  EXPECT_DOUBLE_EQ(measure_of({1.0, 1.5}, 1.1, GoalMeasure::radius), 0.4);
}

}  // namespace
}  // namespace ipwalk
