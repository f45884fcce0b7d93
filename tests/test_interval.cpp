#include "ipwalk/interval.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>
#include <random>
#include <string>

#include <gtest/gtest.h>

#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

namespace ipwalk {
namespace {

const Walker kRanger{9.91, 9.81, 0.96};

TEST(OutwardRounding, ArithmeticEnclosesExactResults) {
  const Interval third = Interval(1.0) / Interval(3.0);
  EXPECT_LT(third.lower(), third.upper());
  EXPECT_LE(third.lower(), 1.0L / 3.0L);
  EXPECT_GE(third.upper(), 1.0L / 3.0L);
  const Interval root = sqrt(Interval(2.0));
  EXPECT_LE(static_cast<long double>(root.lower()), std::sqrt(2.0L));
  EXPECT_GE(static_cast<long double>(root.upper()), std::sqrt(2.0L));
}

// down and up move every finite double at least one ulp outward, over all
// magnitudes (subnormals and the largest included), keep the infinities, and
// carry a NaN: the bound is what every rounded operation relies on.
TEST(OutwardRounding, StepsAtLeastOneUlpOutward) {
  std::mt19937_64 rng(11);
  const double max = std::numeric_limits<double>::max(), tiny = std::numeric_limits<double>::denorm_min();
  std::vector<double> xs = {0.0, -0.0, tiny, -tiny, max, -max, std::numeric_limits<double>::min(), 1.0, -1.0};
  for (int i = 0; i < 200000; ++i) {
    // Random bit patterns: every exponent, subnormals included.
    const double x = std::bit_cast<double>(rng());
    if (std::isfinite(x)) xs.push_back(x);
  }
  for (double x : xs) {
    ASSERT_LE(OutwardRounding::down(x), std::nextafter(x, -INFINITY)) << x;
    ASSERT_GE(OutwardRounding::up(x), std::nextafter(x, INFINITY)) << x;
    // ... and not absurdly far: within three ulps (a relative 2^-51 and a subnormal).
    ASSERT_GE(OutwardRounding::down(x), x - (std::abs(x) * 0x1p-51 + 2 * tiny)) << x;
    ASSERT_LE(OutwardRounding::up(x), x + (std::abs(x) * 0x1p-51 + 2 * tiny)) << x;
  }
  for (double inf : {INFINITY, -INFINITY}) {
    EXPECT_EQ(OutwardRounding::down(inf), inf);
    EXPECT_EQ(OutwardRounding::up(inf), inf);
  }
  EXPECT_TRUE(std::isnan(OutwardRounding::down(NAN)));
  EXPECT_TRUE(std::isnan(OutwardRounding::up(NAN)));
}

// ipwalk's interval product against Boost.Interval's own, bit for bit, on
// every sign case, zeros of both signs, infinities, empty (NaN) operands and
// random magnitudes.
TEST(OutwardRounding, ProductIsBoostsToTheBit) {
  const double inf = INFINITY, big = std::numeric_limits<double>::max(), tiny = std::numeric_limits<double>::denorm_min();
  std::vector<double> ends = {0.0, -0.0, 1.0, -1.0, 2.5, -3.0, inf, -inf, big, -big, tiny, -tiny, 1e-300, -1e300};
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> unit(-4.0, 4.0);
  for (int i = 0; i < 40; ++i) ends.push_back(std::ldexp(unit(rng), static_cast<int>(rng() % 200) - 100));
  std::vector<Interval> boxes = {Interval::empty()};
  for (double a : ends)
    for (double b : ends)
      if (a <= b) boxes.emplace_back(a, b);
  const auto same = [](double a, double b) {
    return (std::isnan(a) && std::isnan(b)) || std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
  };
  for (const Interval& x : boxes) {
    for (const Interval& y : boxes) {
      const Interval ours = x * y;
      const Interval boost = boost::numeric::operator*(x, y);
      ASSERT_TRUE(same(ours.lower(), boost.lower()) && same(ours.upper(), boost.upper()))
          << "[" << x.lower() << ", " << x.upper() << "] * [" << y.lower() << ", " << y.upper() << "]: ["
          << ours.lower() << ", " << ours.upper() << "] against Boost's [" << boost.lower() << ", " << boost.upper() << "]";
    }
  }
  // Inside ceres::Jet too (its value and its derivatives).
  const SlopeInterval a(Interval(1.0, 2.0), 0), b(Interval(-3.0, 0.5), 1);
  const SlopeInterval p = a * b;
  const Interval expected = boost::numeric::operator*(Interval(1.0, 2.0), Interval(-3.0, 0.5));
  EXPECT_EQ(p.a.lower(), expected.lower());
  EXPECT_EQ(p.a.upper(), expected.upper());
}

// A thread that flushes subnormals to zero (FTZ or DAZ) gets no certificate:
// the check names the cause; the normal environment passes.
TEST(FloatingPointEnvironment, FlushingSubnormalsIsRefused) {
  EXPECT_NO_THROW(require_subnormals());
#if defined(__SSE2__)
  const unsigned int saved = _mm_getcsr();
  for (const unsigned int mode : {0x8000u /* FTZ */, 0x0040u /* DAZ */}) {
    std::string message;
    _mm_setcsr(saved | mode);
    try {
      require_subnormals();
    } catch (const FloatingPointEnvironmentError& e) {
      message = e.what();
    }
    _mm_setcsr(saved);
    EXPECT_NE(message.find("flushes subnormal"), std::string::npos) << std::hex << mode << ": '" << message << "'";
  }
  EXPECT_NO_THROW(require_subnormals());
#else
  GTEST_SKIP() << "no SSE control register on this CPU";
#endif
}

TEST(OutwardRounding, TrigonometryEnclosesLongDoubleValues) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(-1.5, 1.5), width(0.0, 0.3);
  for (int i = 0; i < 100000; ++i) {
    const double a = angle(rng), b = a + (i % 2 ? 0.0 : width(rng));
    const Interval x(a, b);
    const Interval c = cos(x), s = sin(x);
    for (long double t : {static_cast<long double>(a), static_cast<long double>(b),
                          0.5L * (static_cast<long double>(a) + static_cast<long double>(b))}) {
      ASSERT_LE(static_cast<long double>(c.lower()), std::cos(t));
      ASSERT_GE(static_cast<long double>(c.upper()), std::cos(t));
      ASSERT_LE(static_cast<long double>(s.lower()), std::sin(t));
      ASSERT_GE(static_cast<long double>(s.upper()), std::sin(t));
    }
  }
}

struct RandomBox {
  StepBox box;
  std::array<double, 4> lo, hi;
};

RandomBox random_box(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // Widths from tiny to wide, on log scale; angles may dip below 0.
  const auto width = [&](double max) { return max * std::pow(10.0, -4.0 * unit(rng)); };
  // One box in five has strongly negative push-offs, where the post-strike
  // speed can turn negative at a corner (a case monotonicity must not fake).
  const double p0 = unit(rng) < 0.2 ? -30.0 * unit(rng) : -1.0 + 14.0 * unit(rng);
  const double w0 = 2.6 * unit(rng), a0 = -0.06 + 0.62 * unit(rng),
               l0 = 0.9 + 0.12 * unit(rng);
  RandomBox r;
  r.lo = {w0, p0, a0, l0};
  r.hi = {w0 + width(0.4), p0 + width(p0 < -1.0 ? 30.0 : 2.0), a0 + width(0.1), l0 + width(0.1)};
  r.box = StepBox{Interval(r.lo[0], r.hi[0]), Interval(r.lo[1], r.hi[1]), Interval(r.lo[2], r.hi[2]),
                  Interval(r.lo[3], r.hi[3])};
  return r;
}

// 10^4 random boxes x 100 random points = 10^6 points: every double step lies
// inside the enclosure and every proved margin sign agrees.
TEST(EncloseStep, RandomPointsLieInsideEnclosures) {
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  long long checked_next = 0, excluded = 0, certain = 0;
  for (int b = 0; b < 10000; ++b) {
    const RandomBox r = random_box(rng);
    const StepEnclosure e = enclose_step(r.box, kRanger);
    for (int k = 0; k < 100; ++k) {
      double x[4];
      for (int i = 0; i < 4; ++i) {
        // Include the box faces: a third of the coordinates sit on a bound.
        const double u = unit(rng);
        x[i] = u < 0.15 ? r.lo[i] : u > 0.85 ? r.hi[i] : r.lo[i] + (r.hi[i] - r.lo[i]) * unit(rng);
      }
      const Step<double> s = step(x[0], x[1], x[2], x[3], kRanger);
      bool fall_free = true;
      for (FailureMode mode : kFailureModes) {
        const auto m = static_cast<std::size_t>(mode);
        const double margin = s.margins[m];
        ASSERT_GE(margin, e.margin_lo[m]) << "box " << b << " mode " << to_string(mode);
        ASSERT_LE(margin, e.margin_hi[m]) << "box " << b << " mode " << to_string(mode);
        if (e.status(mode) == ModeStatus::excluded) {
          ASSERT_GT(margin, 0.0);
          ++excluded;
        }
        if (e.status(mode) == ModeStatus::certain) {
          ASSERT_LE(margin, 0.0);
          ++certain;
        }
        fall_free = fall_free && margin > 0.0;
      }
      if (fall_free) {
        ASSERT_GE(s.speed_next, e.next_lo) << "box " << b;
        ASSERT_LE(s.speed_next, e.next_hi) << "box " << b;
        ++checked_next;
      }
    }
  }
  // The test must exercise all outcomes, not pass vacuously.
  EXPECT_GT(checked_next, 100000);
  EXPECT_GT(excluded, 100000);
  EXPECT_GT(certain, 1000);
}

/// A random command segment: starting push-off and angle uniform in
/// `push` and `angle`, moving along it by up to +-half `push_change` and
/// `angle_change` (not at all in 30 % of cases), with errors up to D's size.
CommandSegment random_segment(std::mt19937_64& rng, std::array<double, 2> push, std::array<double, 2> angle,
                              double push_change, double angle_change) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  CommandSegment seg;
  const double p0 = push[0] + (push[1] - push[0]) * unit(rng), a0 = angle[0] + (angle[1] - angle[0]) * unit(rng);
  const double dp = unit(rng) < 0.3 ? 0.0 : push_change * (unit(rng) - 0.5);
  const double da = unit(rng) < 0.3 ? 0.0 : angle_change * (unit(rng) - 0.5);
  seg.start = {Interval(p0), Interval(a0)};
  seg.end = {Interval(p0 + dp), Interval(a0 + da)};
  const double ep = 0.7 * unit(rng), ea = 0.03 * unit(rng), el = 0.05 * unit(rng);
  seg.push_error = Interval(-ep, ep);
  seg.angle_error = Interval(-ea, ea);
  seg.leg_length = Interval(0.96 - el, 0.96 + el);
  return seg;
}

