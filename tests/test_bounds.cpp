#include "ipwalk/bounds.hpp"

#include <algorithm>
#include <chrono>
#include <functional>
#include <map>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

#include "fixtures.hpp"
#include "ipwalk/design.hpp"
#include "ipwalk/interval.hpp"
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
// Every proof (the width, radius and K-step bounds and a single window)
// refuses to run where subnormals are flushed to zero.
TEST(Bounds, ProofsRefuseToRunWhereSubnormalsAreFlushed) {
#if defined(__SSE2__)
  const Config c = code_config();
  const double t = c.targets[1];
  const std::vector<std::function<void()>> proofs = {
      [&] { (void)width_lower_bound(c, t); }, [&] { (void)radius_lower_bound(c, t); },
      [&] { (void)steps_width_lower_bound(c, t, 2); }, [&] { (void)window_refuted(c, 1.0, 1.1, 1.0, 1.1); }};
  const unsigned int saved = _mm_getcsr();
  for (std::size_t k = 0; k < proofs.size(); ++k) {
    bool refused = false;
    _mm_setcsr(saved | 0x8040u);  // FTZ and DAZ
    try {
      proofs[k]();
    } catch (const FloatingPointEnvironmentError&) {
      refused = true;
    }
    _mm_setcsr(saved);
    EXPECT_TRUE(refused) << "proof " << k;
  }
  EXPECT_NO_THROW((void)window_refuted(c, 1.0, 1.1, 1.0, 1.1));
#else
  GTEST_SKIP() << "no SSE control register on this CPU";
#endif
}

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

/// One step of true speeds [s, t] (s == t: one speed) under a command, at
/// every corner of D in double precision: the lowest and highest next speed,
/// or nullopt if some corner fails.
std::optional<Range> grid_image(const Config& c, double s, double t, double p, double phi) {
  const Disturbance& d = c.disturbance;
  Range out{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (double w : {s, t})
    for (double sp : {-1.0, 1.0})
      for (double sa : {-1.0, 1.0})
        for (double sl : {-1.0, 1.0}) {
          const Step<double> st =
              step(w, p + sp * d.push_off, phi + sa * d.step_angle, c.walker.leg_length + sl * d.leg_length, c.walker);
          if (first_failure(st)) return std::nullopt;
          out = {std::min(out[0], st.speed_next), std::max(out[1], st.speed_next)};
        }
  return out;
}

/// The relaxed chain the K-step proof refutes, searched on a control grid:
/// the end window of one measurement, single speeds (the slowest reachable
/// rising, the fastest falling), and at the last step the window of the
/// spread a landing has. Returns the narrowest goal holding the target
/// (bottom >= 0) that some grid chain of `steps` steps lands in. Every chain
/// kept is a real chain of the relaxed problem (states are deduplicated on a
/// 1/1000 grid, keeping real values), so no goal narrower than the proved
/// bound may be found (when the bound comes from that chain).
double grid_chain_width(const Config& c, double target, int steps, bool rising, int grid) {
  const double dw = c.disturbance.speed, top = c.limits.speed_max;
  // A state: the window's tracked end (lowest rising, highest falling) and spread.
  std::map<long, std::pair<double, double>> states;
  states[0] = {rising ? 0.0 : top, 2.0 * dw};
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < steps; ++k) {
    std::map<long, std::pair<double, double>> next;
    for (const auto& [key, state] : states) {
      const auto [end, spread] = state;
      const double s = rising ? end : std::max(0.0, end - spread), t = rising ? std::min(top, end + spread) : end;
      for (int j = 0; j < grid; ++j) {
        for (int i = 0; i < grid; ++i) {
          const std::optional<Range> r =
              grid_image(c, s, t, c.limits.push_off_max * i / (grid - 1), c.limits.step_angle_max * j / (grid - 1));
          if (!r) continue;
          if (k + 1 == steps) {
            best = std::min(best, std::max((*r)[1], target) - std::max(0.0, std::min((*r)[0], target)));
            continue;
          }
          const double e = rising ? (*r)[0] : (*r)[1];
          // Single speeds until the step before the last, then its landing's window.
          const double w = k + 2 == steps ? std::min((*r)[1] - (*r)[0], 2.0 * dw) : 0.0;
          auto [it, fresh] = next.try_emplace(std::lround(e * 1000.0), std::pair{e, w});
          if (!fresh && w < it->second.second) it->second = {e, w};
        }
      }
    }
    states = std::move(next);
  }
  return best;
}

