// The verifier's closed-loop abstraction on tables of many nodes: runs of
// nearly collinear segments enclosed as one piece (their distance from the
// chord in the errors), boxes of neighbouring pieces taken whole where they
// prove a run fall-free. Both must stay sound (sampled steps inside every
// enclosure) and lose nothing a table of few nodes would prove.
#include <gtest/gtest.h>

#include <random>

#include "fixtures.hpp"
#include "ipwalk/closed_loop.hpp"
#include "ipwalk/simulate.hpp"
#include "ipwalk/verify.hpp"

using namespace ipwalk;
using namespace ipwalk::testing;

namespace {

/// `table` evaluated at `nodes` evenly spaced speeds, each command moved by
/// up to `jitter` times D's actuation error (uniform, seeded).
ControllerTable resampled(const Config& c, const ControllerTable& table, int nodes, double jitter, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<double> speeds, push, angle;
  for (int k = 0; k < nodes; ++k) {
    const double w = c.limits.speed_max * k / (nodes - 1);
    const Control<double> u = table.at(w);
    speeds.push_back(w);
    push.push_back(std::clamp(u.push_off + jitter * c.disturbance.push_off * unit(rng), 0.0, c.limits.push_off_max));
    angle.push_back(std::clamp(u.step_angle + jitter * c.disturbance.step_angle * unit(rng), 0.01, c.limits.step_angle_max));
  }
  return ControllerTable(speeds, push, angle);
}

/// Random cells of `table`: a proved fall-free cell never falls, and every
/// step that does not fall lands inside the cell's next-speed enclosure.
/// Returns the fall-free cells seen.
int expect_sound(const Config& c, const ControllerTable& table, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const ClosedLoop loop(c, table);
  const Disturbance& d = c.disturbance;
  const auto sym = [&](double h) { return h * (2 * unit(rng) - 1); };
  int fall_free = 0;
  for (int k = 0; k < 40; ++k) {
    const double width = c.limits.speed_max / 1000.0 * (1 + 20 * unit(rng));
    const double lo = (c.limits.speed_max - width) * unit(rng), hi = lo + width;
    const CellEnclosure e = loop.enclose(lo, hi);
    fall_free += e.fall_free ? 1 : 0;
    for (int s = 0; s < 300; ++s) {
      const double w = lo + (hi - lo) * unit(rng);
      // Measurement errors at the ends of D half the time: the window's edges.
      const double dw = unit(rng) < 0.5 ? (unit(rng) < 0.5 ? -d.speed : d.speed) : sym(d.speed);
      const Step<double> st =
          closed_loop_step(table, c.walker, w, DisturbanceSample<double>{sym(d.leg_length), sym(d.push_off), sym(d.step_angle), dw});
      const bool falls = first_failure(st).has_value();
      if (e.fall_free) {
        EXPECT_FALSE(falls) << "cell [" << lo << ", " << hi << "] w " << w;
      }
      if (!falls) {
        EXPECT_GE(st.speed_next, e.next_lo) << "cell [" << lo << ", " << hi << "] w " << w;
        EXPECT_LE(st.speed_next, e.next_hi) << "cell [" << lo << ", " << hi << "] w " << w;
      }
    }
  }
  return fall_free;
}

}  // namespace

TEST(ClosedLoop, ManyNodeTablesEncloseEverySampledStep) {
  const Config c = paper_config();
  const ControllerTable base = deadbeat_table(c, c.targets[1], 0.3, 40);
  int fall_free = 0;
  // Collinear runs (resampled), nearly collinear (chord distance in the
  // errors), jagged (boxes over pieces), and jumps between close nodes.
  fall_free += expect_sound(c, resampled(c, base, 3000, 0.0, 1), 11);
  fall_free += expect_sound(c, resampled(c, base, 3000, 1e-4, 2), 12);
  fall_free += expect_sound(c, resampled(c, base, 2000, 0.2, 3), 13);
  fall_free += expect_sound(c, resampled(c, base, 1000, 3.0, 4), 14);
  EXPECT_GT(fall_free, 40) << "the test must see proved cells";
}

TEST(ClosedLoop, ResampledTableProvesWhatItsFewNodesProve) {
  const Config c = conservative_config();
  const ControllerTable base = deadbeat_table(c, c.targets[1], 0.3, 40);
  VerifyOptions o;
  o.cells = 300;
  const VerifyReport few = verify(c, base, c.targets[1], o);
  const VerifyReport many = verify(c, resampled(c, base, 20000, 0.0, 1), c.targets[1], o);
  ASSERT_TRUE(few.goal_set.has_value());
  ASSERT_TRUE(many.goal_set.has_value());
  EXPECT_EQ(few.certified, many.certified);
  EXPECT_NEAR(few.goal_set->at(0), many.goal_set->at(0), 2e-3);
  EXPECT_NEAR(few.goal_set->at(1), many.goal_set->at(1), 2e-3);
  EXPECT_NEAR(few.safe_fraction, many.safe_fraction, 0.01);
}