// A command moving along a segment, asked about a part of it (what the
// verifier does at a cell's window edges): every step of that part lies inside
// the enclosure. Found unsound once (choices made at one end of the segment
// reused at the other); here are the reproducers plus 4000 random segments.
TEST(SegmentEnclosure, PartsOfAMovingCommandAreEnclosed) {
  std::mt19937_64 rng(4242);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto check = [&](const CommandSegment& seg, const Interval& speeds, const Interval& speed,
                         const Interval& position, int depth) {
    const StepEnclosure e = SegmentEnclosure(seg, kRanger, speeds, depth).enclose(speed, position);
    for (int k = 0; k < 400; ++k) {
      const auto pick = [&](const Interval& x) {
        const double u = unit(rng);
        return u < 0.2 ? x.lower() : u > 0.8 ? x.upper() : x.lower() + (x.upper() - x.lower()) * unit(rng);
      };
      const double s = pick(position), w = pick(speed);
      const double p = seg.start.push_off.lower() + s * (seg.end.push_off.lower() - seg.start.push_off.lower()) +
                       pick(seg.push_error);
      const double a = seg.start.step_angle.lower() + s * (seg.end.step_angle.lower() - seg.start.step_angle.lower()) +
                       pick(seg.angle_error);
      const Step<double> st = step(w, p, a, pick(seg.leg_length), kRanger);
      bool fall_free = true;
      for (std::size_t m = 0; m < kFailureModeCount; ++m) {
        ASSERT_GE(st.margins[m], e.margin_lo[m]) << "mode " << m << " at s " << s << " w " << w;
        fall_free = fall_free && st.margins[m] > 0.0;
      }
      if (fall_free) {
        ASSERT_GE(st.speed_next, e.next_lo) << "s " << s << " w " << w;
        ASSERT_LE(st.speed_next, e.next_hi) << "s " << s << " w " << w;
      }
    }
  };
  // The reproducers of the soundness campaign.
  CommandSegment wide;
  wide.start = {Interval(0.00050882546033578129), Interval(0.25287931460533269)};
  wide.end = {Interval(0.00020826259900327685), Interval(0.50548571765681849)};
  wide.push_error = Interval(-0.63051202191460676, 6.6594091562793435e-07);
  wide.leg_length = Interval(0.91230378346865648, 1.0194716328004771);
  check(wide, Interval(1.9273481555731493, 2.0301821259789214), Interval(2.0285116154421323, 2.0290817708046345),
        Interval(0.84861511488342423, 0.91666380292347915), 0);
  CommandSegment d_sized;
  d_sized.start = {Interval(5.292287969306582), Interval(0.42399529169962191)};
  d_sized.end = {Interval(5.144143430096631), Interval(0.42463037131184894)};
  d_sized.push_error = Interval(-0.6082383094018332, 0.6082383094018332);
  d_sized.angle_error = Interval(-0.02617993877991494, 0.02617993877991494);
  d_sized.leg_length = Interval(0.912, 1.008);
  const Interval speeds(0.88753006129640311, 1.1601041945179742);
  check(d_sized, speeds, speeds, Interval(0.065077280465370174), 4);
  // Random segments: command changes from none to large, errors of D's size
  // or smaller, sub-ranges of positions and speeds.
  for (int i = 0; i < 4000; ++i) {
    const CommandSegment seg = random_segment(rng, {0.0, 12.0}, {0.03, 0.53}, 4.0, 0.2);
    const double w0 = 2.4 * unit(rng), w1 = w0 + 0.3 * unit(rng);
    const double c0 = w0 + (w1 - w0) * unit(rng), c1 = c0 + (w1 - c0) * unit(rng) * 0.1;
    const double s0 = unit(rng), s1 = s0 + (1.0 - s0) * unit(rng);
    check(seg, Interval(w0, w1), Interval(c0, c1), unit(rng) < 0.5 ? Interval(0.0, 1.0) : Interval(s0, s1),
          static_cast<int>(5 * unit(rng)));
  }
}

