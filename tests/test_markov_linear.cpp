// The linearised transitions of the Markov chain (detail/markov_linear.hpp)
// and the sums of uniforms under them (detail/uniform_sum.hpp): each bound
// is tried against sampled double-precision steps.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/detail/markov_linear.hpp"
#include "ipwalk/detail/uniform_sum.hpp"
#include "ipwalk/markov.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

using detail::ChainItem;
using detail::ChainRow;
using detail::LandingBounds;
using detail::LinearBox;
using detail::UniformSum;

/// The same inclusion-exclusion in long double (64-bit significand): a
/// reference for the double evaluation's rounding error.
long double cdf_long(const std::vector<double>& a, long double s) {
  const auto n = static_cast<int>(a.size());
  if (n == 0) return s >= 0.0L ? 1.0L : 0.0L;  // the point mass at 0
  long double acc = 0.0L, product = 1.0L, factorial = 1.0L;
  for (int i = 0; i < n; ++i) {
    product *= a[static_cast<std::size_t>(i)];
    factorial *= i + 1;
  }
  for (int m = 0; m < (1 << n); ++m) {
    long double shift = 0.0L, sign = 1.0L;
    for (int i = 0; i < n; ++i)
      if (m & (1 << i)) {
        shift += a[static_cast<std::size_t>(i)];
        sign = -sign;
      }
    if (s > shift) acc += sign * std::pow(s - shift, static_cast<long double>(n));
  }
  return std::clamp(acc / (factorial * product), 0.0L, 1.0L);
}

TEST(UniformSum, MatchesMonteCarloAndItsRoundingBound) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 60; ++trial) {
    const int n = trial % 5;
    std::vector<double> a;
    for (int i = 0; i < n; ++i) a.push_back(std::pow(10.0, std::uniform_real_distribution<double>(-2.5, 0.5)(rng)));
    const UniformSum sum(a);
    double total = 0.0;
    for (double x : a) total += x;
    EXPECT_EQ(sum.cdf(-1e-300), 0.0);
    EXPECT_EQ(sum.cdf(sum.total()), 1.0);
    EXPECT_GE(sum.total(), total);
    // Monte Carlo of the sum at 15 points, and the long-double formula.
    constexpr int kSamples = 100000;
    std::vector<double> samples(kSamples);
    for (double& x : samples) {
      x = 0.0;
      for (double w : a) x += std::uniform_real_distribution<double>(0.0, w)(rng);
    }
    std::sort(samples.begin(), samples.end());
    double previous = 0.0;
    for (int k = 0; k <= 14; ++k) {
      const double s = total * k / 14.0;
      const double f = sum.cdf(s);
      EXPECT_GE(f, previous) << "not monotone";
      previous = f;
      const double mc = static_cast<double>(std::upper_bound(samples.begin(), samples.end(), s) - samples.begin()) / kSamples;
      EXPECT_NEAR(f, mc, 5.0 * std::sqrt(0.25 / kSamples) + sum.error()) << "trial " << trial << " s " << s;
      EXPECT_LE(std::abs(static_cast<long double>(f) - cdf_long(a, s)), sum.error() + 1e-18L) << "trial " << trial;
    }
  }
  EXPECT_THROW(UniformSum({1.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(UniformSum({1.0, 1.0, 1.0, 1.0, 1.0}), std::invalid_argument);
}

/// The batch CDF (the chain's landing loops) is the scalar one bitwise, for
/// every term count, at points in order and out of it, at and beyond both
/// ends of the support, and at NaN.
TEST(UniformSum, BatchCdfIsTheScalarCdfBitwise) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 400; ++trial) {
    std::vector<double> a(static_cast<std::size_t>(trial % 5));
    for (double& x : a) x = std::pow(10.0, -4.0 * unit(rng));
    const UniformSum sum(a);
    std::vector<double> s(1 + trial % 97);
    for (double& x : s) x = (1.4 * unit(rng) - 0.2) * std::max(sum.total(), 1.0);
    if (trial % 2 == 0) std::sort(s.begin(), s.end());
    if (trial % 7 == 0) s.front() = std::nan("");
    if (trial % 11 == 0) s.back() = sum.total();
    if (trial % 13 == 0) s.back() = 0.0;
    std::vector<double> out(s.size(), -1.0);
    sum.cdf(s.data(), out.data(), s.size());
    for (std::size_t i = 0; i < s.size(); ++i)
      EXPECT_EQ(std::bit_cast<std::uint64_t>(out[i]), std::bit_cast<std::uint64_t>(sum.cdf(s[i])))
          << "trial " << trial << " s " << s[i] << ": " << out[i] << " vs " << sum.cdf(s[i]);
  }
}

/// The chain's state of a next speed (bin_of): bins 0..N-1, exit N.
int state_of(const std::vector<double>& edges, double w) {
  const int n = static_cast<int>(edges.size()) - 1;
  if (w > edges.back()) return n;
  const auto it = std::upper_bound(edges.begin(), edges.end(), w);
  return std::clamp(static_cast<int>(it - edges.begin()) - 1, 0, n - 1);
}

