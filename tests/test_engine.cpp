#include "ipwalk/engine.hpp"

#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

// ----------------------------------------------------------------- CellGrid

TEST(CellGrid, CoveringFindsEveryCellTouched) {
  const CellGrid g = CellGrid::uniform(0.0, 1.0, 10);
  EXPECT_EQ(g.covering(0.05, 0.15), std::make_pair(0, 1));
  EXPECT_EQ(g.covering(0.0, 1.0), std::make_pair(0, 9));
  EXPECT_EQ(g.covering(0.2, 0.2), std::make_pair(1, 1));  // a shared boundary lies in the lower cell
  EXPECT_EQ(g.covering(0.2, 0.3), std::make_pair(1, 2));
  EXPECT_FALSE(g.covering(-0.01, 0.5).has_value());
  EXPECT_FALSE(g.covering(0.5, 1.01).has_value());
  EXPECT_FALSE(g.covering(0.6, 0.5).has_value());
  EXPECT_THROW(CellGrid({0.0, 0.5, 0.5}), std::invalid_argument);
}

// ------------------------------------------------------ set iteration basics

/// A hand-made table: cell c, control u -> next cells.
TransitionTable table_of(int cells, const std::vector<std::vector<std::pair<int, int>>>& next) {
  const CellGrid grid = CellGrid::uniform(0.0, static_cast<double>(cells), cells);
  TransitionTable t(grid, static_cast<int>(next[0].size()));
  for (int c = 0; c < cells; ++c)
    for (int u = 0; u < t.controls(); ++u) {
      const auto [a, b] = next[static_cast<std::size_t>(c)][static_cast<std::size_t>(u)];
      if (a < 0) continue;  // unsafe
      t.set(c, u, CellTransition{true, a + 0.25, b + 0.75});
    }
  return t;
}

TEST(SetIteration, ViableGoalAndValueOnAHandMadeSystem) {
  // Five cells; control 0 moves right, control 1 moves left; cell 4 falls
  // under both; cell 2 can stay put with control 0 = "hold".
  const TransitionTable t = table_of(5, {{{1, 1}, {-1, -1}},
                                         {{2, 2}, {0, 0}},
                                         {{2, 2}, {1, 1}},
                                         {{4, 4}, {2, 2}},
                                         {{-1, -1}, {-1, -1}}});
  const std::vector<bool> viable = viable_cells(t);
  EXPECT_EQ(viable, (std::vector<bool>{true, true, true, true, false}));
  const auto goal = smallest_invariant_span(t, 2.5);
  ASSERT_TRUE(goal.has_value());
  EXPECT_EQ(*goal, std::make_pair(2, 2));
  const std::vector<int> steps = min_step_value(t, {false, false, true, false, false});
  EXPECT_EQ(steps, (std::vector<int>{2, 1, 0, 1, -1}));
  EXPECT_TRUE(achieves_value(t, steps, {false, false, true, false, false}, 3, 1));
  EXPECT_FALSE(achieves_value(t, steps, {false, false, true, false, false}, 3, 0));
  EXPECT_EQ(runs_of(t.grid(), viable), (std::vector<std::array<double, 2>>{{0.0, 4.0}}));
}

TEST(SetIteration, SmallestInvariantSpanGrowsToHoldEveryCell) {
  // Cell 1 can only go to 2, cell 2 only to 1: the smallest invariant
  // interval around cell 1 is [1, 2].
  const TransitionTable t = table_of(4, {{{0, 0}}, {{2, 2}}, {{1, 1}}, {{3, 3}}});
  EXPECT_EQ(smallest_invariant_span(t, 1.5), std::make_pair(1, 2));
  EXPECT_EQ(smallest_invariant_span(t, 3.5), std::make_pair(3, 3));
  const TransitionTable escape = table_of(3, {{{-1, -1}}, {{0, 0}}, {{2, 2}}});
  EXPECT_FALSE(smallest_invariant_span(escape, 1.5).has_value());
}

// ------------------------------------- second model: linear inverted pendulum