// The outline (the verifier's quick test, used where it adds nothing to a
// cell's enclosure) must hold every step from the speeds asked about, at any
// position along the segment: margins from the floors proved over all of the
// segment's speeds, next speeds between the chords of the anchors widened by
// the curvature. Random segments, speed sub-ranges touching the anchors and
// the ends, and points pushed to the corners of the box.
TEST(SegmentEnclosure, OutlinesHoldEveryStep) {
  std::mt19937_64 rng(2718);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int proved = 0, checked_next = 0, close = 0;
  for (int i = 0; i < 3000; ++i) {
    const CommandSegment seg = random_segment(rng, {2.0, 10.0}, {0.1, 0.45}, 2.0, 0.1);
    const double p0 = seg.start.push_off.lower(), dp = seg.end.push_off.lower() - p0;
    const double a0 = seg.start.step_angle.lower(), da = seg.end.step_angle.lower() - a0;
    const double w0 = 0.2 + 2.2 * unit(rng), w1 = w0 + 0.4 * unit(rng);
    const SegmentEnclosure enclosure(seg, kRanger, Interval(w0, w1), static_cast<int>(5 * unit(rng)));
    for (int c = 0; c < 4; ++c) {
      // Sub-ranges of the speeds: at an end, around the middle anchor, anywhere.
      const double u = unit(rng), v = 0.1 * unit(rng);
      const double mid = 0.5 * (w0 + w1);
      const double c0 = c == 0 ? w0 : c == 1 ? std::max(w0, mid - v * (w1 - w0)) : w0 + (w1 - w0) * u;
      const double c1 = c == 0 ? w0 + (w1 - w0) * v : c == 1 ? mid : c == 2 ? w1 : std::min(w1, c0 + (w1 - w0) * v);
      const Interval speed(c0, c1);
      const StepEnclosure e = enclosure.outline(speed);
      if (!e.fall_free()) continue;
      ++proved;
      const StepEnclosure exact = enclosure.enclose(speed);
      ASSERT_TRUE(exact.fall_free()) << "segment " << i;
      close += e.next_hi - exact.next_hi < 0.01 && exact.next_lo - e.next_lo < 0.01;
      for (int k = 0; k < 100; ++k) {
        const auto pick = [&](const Interval& x) {
          const double r = unit(rng);
          return r < 0.25 ? x.lower() : r > 0.75 ? x.upper() : x.lower() + (x.upper() - x.lower()) * unit(rng);
        };
        const double s = pick(Interval(0.0, 1.0)), w = pick(speed);
        const double p = p0 + s * dp + pick(seg.push_error);
        const double a = a0 + s * da + pick(seg.angle_error);
        const Step<double> st = step(w, p, a, pick(seg.leg_length), kRanger);
        for (std::size_t m = 0; m < kFailureModeCount; ++m)
          ASSERT_GT(st.margins[m], e.margin_lo[m]) << "segment " << i << " mode " << m << " s " << s << " w " << w;
        ASSERT_GE(st.speed_next, e.next_lo) << "segment " << i << " s " << s << " w " << w;
        ASSERT_LE(st.speed_next, e.next_hi) << "segment " << i << " s " << s << " w " << w;
        ++checked_next;
      }
    }
  }
  // Not vacuous: most segments are fall-free and get an outline, and it is
  // within 0.01 rad/s of the enclosure in most of them (else the verifier
  // would gain nothing from it).
  EXPECT_GT(proved, 3000);
  EXPECT_GT(checked_next, 300000);
  EXPECT_GT(close, proved * 9 / 10);
}