/// Random boxes of random bins: for a fixed true speed (and, where it is not
/// random, a fixed leg-length error) at the box's corners, the sampled law of the step lies within
/// the bounds: P(no fall, state <= j) between lower[j] and upper[j].
void check_landing_bounds(const Config& c, const ControllerTable& table, bool leg_random, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Disturbance& d = c.disturbance;
  const int bins = 200;
  std::vector<double> edges;
  for (int k = 0; k <= bins; ++k) edges.push_back(c.limits.speed_max * k / bins);
  const auto part = [&](double half, int pieces) {
    const int k = static_cast<int>(rng() % static_cast<unsigned>(pieces));
    return Interval(-half + 2 * half * k / pieces, k == pieces - 1 ? half : -half + 2 * half * (k + 1) / pieces);
  };
  const auto uniform = [&](const Interval& x) { return std::uniform_real_distribution<double>(x.lower(), x.upper())(rng); };
  int checked = 0;
  for (int b = 0; b < 40; ++b) {
    const int bin = 20 + static_cast<int>(rng() % 170);
    LinearBox box{Interval(edges[static_cast<std::size_t>(bin)], edges[static_cast<std::size_t>(bin) + 1]),
                  part(d.leg_length, 4), part(d.push_off, 2), part(d.step_angle, 4), part(d.speed, 6), leg_random};
    LandingBounds bounds(edges);
    if (!bounds.add_linear(c, table, box, false)) continue;
    const auto [lower, upper] = bounds.bounds();
    // The adversarial errors at their corners, where the bounds are tested hardest.
    for (int fixed = 0; fixed < 4; ++fixed) {
      const double w = fixed & 1 ? box.speed.upper() : box.speed.lower();
      const double dl = fixed & 2 ? box.leg.upper() : box.leg.lower();
      constexpr int kSamples = 6000;
      std::vector<int> count(static_cast<std::size_t>(bins) + 1, 0);
      for (int k = 0; k < kSamples; ++k) {
        const DisturbanceSample<double> x{leg_random ? uniform(box.leg) : dl, uniform(box.push_off),
                                          uniform(box.step_angle), uniform(box.speed_error)};
        const Step<double> s = closed_loop_step(table, c.walker, w, x);
        if (!first_failure(s)) ++count[static_cast<std::size_t>(state_of(edges, s.speed_next))];
      }
      const double tolerance = 4.5 * std::sqrt(0.25 / kSamples);
      int cumulative = 0;
      for (std::size_t j = 0; j < count.size(); ++j) {
        cumulative += count[j];
        const double p = static_cast<double>(cumulative) / kSamples;
        ASSERT_GE(p, lower[j] - tolerance) << "box " << b << " state " << j << " w " << w;
        ASSERT_LE(p, upper[j] + tolerance) << "box " << b << " state " << j << " w " << w;
      }
      ++checked;
    }
    // The rows are probability laws over the chain's states.
    const LandingBounds::Rows rows = bounds.rows();
    for (const ChainRow* r : {&rows.pessimistic, &rows.optimistic}) {
      double sum = r->deficit;
      for (const ChainItem& it : r->items) {
        sum += it.mass;
        EXPECT_TRUE((it.lo == bins + 1 && it.hi == bins + 1) || (0 <= it.lo && it.lo <= it.hi && it.hi <= bins));
      }
      EXPECT_NEAR(sum, 1.0, 1e-9);
    }
  }
  EXPECT_GT(checked, 60);
}

TEST(LandingBounds, SampledStepsLieWithinTheBounds) {
  const Config c = testing::paper_config();
  check_landing_bounds(c, testing::deadbeat_table(c, 1.279, 0.3, 12), false, 3);
  check_landing_bounds(scaled(c, 2.0), testing::deadbeat_table(c, 1.0, 0.25, 7), false, 4);
  check_landing_bounds(scaled(c, 2.0), testing::constant_table(c, 6.0, 0.3), true, 5);
}

/// Bounds tight enough to mean something: at twice the box, a sub-box's
/// CDF bounds are closer than its whole range (the boxes method's spread).
TEST(LandingBounds, NarrowerThanTheBoxRange) {
  const Config c = scaled(testing::paper_config(), 2.0);
  const ControllerTable table = testing::deadbeat_table(testing::paper_config(), 1.0, 0.25, 7);
  const Disturbance& d = c.disturbance;
  std::vector<double> edges;
  for (int k = 0; k <= 2000; ++k) edges.push_back(c.limits.speed_max * k / 2000);
  const LinearBox box{Interval(edges[700], edges[701]), Interval(0.0, d.leg_length / 3), Interval(-d.push_off, d.push_off),
                      Interval(0.0, d.step_angle / 3), Interval(0.0, d.speed / 4), false};
  LandingBounds bounds(edges);
  ASSERT_TRUE(bounds.add_linear(c, table, box, false));
  const auto [lower, upper] = bounds.bounds();
  const auto first = [](const std::vector<double>& f, double level) {
    return std::find_if(f.begin(), f.end(), [&](double x) { return x >= level; }) - f.begin();
  };
  // The median's horizontal gap against the 1 %-99 % spread of the law.
  const double gap = static_cast<double>(first(lower, 0.5 * lower.back()) - first(upper, 0.5 * lower.back()));
  const double spread = static_cast<double>(first(lower, 0.99 * lower.back()) - first(upper, 0.01 * lower.back()));
  EXPECT_LT(gap, 0.5 * spread) << "gap " << gap << " spread " << spread;
}

}  // namespace
}  // namespace ipwalk
