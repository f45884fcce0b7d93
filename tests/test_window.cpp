#include "ipwalk/window.hpp"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/detail/window_lanes.hpp"
#include "ipwalk/interval.hpp"

namespace ipwalk {
namespace {

// Each threshold is the push-off at which its condition holds with equality:
// replay the step there (no push-off error) and read the condition off it.
TEST(Thresholds, AreTheStepSolvedForThePushOff) {
  const Walker walker;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> angle(0.05, 0.5), leg(0.9, 1.02), speed(0.0, 2.2), next(0.2, 2.0);
  for (int i = 0; i < 2000; ++i) {
    const StepGeometry<double> g = step_geometry(angle(rng), leg(rng), walker);
    const double w = speed(rng);
    const SpeedTarget<double> t{w, w, next(rng), next(rng) + 0.3};
    const TargetThresholds<double> x = target_thresholds(t, 0.0, 0.0, g);
    const Swing<double> swing = swing_down(w, g);
    const auto at = [&](double p) { return step(w, p, g); };
    EXPECT_NEAR(at(x.reach).speed_next, t.next_lo, 1e-9);
    EXPECT_NEAR(at(x.overshoot).speed_next, t.next_hi, 1e-9);
    EXPECT_NEAR(at(x.stall).margins[static_cast<int>(FailureMode::fall_back)], 0.0, 1e-9);
    EXPECT_NEAR(heel_strike_margin(swing, x.strike, g), 0.0, 1e-9);
    EXPECT_NEAR(at(x.lift).margins[static_cast<int>(FailureMode::flight_late)], 0.0, 1e-9);
    EXPECT_DOUBLE_EQ(x.flight_early, flight_early_margin(swing, g));
  }
}

// push_off_window divides once per geometry: its window must be, to the bit,
// the extremes of every target's own thresholds (contiguous targets, as the
// engine makes them, share swings; gaps and repeats do not).
TEST(Thresholds, WindowIsTheExtremeOfEachTargetsThresholds) {
  const Walker walker;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(0.05, 0.7), leg(0.9, 1.02), speed(0.0, 2.2), next(-0.1, 2.0),
      error(0.0, 0.8), margin(0.0, 0.05);
  std::uniform_int_distribution<int> count(1, 5);
  for (int i = 0; i < 5000; ++i) {
    const StepGeometry<double> g = step_geometry(angle(rng), leg(rng), walker);
    const double push_error = error(rng), heel_margin = margin(rng);
    std::vector<SpeedTarget<double>> targets;
    double lo = speed(rng);
    for (int k = count(rng); k > 0; --k) {
      const double hi = lo + 0.1 * speed(rng), n = next(rng);
      targets.push_back({lo, hi, n, n + 0.2 + 0.1 * speed(rng)});
      lo = rng() % 3 == 0 ? speed(rng) : hi;  // mostly contiguous
    }
    double least = -std::numeric_limits<double>::infinity(), most = std::numeric_limits<double>::infinity();
    double flight_early = most;
    for (SpeedTarget<double> t : targets) {
      t.next_lo = std::max(t.next_lo, 0.0);
      const TargetThresholds<double> x = target_thresholds(t, push_error, heel_margin, g);
      least = std::max({least, x.reach, x.stall});
      most = std::min({most, x.overshoot, x.strike, x.lift});
      flight_early = std::min(flight_early, x.flight_early);
    }
    const PushOffWindow<double> w = push_off_window<double>(targets, push_error, heel_margin, g);
    ASSERT_EQ(w.least, least) << "case " << i;
    ASSERT_EQ(w.most, most) << "case " << i;
    ASSERT_EQ(w.flight_early, flight_early) << "case " << i;
  }
}

// What the window model offers serves the window: every command inside its
// push-off range, at every corner of D and every speed of the window, steps
// fall-free onto the target; just outside the range some corner does not.
TEST(WindowModel, PushOffRangeServesEveryCornerOfTheWindow) {
  const Config c = testing::paper_config();
  const WindowModel model(c, 64);
  const Disturbance& d = c.disturbance;
  const std::array<SpeedTarget<double>, 1> target = {SpeedTarget<double>{0.9, 0.9 + 2 * d.speed, 1.0, 1.5}};
  int served = 0;
  for (int k = 0; k < model.angles(); ++k) {
    const PushOffRange r = model.push_off_range(k, target);
    if (r.empty()) continue;
    ++served;
    const auto lands = [&](double p) {
      for (double w : {target[0].speed_lo, 0.5 * (target[0].speed_lo + target[0].speed_hi), target[0].speed_hi})
        for (double sp : {-1.0, 1.0})
          for (double sa : {-1.0, 1.0})
            for (double sl : {-1.0, 1.0}) {
              const Step<double> s = step(w, p + sp * d.push_off, model.angle(k) + sa * d.step_angle,
                                          c.walker.leg_length + sl * d.leg_length, c.walker);
              if (first_failure(s) || s.speed_next < target[0].next_lo - 1e-9 || s.speed_next > target[0].next_hi + 1e-9)
                return false;
            }
      return true;
    };
    // Inside the range (at its ends a strict margin is exactly 0).
    for (double f : {0.001, 0.25, 0.5, 0.75, 0.999}) EXPECT_TRUE(lands(r.lo + f * (r.hi - r.lo))) << "angle " << k;
    if (r.lo > 1e-6) {
      EXPECT_FALSE(lands(r.lo - 1e-3)) << "angle " << k;
    }
    if (r.hi < c.limits.push_off_max - 1e-6) {
      EXPECT_FALSE(lands(r.hi + 1e-3)) << "angle " << k;
    }
    // The slack of a command is its distance to the nearer end.
    EXPECT_NEAR(model.slack({0.5 * (r.lo + r.hi), model.angle(k)}, target), r.slack(), 1e-9);
  }
  EXPECT_GT(served, 5);
  EXPECT_TRUE(std::isinf(model.slack({5.0, 0.0}, target)));  // an angle box reaching 0 is not offered
}

// With a safe scale S, a command of the range also serves the window under
// D and keeps every true speed the measurement can come from under S x D
// (the window widened to S dw, in [0, speed_max]) fall-free and inside [0,
// speed_max] at every corner of S x D's actuation box, stepped in double; and
// the margin costs range: some angle's range narrows.
TEST(WindowModel, ASafeScaleKeepsTheWidenedWindowFallFreeUnderTheScaledBox) {
  const Config c = testing::paper_config();
  const double scale = 1.4, smax = c.limits.speed_max;
  const WindowModel plain(c, 64), guarded(c, 64, DesignMargins{0.0, 0.0, scale});
  const Disturbance d = c.disturbance, big = scaled(c.disturbance, scale);
  EXPECT_LT(guarded.angles(), plain.angles());  // angle boxes reaching 0 or 45 deg under S x D are not offered
  int served = 0, narrowed = 0;
  for (const double y : {0.05, 0.6, 1.2, 1.9, 2.5}) {
    const double lo = std::max(0.0, y - d.speed), hi = std::min(smax, y + d.speed);
    const std::array<SpeedTarget<double>, 1> target = {SpeedTarget<double>{lo, hi, 0.0, smax}};
    for (int k = 0; k < guarded.angles(); ++k) {
      const double phi = guarded.angle(k);
      const PushOffRange r = guarded.push_off_range(k, target);
      const Control<double> mid{0.5 * (r.lo + r.hi), phi};
      const double plain_slack = plain.slack(mid, target);
      if (r.empty()) continue;
      ++served;
      EXPECT_GE(plain_slack, 0.0) << y << " " << phi;
      narrowed += plain_slack > r.slack() + 1e-9;
      for (double f : {0.001, 0.5, 0.999}) {
        const double p = r.lo + f * (r.hi - r.lo);
        for (double w = std::max(0.0, y - big.speed); w <= std::min(smax, y + big.speed); w += big.speed / 8)
          for (double sp : {-1.0, 1.0})
            for (double sa : {-1.0, 1.0})
              for (double sl : {-1.0, 1.0}) {
                const Step<double> s = step(w, p + sp * big.push_off, phi + sa * big.step_angle,
                                            c.walker.leg_length + sl * big.leg_length, c.walker);
                ASSERT_FALSE(first_failure(s)) << "y " << y << " angle " << phi << " w " << w;
                ASSERT_LE(s.speed_next, smax + 1e-9) << "y " << y << " angle " << phi << " w " << w;
              }
      }
    }
  }
  EXPECT_GT(served, 20);
  EXPECT_GT(narrowed, 0);
  EXPECT_THROW(WindowModel(c, 64, DesignMargins{0.0, 0.0, 0.9}), std::invalid_argument);
}

// Four angles at once (the vector path where the CPU has AVX2) give
// push_off_range's ranges bit for bit: random targets, contiguous or not,
// served or not, a heel-strike margin, every block of the grid.
TEST(WindowModel, FourAnglesAtOnceAreEachAnglesRangeToTheBit) {
  if (!detail::window_lanes_available()) GTEST_SKIP() << "no vector path on this machine: the scalar loop is used";
  const Config c = testing::paper_config();
  for (const double safe_scale : {1.0, 1.3}) {
  const WindowModel model(c, 96, DesignMargins{0.05, 0.0, safe_scale});
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double smax = c.limits.speed_max;
  int served = 0, compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<SpeedTarget<double>> t;
    // A tenth of the trials reach far above speed_max, where eq. 4 fails.
    const double top = trial % 10 == 0 ? 2.0 * smax : smax;
    double lo = u(rng) * 0.9 * top;
    const int count = 1 + static_cast<int>(u(rng) * 5);
    for (int i = 0; i < count; ++i) {
      const double hi = std::min(top, lo + u(rng) * 0.3);
      const double next_lo = u(rng) < 0.2 ? -0.1 : u(rng) * smax, next_hi = next_lo + u(rng) * 0.8;
      t.push_back({lo, hi, next_lo, next_hi});
      lo = u(rng) < 0.7 ? hi : hi + 0.01;  // mostly contiguous (the swing is shared), sometimes not
    }
    for (int first = 0; first + 3 < model.angles(); ++first) {
      const std::array<PushOffRange, 4> four = model.push_off_ranges(first, t);
      for (int l = 0; l < 4; ++l) {
        const PushOffRange one = model.push_off_range(first + l, t);
        const PushOffRange& lane = four[static_cast<std::size_t>(l)];
        ASSERT_EQ(std::bit_cast<std::uint64_t>(lane.lo), std::bit_cast<std::uint64_t>(one.lo))
            << safe_scale << " " << trial << " " << first + l;
        ASSERT_EQ(std::bit_cast<std::uint64_t>(lane.hi), std::bit_cast<std::uint64_t>(one.hi))
            << safe_scale << " " << trial << " " << first + l;
        served += !one.empty();
        ++compared;
      }
    }
  }
  EXPECT_GT(served, compared / 50) << safe_scale;  // not only empty ranges
  }
}

// The interval evaluation of the thresholds encloses the double one (the
// proved bound and the design engine compute the same thing).
TEST(Thresholds, IntervalEvaluationEnclosesDouble) {
  const Walker walker;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(0.05, 0.5), speed(0.0, 2.2), next(0.2, 2.0);
  for (int i = 0; i < 2000; ++i) {
    const double a = angle(rng), w0 = speed(rng), w1 = w0 + 0.1, lo = next(rng), hi = lo + 0.4;
    const StepGeometry<double> g = step_geometry(a, walker.leg_length, walker);
    const StepGeometry<Interval> gi = step_geometry(Interval(a), Interval(walker.leg_length), walker);
    const std::array<SpeedTarget<double>, 1> t = {SpeedTarget<double>{w0, w1, lo, hi}};
    const std::array<SpeedTarget<Interval>, 1> ti = {
        SpeedTarget<Interval>{Interval(w0), Interval(w1), Interval(lo), Interval(hi)}};
    const PushOffWindow<double> x = push_off_window<double>(t, 0.6, 0.0, g);
    const PushOffWindow<Interval> xi = push_off_window<Interval>(ti, Interval(0.6), Interval(0.0), gi);
    EXPECT_TRUE(boost::numeric::in(x.least, xi.least));
    EXPECT_TRUE(boost::numeric::in(x.most, xi.most));
    EXPECT_TRUE(boost::numeric::in(x.flight_early, xi.flight_early));
  }
}

}  // namespace
}  // namespace ipwalk