// Outside the monotone domain or beyond the speeds prepared for, the outline
// proves nothing: the caller then takes the enclosure.
TEST(SegmentEnclosure, OutlinesProveNothingOutsideTheirSpeeds) {
  CommandSegment seg;
  seg.start = seg.end = {Interval(5.0), Interval(0.3)};
  seg.push_error = Interval(-0.6, 0.6);
  seg.angle_error = Interval(-0.026, 0.026);
  seg.leg_length = Interval(0.912, 1.008);
  const SegmentEnclosure enclosure(seg, kRanger, Interval(1.0, 1.3));
  ASSERT_TRUE(enclosure.outline(Interval(1.1, 1.2)).fall_free());
  EXPECT_FALSE(enclosure.outline(Interval(1.2, 1.31)).fall_free());
  EXPECT_FALSE(enclosure.outline(Interval(0.99, 1.1)).fall_free());
  CommandSegment steep = seg;
  steep.start = steep.end = {Interval(5.0), Interval(0.8)};  // beyond 45 degrees: not monotone
  EXPECT_FALSE(SegmentEnclosure(steep, kRanger, Interval(1.0, 1.3)).outline(Interval(1.1, 1.2)).fall_free());
}

// Found by the adversarial review of the outlines: prepared for speeds that
// reach below 0, the floors were taken at the lowest speed, where the margins
// are not least (w- is even in the speed), and the standstill step of this
// segment, which fails in heel strike, was proved fall-free.
TEST(SegmentEnclosure, SpeedsBelowZeroGiveNoFloorsAndNoOutline) {
  CommandSegment s;
  s.start = s.end = {Interval(7.0), Interval(0.3)};
  s.push_error = Interval(0.0);
  s.angle_error = Interval(0.0);
  s.leg_length = Interval(0.96);
  const Walker walker{};
  ASSERT_FALSE(first_failure(step(0.0, 7.0, 0.3, 0.96, walker)) == std::nullopt);
  const SegmentEnclosure e(s, walker, Interval(-1.0, 0.1));
  EXPECT_FALSE(e.enclose(Interval(0.0, 0.1)).fall_free());
  EXPECT_FALSE(e.outline(Interval(0.0, 0.1)).fall_free());
  // From 0 up the same segment gets both, and they hold the failing step out.
  const SegmentEnclosure from_zero(s, walker, Interval(0.0, 0.1));
  EXPECT_FALSE(from_zero.enclose(Interval(0.0, 0.1)).fall_free());
  EXPECT_FALSE(from_zero.outline(Interval(0.0, 0.1)).fall_free());
}

