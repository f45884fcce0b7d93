#include "ipwalk/synthesis.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

TEST(Synthesis, LevelSetsAreNestedAndReachEverySpeed) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64);
  const Synthesis s(model, {0.5, 1.05});
  ASSERT_TRUE(s.goal_invariant());
  const LevelSets levels = s.levels();
  ASSERT_TRUE(levels.complete);
  ASSERT_TRUE(levels.steps().has_value());
  EXPECT_EQ(*levels.steps(), static_cast<int>(levels.sets.size()) - 1);
  EXPECT_GE(*levels.steps(), 1);
  for (std::size_t k = 1; k < levels.sets.size(); ++k) {
    EXPECT_LE(levels.sets[k][0], levels.sets[k - 1][0]);
    EXPECT_GE(levels.sets[k][1], levels.sets[k - 1][1]);
    EXPECT_TRUE(levels.sets[k] != levels.sets[k - 1]) << "level " << k << " does not grow";
  }
  EXPECT_EQ(levels.sets.back()[0], 0.0);
  EXPECT_EQ(levels.sets.back()[1], c.limits.speed_max);
}

TEST(Synthesis, TooNarrowAGoalIsNotInvariantAndGrowsNoLevels) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64);
  // Far below the proved limit (about 0.33 rad/s here): a window of true
  // speeds 2 dw wide cannot be kept inside 0.2 rad/s.
  const Synthesis s(model, {1.2, 1.4});
  EXPECT_FALSE(s.goal_invariant());
  const LevelSets levels = s.levels();
  EXPECT_FALSE(levels.complete);
  EXPECT_FALSE(levels.steps().has_value());
  EXPECT_EQ(levels.sets.size(), 1u);
}

// The targets of a measured piece: every true speed of its window gets the
// requirement of the level it lies in.
TEST(Synthesis, PieceTargetsFollowTheLevels) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64);
  SynthesisOptions o;
  o.ring_margin = 0.01;
  const Synthesis s(model, {0.6, 1.0}, o);
  const LevelSets levels{{{0.6, 1.0}, {0.4, 1.2}}, false};
  const double dw = c.disturbance.speed;
  const auto t = s.targets(DesignPiece{0.5, 0.5}, levels);  // true speeds [0.5 - dw, 0.5 + dw]
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0].speed_lo, 0.5 - dw);
  EXPECT_DOUBLE_EQ(t[0].speed_hi, 0.4);  // outside every set: any fall-free step in range
  EXPECT_DOUBLE_EQ(t[0].next_lo, 0.0);
  EXPECT_DOUBLE_EQ(t[0].next_hi, c.limits.speed_max);
  EXPECT_DOUBLE_EQ(t[1].next_lo, 0.6 + 0.01);  // the ring steps into the goal, with the margin
  EXPECT_DOUBLE_EQ(t[1].next_hi, 1.0 - 0.01);
  EXPECT_DOUBLE_EQ(t[2].speed_lo, 0.6);
  EXPECT_DOUBLE_EQ(t[2].next_lo, 0.6);  // the goal into itself
  EXPECT_DOUBLE_EQ(t[2].speed_hi, 0.5 + dw);
}

// The search remembers what each piece's targets were shown to need and
// starts from its neighbours' angles: checked here against a plain scan of
// every grid angle, every piece of the grown levels is served by some angle.
TEST(Synthesis, EveryPieceOfTheGrownLevelsIsServed) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64);
  for (const Range goal : {Range{0.5, 1.05}, Range{1.1, 1.49}, Range{1.53, 1.92}}) {
    const Synthesis s(model, goal);
    const LevelSets levels = s.levels();
    ASSERT_TRUE(levels.complete) << goal[0] << " " << goal[1];
    for (std::size_t j = 0; j < s.pieces().size(); ++j) {
      const auto t = s.targets(j, levels);
      bool served = false;
      for (int k = 0; k < model.angles() && !served; ++k) {
        const PushOffRange r = model.push_off_range(k, t);
        served = !r.empty() && r.slack() >= model.margins().push_off;
      }
      EXPECT_TRUE(served) << "goal [" << goal[0] << ", " << goal[1] << "], piece " << j;
    }
  }
}

}  // namespace
}  // namespace ipwalk