/// The linear inverted pendulum in capture-point coordinates (Koolen et al.
/// 2012, Part 1): over a step of time T the capture-point offset grows as
/// r exp(w0 T); the step s, |s| <= s_max, gives r' = r exp(w0 T) - s.
class CapturePointModel {
 public:
  CapturePointModel(double growth, double step_max, double r_max, int cells, int controls)
      : growth_(growth), grid_(CellGrid::uniform(-r_max, r_max, cells)) {
    for (int k = 0; k < controls; ++k) steps_.push_back(-step_max + 2 * step_max * k / (controls - 1));
  }
  const CellGrid& grid() const { return grid_; }
  int control_count() const { return static_cast<int>(steps_.size()); }
  void transitions(int cell, std::span<CellTransition> out) const {
    const Interval r(grid_.lo(cell), grid_.hi(cell));
    for (std::size_t u = 0; u < steps_.size(); ++u) {
      const Interval next = r * Interval(growth_) - Interval(steps_[u]);
      out[u] = CellTransition{true, next.lower(), next.upper()};
    }
  }

 private:
  double growth_;
  CellGrid grid_;
  std::vector<double> steps_;
};

static_assert(SetModel<CapturePointModel>);

struct Capturability {
  double growth = std::exp(std::sqrt(9.81 / 0.9) * 0.3);  // exp(w0 T), z0 = 0.9 m, T = 0.3 s
  double step_max = 0.3;                                  // m
  double d0 = 0.02;                                       // m: the 0-step set |r| <= d0
  double r_max = 0.25;                                    // m: the state domain
  double d(int n) const {  // closed form of the N-step capturable set
    double x = d0;
    for (int k = 0; k < n; ++k) x = (x + step_max) / growth;
    return x;
  }
};

/// Engine N-step sets at a resolution: the outermost |r| each one holds, and
/// whether every held cell lies inside d_N.
struct LevelSets {
  std::vector<double> reach;  // per N: max |r| over cells with steps <= N
  bool sound = true;
  double worst_gap = 0.0;     // max over N of d_N - reach, cells fully inside only
};

LevelSets level_sets(const Capturability& cp, int cells, int levels) {
  const CapturePointModel model(cp.growth, cp.step_max, cp.r_max, cells, 2 * cells + 1);
  const TransitionTable t = compute_transitions(model, 2);
  std::vector<bool> goal(static_cast<std::size_t>(cells));
  for (int c = 0; c < cells; ++c) goal[static_cast<std::size_t>(c)] = t.grid().lo(c) >= -cp.d0 && t.grid().hi(c) <= cp.d0;
  const std::vector<int> steps = min_step_value(t, goal);
  LevelSets out;
  const double h = 2 * cp.r_max / cells;
  for (int n = 0; n <= levels; ++n) {
    double reach = 0.0;
    for (int c = 0; c < cells; ++c) {
      const int s = steps[static_cast<std::size_t>(c)];
      if (s < 0 || s > n) continue;
      const double outer = std::max(std::abs(t.grid().lo(c)), std::abs(t.grid().hi(c)));
      reach = std::max(reach, outer);
      // Soundness: no cell of the N-step set reaches outside d_N.
      if (outer > cp.d(n) + 1e-12) out.sound = false;
    }
    // Completeness: every cell inside d_N by more than a few widths is held.
    for (int c = 0; c < cells; ++c) {
      const double outer = std::max(std::abs(t.grid().lo(c)), std::abs(t.grid().hi(c)));
      const int s = steps[static_cast<std::size_t>(c)];
      if (outer < cp.d(n) - 4 * h) {
        EXPECT_TRUE(s >= 0 && s <= n) << "cells " << cells << " N " << n << " cell " << c;
      }
    }
    out.reach.push_back(reach);
    out.worst_gap = std::max(out.worst_gap, cp.d(n) - reach);
  }
  return out;
}

TEST(CapturePointValidation, NStepSetsAreSoundAndCompleteAtEveryResolution) {
  const Capturability cp;
  double last_gap = 1.0;
  for (int cells : {100, 200, 400, 800}) {
    const LevelSets sets = level_sets(cp, cells, 5);
    EXPECT_TRUE(sets.sound) << cells << " cells";
    std::cout << cells << " cells: worst completeness gap " << sets.worst_gap << " m (" << sets.worst_gap / (2 * cp.r_max / cells)
              << " cell widths)\n";
    const double h = 2 * cp.r_max / cells;
    EXPECT_LE(sets.worst_gap, 4 * h) << cells << " cells";
    EXPECT_LT(sets.worst_gap, last_gap) << "the gap shrinks as the grid is refined";
    last_gap = sets.worst_gap;
    // The sets grow with N toward the infinite-step limit s_max / (exp(w0 T) - 1).
    for (std::size_t n = 1; n < sets.reach.size(); ++n) EXPECT_GE(sets.reach[n], sets.reach[n - 1]);
    EXPECT_LE(sets.reach.back(), cp.step_max / (cp.growth - 1.0));
  }
}

}  // namespace
}  // namespace ipwalk