/// The range of w_next over a dense grid of the box: a lower bound on the true range.
std::array<double, 2> sampled_range(const StepBox& box, int n = 9) {
  std::array<double, 2> r = {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  const auto at = [n](const Interval& x, int i) { return x.lower() + (x.upper() - x.lower()) * i / (n - 1); };
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b)
      for (int c = 0; c < n; ++c)
        for (int d = 0; d < n; ++d) {
          const double next = step(at(box.speed, a), at(box.push_off, b), at(box.step_angle, c), at(box.leg_length, d), kRanger).speed_next;
          r[0] = std::min(r[0], next);
          r[1] = std::max(r[1], next);
        }
  return r;
}

TEST(EncloseStep, WidthShrinksWithTheBoxAndStaysCloseToTheTrueRange) {
  double last = std::numeric_limits<double>::infinity();
  for (double h : {0.1, 0.05, 0.025, 0.0125, 0.00625}) {
    const StepBox box{Interval(1.2 - h, 1.2 + h), Interval(6.0 - h, 6.0 + h), Interval(0.3 - h / 10, 0.3 + h / 10),
                      Interval(0.96 - h / 10, 0.96 + h / 10)};
    const StepEnclosure e = enclose_step(box, kRanger);
    const auto truth = sampled_range(box);
    const double width = e.next_hi - e.next_lo;
    EXPECT_LE(e.next_lo, truth[0]);
    EXPECT_GE(e.next_hi, truth[1]);
    EXPECT_LT(width, 1.1 * (truth[1] - truth[0])) << "overestimation at h = " << h;
    EXPECT_LT(width, 0.6 * last) << "roughly halves with the box";
    last = width;
  }
}