// The K-step proof tries to break: a grid search of the very chains it
// refutes, up from standstill and down from speed_max, finds none landing in
// a goal narrower than the bound; and the search finds one not much wider,
// so the proof is not loose for the problem it solves. The reach proof must
// raise the bound above the invariant one in both cases (ranger-code: fast
// target from standstill, slow target from speed_max).
TEST(StepsBound, NoGridChainLandsInAGoalNarrowerThanTheBound) {
  const Config c = code_config();
  BoundOptions o;
  o.reach_step = 1.0 / 256;  // the coarse phase only: quicker, a little weaker
  for (double target : {c.targets[2], c.targets[0]}) {
    const std::optional<StepsBound> b = steps_width_lower_bound(c, target, 3, o);
    ASSERT_TRUE(b);
    const std::optional<GoalBound> invariant = width_lower_bound(c, target, o);
    EXPECT_TRUE(b->from_reach) << target;
    EXPECT_GT(b->goal.bound, invariant->bound + 0.01) << target;
    const double up = grid_chain_width(c, target, 3, true, 40), down = grid_chain_width(c, target, 3, false, 40);
    EXPECT_LE(b->goal.bound, std::max(up, down)) << target << ": a grid chain lands in a narrower goal";
    EXPECT_LT(std::max(up, down), b->goal.bound + 0.03) << target;
  }
}

// A certified controller is a counterexample to any bound above its width:
// each design's certified goal width at its certified step count must be at
// least the K-step bound (coarse and fine phases, proofs starting from
// earlier ones' edges). Table I's dw at 2 and 3 steps, where a bug in that
// reuse once claimed no goal at all, and the code's at 3.
TEST(StepsBound, NoCertifiedDesignIsNarrowerThanTheBound) {
  BoundOptions o;
  o.reach_step = 1.0 / 512;
  for (const auto& [c, steps] : {std::pair{testing::paper_config(), 2}, std::pair{testing::paper_config(), 3},
                                 std::pair{code_config(), 3}}) {
    {
      DesignOptions d;
      d.max_steps = steps;
      d.bound.reset();
      const double target = c.targets[2];
      const DesignReport r = design(c, {target}, d);
      ASSERT_EQ(r.controllers.size(), 1u);
      const VerifyReport& cert = r.controllers[0].certificate;
      ASSERT_TRUE(cert.certified && cert.goal_set && cert.max_steps_to_goal) << c.name << " " << steps;
      const std::optional<StepsBound> b = steps_width_lower_bound(c, target, *cert.max_steps_to_goal, o);
      ASSERT_TRUE(b);
      EXPECT_LE(b->goal.bound, (*cert.goal_set)[1] - (*cert.goal_set)[0])
          << c.name << ": certified in " << *cert.max_steps_to_goal << " steps, yet the bound is above its width";
      EXPECT_GE(b->goal.bound, width_lower_bound(c, target, o)->bound);
    }
  }
}

TEST(StepsBound, RejectsBadInput) {
  const Config c = code_config();
  EXPECT_THROW(steps_width_lower_bound(c, 1.0, 0), InputError);
  EXPECT_THROW(steps_width_lower_bound(c, -1.0, 3), InputError);
  BoundOptions o;
  o.reach_step = 0.0;
  EXPECT_THROW(steps_width_lower_bound(c, 1.0, 3, o), InputError);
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
