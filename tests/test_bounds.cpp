#include "ipwalk/bounds.hpp"

#include <chrono>
#include <random>

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/window.hpp"

namespace ipwalk {
namespace {

Config code_config() { return load_config(testing::source_path("grids/ranger-code.yaml")); }

/// Exhaustive search on a control grid: some command of the grid serves true
/// speeds [s, t] into [lo, hi] at every corner of D (double precision).
bool grid_serves(const Config& c, double s, double t, double lo, double hi, int push_offs, int angles) {
  const Disturbance& d = c.disturbance;
  for (int j = 0; j < angles; ++j) {
    const double phi = c.limits.step_angle_max * j / (angles - 1);
    for (int i = 0; i < push_offs; ++i) {
      const double p = c.limits.push_off_max * i / (push_offs - 1);
      bool ok = true;
      for (double w : {s, t})
        for (double sp : {-1.0, 1.0})
          for (double sa : {-1.0, 1.0})
            for (double sl : {-1.0, 1.0}) {
              if (!ok) break;
              const Step<double> st = step(w, p + sp * d.push_off, phi + sa * d.step_angle,
                                           c.walker.leg_length + sl * d.leg_length, c.walker);
              ok = !first_failure(st) && st.speed_next >= lo && st.speed_next <= hi;
            }
      if (ok) return true;
    }
  }
  return false;
}

/// [a, b] is held by some grid command per measured speed (windows on a grid).
bool grid_holds(const Config& c, double a, double b, int push_offs, int angles) {
  const double dw = c.disturbance.speed;
  for (int k = 0; k <= 40; ++k) {
    const double y = a - dw + (b - a + 2 * dw) * k / 40;
    const double s = std::max(a, y - dw), t = std::min(b, y + dw);
    if (s <= t && !grid_serves(c, s, t, a, b, push_offs, angles)) return false;
  }
  return true;
}

// The acceptance check: below the proved bound an exhaustive search over a
// control grid finds no invariant interval; a little above it, it does.
TEST(Bounds, NoGridControllerHoldsAGoalNarrowerThanTheBound) {
  const Config c = code_config();
  const double target = c.targets[1];
  const std::optional<GoalBound> b = width_lower_bound(c, target);
  ASSERT_TRUE(b.has_value());
  EXPECT_GT(b->bound, 0.1);
  for (double w : {0.9 * b->bound, b->bound - 0.002}) {
    for (int i = 0; i <= 24; ++i) {
      const double a = target - w * i / 24;
      EXPECT_FALSE(grid_holds(c, a, a + w, 48, 48)) << "[" << a << ", " << a + w << "] held below the bound";
    }
  }
  bool held = false;
  for (int i = 0; i <= 24 && !held; ++i) {
    const double w = 1.1 * b->bound, a = target - w * i / 24;
    held = grid_holds(c, a, a + w, 96, 96);
  }
  EXPECT_TRUE(held) << "no grid controller at 1.1 x the bound: the bound would be uninformative";
}

// A refutation is a proof: a window that some command serves at every corner
// (found by sampling) is never refuted; and refuted windows have no grid command.
TEST(Bounds, RefutedWindowsHaveNoCommandAndServedOnesAreNeverRefuted) {
  const Config c = code_config();
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> speed(0.05, 2.3), width(0.0, 0.1), spread(0.05, 0.4);
  int refuted = 0, open = 0;
  for (int i = 0; i < 300; ++i) {
    const double s = speed(rng), t = s + width(rng), lo = speed(rng), hi = lo + spread(rng);
    const bool proved = window_refuted(c, s, t, lo, hi);
    const bool served = grid_serves(c, s, t, lo, hi, 64, 64);
    if (proved) {
      EXPECT_FALSE(served) << "[" << s << ", " << t << "] -> [" << lo << ", " << hi << "]";
      ++refuted;
    } else {
      ++open;
    }
  }
  EXPECT_GT(refuted, 30);
  EXPECT_GT(open, 5);
}

TEST(Bounds, RadiusAndWidthBoundsAreConsistent) {
  const Config c = testing::paper_config();
  const double target = c.targets[0];
  const std::optional<GoalBound> w = width_lower_bound(c, target), r = radius_lower_bound(c, target);
  ASSERT_TRUE(w && r);
  // Any interval holding the target has radius >= half its width.
  EXPECT_GE(r->bound, 0.5 * w->bound - 2e-3);
  EXPECT_LE(r->bound, w->bound);
  // Less disturbance, narrower goals: the bound shrinks.
  Config calm = c;
  calm.disturbance.speed *= 0.5;
  EXPECT_LT(width_lower_bound(calm, target)->bound, w->bound);
}

// Issue 7, item 13: a search stopped by its deadline still proves what it
// reports, a weaker bound than the finished search (best first: nothing
// still open is narrower).
TEST(Bounds, StoppedAtTheDeadlineTheBoundIsProvedButWeaker) {
  const Config c = testing::paper_config();
  const double target = c.targets[1];
  const std::optional<GoalBound> full = width_lower_bound(c, target);
  ASSERT_TRUE(full && !full->timed_out);
  for (double seconds : {0.0, 0.02}) {
    BoundOptions o;
    o.deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                         std::chrono::duration<double>(seconds));
    const std::optional<GoalBound> early = width_lower_bound(c, target, o);
    ASSERT_TRUE(early);
    EXPECT_TRUE(early->timed_out);
    EXPECT_GE(early->bound, 0.0);
    EXPECT_LE(early->bound, full->bound);
    EXPECT_LT(early->boxes, full->boxes);
  }
}

TEST(Bounds, RejectsBadInput) {
  const Config c = code_config();
  EXPECT_THROW(width_lower_bound(c, -1.0), InputError);
  BoundOptions o;
  o.tolerance = 0.0;
  EXPECT_THROW(width_lower_bound(c, 1.0, o), InputError);
}

}  // namespace
}  // namespace ipwalk