TEST(EncloseStep, CornerEvaluationIsTighterThanNaturalExtension) {
  const StepBox box{Interval(1.0, 1.3), Interval(4.0, 5.5), Interval(0.25, 0.3), Interval(0.93, 0.99)};
  const StepEnclosure tight = enclose_step(box, kRanger);
  const Step<Interval> natural = step(box.speed, box.push_off, box.step_angle, box.leg_length, kRanger);
  EXPECT_TRUE(tight.fall_free());
  EXPECT_GE(tight.next_lo, natural.speed_next.lower());
  EXPECT_LE(tight.next_hi, natural.speed_next.upper());
  EXPECT_LT(tight.next_hi - tight.next_lo, 0.8 * boost::numeric::width(natural.speed_next));
  const auto truth = sampled_range(box);
  EXPECT_LT(tight.next_hi - tight.next_lo, 1.1 * (truth[1] - truth[0]));
}

// A box whose slow, weak corner pushes the post-strike speed negative: the
// radicand of eq. 3 is positive there again, but that corner is no bound for
// the fall-free points just above the fall-back limit, whose next speed is
// near 0. The enclosure must still contain them.
TEST(EncloseStep, NegativeSpeedAfterStrikeDoesNotFakeALowerBound) {
  const StepBox box{Interval(0.0, 1.0), Interval(-30.0, 5.0), Interval(0.30, 0.31), Interval(0.95, 0.96)};
  const StepEnclosure e = enclose_step(box, kRanger);
  double least = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= 200; ++i)
    for (int j = 0; j <= 400; ++j) {
      const Step<double> s = step(1.0 * i / 200, -30.0 + 35.0 * j / 400, 0.305, 0.955, kRanger);
      if (!first_failure(s)) least = std::min(least, s.speed_next);
    }
  ASSERT_LT(least, 0.2);  // such points exist
  EXPECT_LE(e.next_lo, least);
}