// The cost of a table of many nodes, counted rather than timed: a table of
// 20,000 collinear nodes costs what its 40 nodes cost, and ten times the
// nodes of a jagged table (every node its own piece) cost at most ten times
// the pieces and evaluations (a cell's window holds ten times the pieces:
// without the boxes the evaluations would grow a hundredfold).
TEST(ClosedLoop, CostGrowsNoFasterThanTheNodes) {
  const Config c = paper_config();
  const ControllerTable base = deadbeat_table(c, c.targets[1], 0.3, 40);
  struct Cost {
    std::size_t built, evaluations;
  };
  const auto cost = [&](const ControllerTable& table) {
    const ClosedLoop loop(c, table);
    for (int k = 0; k < 150; ++k) loop.enclose(c.limits.speed_max * k / 150, c.limits.speed_max * (k + 1) / 150);
    return Cost{loop.enclosures_built(), loop.evaluations()};
  };
  const Cost few = cost(base), many = cost(resampled(c, base, 20000, 0.0, 1));
  EXPECT_LE(many.built, 2 * few.built) << few.built << " for 40 nodes";
  EXPECT_LE(many.evaluations, 2 * few.evaluations) << few.evaluations << " for 40 nodes";
  const Cost jagged_1k = cost(resampled(c, base, 500, 0.2, 3)), jagged_10k = cost(resampled(c, base, 5000, 0.2, 3));
  EXPECT_LE(jagged_10k.built, 10 * jagged_1k.built);
  EXPECT_LE(jagged_10k.evaluations, 10 * jagged_1k.evaluations);
}

// Found by the adversarial campaign on the rewrite: a piece that merges the
// clamped stretch beyond a table's end with its first or last segment holds
// that end node inside it, and the node's distance from the chord must be in
// the errors. Missing it, this cell was "safe" though this step inside D falls
// (heel strike), and a certified table claimed next speeds a real step leaves.
TEST(ClosedLoop, ChordDistanceCountsTheTablesEndNodes) {
  const Config code = load_config(source_path("grids/ranger-code.yaml"));
  const ControllerTable heel = read_table(source_path("tests/data/clamp-node-heel-strike.csv"));
  const double lo = 2.5527391542419684, hi = 2.5529948884790197;
  const Disturbance& d = code.disturbance;
  const DisturbanceSample<double> falling{-d.leg_length, d.push_off, -d.step_angle, d.speed};
  ASSERT_TRUE(first_failure(closed_loop_step(heel, code.walker, lo, falling)).has_value());
  EXPECT_FALSE(ClosedLoop(code, heel).enclose(lo, hi).fall_free);

  const Config paper = paper_config();
  const ControllerTable goal = read_table(source_path("tests/data/clamp-node-goal.csv"));
  const double w = paper.limits.speed_max / 1000;
  const DisturbanceSample<double> low{paper.disturbance.leg_length, -paper.disturbance.push_off,
                                      paper.disturbance.step_angle, -paper.disturbance.speed};
  const Step<double> s = closed_loop_step(goal, paper.walker, w, low);
  ASSERT_FALSE(first_failure(s).has_value());
  const CellEnclosure e = ClosedLoop(paper, goal).enclose(w, 2 * w);
  EXPECT_LE(e.next_lo, s.speed_next);
  EXPECT_GE(e.next_hi, s.speed_next);
}

// Also found there: capping the splits of a steep segment narrower than a
// window's share lost certificates the old verifier gave (a 1e-5-wide jump).
TEST(ClosedLoop, SteepNarrowJumpsKeepTheirCertificate) {
  const Config c = paper_config();
  const ControllerTable sharp = read_table(source_path("tests/data/sharp-jump-w1.279.csv"));
  const VerifyReport r = verify(c, sharp, c.targets[1]);
  EXPECT_TRUE(r.certified) << "safe " << r.safe_fraction << ", unknown " << r.unknown_fraction;
}

// A box without measurement error (dw = 0): the first piece's true speeds are
// [0, 4.9e-324], which halving cannot shrink (it recursed without end).
TEST(ClosedLoop, NoSpeedErrorNeedsNoEndlessHalving) {
  Config c = paper_config();
  c.disturbance.speed = 0.0;
  const ControllerTable table = deadbeat_table(c, c.targets[1], 0.3, 40);
  VerifyOptions o;
  o.cells = 100;
  const VerifyReport r = verify(c, table, c.targets[1], o);
  EXPECT_GT(r.safe_fraction, 0.5);
  for (const CellResult& cell : r.cells) {
    if (cell.status == CellStatus::safe) {
      EXPECT_LE(cell.next_lo, cell.next_hi);
    }
  }
}