TEST(EncloseStep, NegativeAnglesAreNeverProvedSafe) {
  const StepBox box{Interval(1.0, 1.1), Interval(3.0, 4.0), Interval(-0.02, 0.03), Interval(0.95, 0.97)};
  const StepEnclosure e = enclose_step(box, kRanger);
  EXPECT_FALSE(e.fall_free());
  EXPECT_NE(e.status(FailureMode::heel_strike), ModeStatus::excluded);
}

/// An enclosure proving every mode excluded with next speeds [1, 2].
StepEnclosure proved() {
  StepEnclosure e;
  e.margin_lo.fill(0.5);
  e.margin_hi.fill(1.0);
  e.next_lo = 1.0;
  e.next_hi = 2.0;
  return e;
}

TEST(StepEnclosure, NothingEnclosedProvesNothing) {
  const StepEnclosure empty;  // the identity of merge: no box enclosed
  EXPECT_FALSE(empty.fall_free());
  EXPECT_FALSE(empty.falls());
  for (FailureMode m : kFailureModes) EXPECT_EQ(empty.status(m), ModeStatus::undecided) << to_string(m);
  EXPECT_TRUE(proved().fall_free());
  StepEnclosure merged;
  merged.merge(proved());
  EXPECT_TRUE(merged.fall_free());
}

TEST(StepEnclosure, NanMarginsAndSpeedsAreUnknownWhereverTheyEnter) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (FailureMode m : kFailureModes) {
    const auto k = static_cast<std::size_t>(m);
    for (int side = 0; side < 2; ++side) {
      StepEnclosure bad = proved();
      (side ? bad.margin_hi : bad.margin_lo)[k] = nan;
      EXPECT_FALSE(bad.fall_free()) << to_string(m) << " side " << side;
      EXPECT_EQ(bad.status(m), ModeStatus::undecided);
      // NaN on either side of a merge, in either order.
      for (int order = 0; order < 2; ++order) {
        StepEnclosure e = order ? proved() : bad;
        e.merge(order ? bad : proved());
        EXPECT_FALSE(e.fall_free()) << to_string(m) << " side " << side << " order " << order;
        EXPECT_EQ(e.status(m), ModeStatus::undecided);
      }
    }
    // A NaN top never makes a mode certain.
    StepEnclosure open = proved();
    open.margin_lo[k] = -1.0;
    open.margin_hi[k] = nan;
    EXPECT_FALSE(open.falls());
  }
  for (int which = 0; which < 2; ++which) {
    StepEnclosure bad = proved();
    (which ? bad.next_hi : bad.next_lo) = nan;
    StepEnclosure e = proved();
    e.merge(bad);
    EXPECT_EQ(e.next_lo, 0.0);
    EXPECT_EQ(e.next_hi, std::numeric_limits<double>::infinity());
  }
}

TEST(EncloseStep, NanInputsProveNothing) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::array<StepBox, 4> boxes = {{
      {Interval(nan, nan), Interval(3.0, 4.0), Interval(0.2, 0.21), Interval(0.95, 0.96)},
      {Interval(1.0, 1.1), Interval(nan, nan), Interval(0.2, 0.21), Interval(0.95, 0.96)},
      {Interval(1.0, 1.1), Interval(3.0, 4.0), Interval(nan, nan), Interval(0.95, 0.96)},
      {Interval(1.0, 1.1), Interval(3.0, 4.0), Interval(0.2, 0.21), Interval(nan, nan)},
  }};
  for (const StepBox& box : boxes) {
    const StepEnclosure e = enclose_step(box, kRanger);
    EXPECT_FALSE(e.fall_free());
    EXPECT_FALSE(e.falls());
  }
}

}  // namespace
}  // namespace ipwalk
