// Outward-rounded interval arithmetic (Boost.Interval) and certified
// enclosures of the step map over boxes of speed, push-off, step angle and
// leg length.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <vector>

#include <Eigen/Core>
#include <boost/numeric/interval.hpp>

#include "ipwalk/model.hpp"

namespace ipwalk {

/// Boost.Interval rounding policy that never touches the FPU rounding mode:
/// every operation is computed in round-to-nearest (error <= 1/2 ulp for the
/// IEEE operations +, -, *, /, sqrt) and then pushed one ulp outward. The
/// C library's cos and sin are not correctly rounded, so their results are
/// pushed `kTranscendentalUlps` ulps outward and clamped to [-1, 1]. Being
/// stateless it is thread-safe and immune to -O2 reordering of fesetround.
struct OutwardRounding {
  static constexpr int kTranscendentalUlps = 4;

  /// At least one ulp below / above x (x finite): |x| 2^-52 is between one
  /// and two ulps of x, and the difference rounds to a representable value
  /// at least one ulp away; the smallest subnormal covers x near 0. Cheaper
  /// than std::nextafter and as sound for bounding a round-to-nearest result.
  static double down(double x) {
    return x - (std::min(std::abs(x), std::numeric_limits<double>::max()) * 0x1p-52 +
                std::numeric_limits<double>::denorm_min());
  }
  static double up(double x) {
    return x + (std::min(std::abs(x), std::numeric_limits<double>::max()) * 0x1p-52 +
                std::numeric_limits<double>::denorm_min());
  }
  static double down(double x, int ulps) {
    for (int i = 0; i < ulps; ++i) x = down(x);
    return x;
  }
  static double up(double x, int ulps) {
    for (int i = 0; i < ulps; ++i) x = up(x);
    return x;
  }

  void init() {}
  template <class U>
  double conv_down(const U& v) {
    const double d = static_cast<double>(v);
    return static_cast<U>(d) == v ? d : down(d);
  }
  template <class U>
  double conv_up(const U& v) {
    const double d = static_cast<double>(v);
    return static_cast<U>(d) == v ? d : up(d);
  }
  double add_down(double x, double y) { return down(x + y); }
  double add_up(double x, double y) { return up(x + y); }
  double sub_down(double x, double y) { return down(x - y); }
  double sub_up(double x, double y) { return up(x - y); }
  double mul_down(double x, double y) { return down(x * y); }
  double mul_up(double x, double y) { return up(x * y); }
  double div_down(double x, double y) { return down(x / y); }
  double div_up(double x, double y) { return up(x / y); }
  double median(double x, double y) { return 0.5 * x + 0.5 * y; }
  double sqrt_down(double x) { return x <= 0.0 ? 0.0 : std::fmax(0.0, down(std::sqrt(x))); }
  double sqrt_up(double x) { return up(std::sqrt(x)); }
  double int_down(double x) { return std::floor(x); }
  double int_up(double x) { return std::ceil(x); }
  double cos_down(double x) { return std::fmax(-1.0, down(std::cos(x), kTranscendentalUlps)); }
  double cos_up(double x) { return std::fmin(1.0, up(std::cos(x), kTranscendentalUlps)); }
};

/// Every enclosure assumes IEEE arithmetic with subnormals. Throws
/// FloatingPointEnvironmentError when this thread flushes subnormal results
/// or operands to zero (FTZ, DAZ: set at start-up in a process linked with
/// -ffast-math or -Ofast), where outward rounding near zero would not move
/// outward and no enclosure would be a proof. The certifying entry points
/// (verify, the proved bounds, the Markov chain) call it first; worker
/// threads inherit the environment of the thread that starts them.
class FloatingPointEnvironmentError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
void require_subnormals();

/// The certified interval type of ipwalk.
using Interval = boost::numeric::interval<
    double, boost::numeric::interval_lib::policies<
                boost::numeric::interval_lib::save_state_nothing<OutwardRounding>,
                boost::numeric::interval_lib::checking_base<double>>>;

namespace detail {
/// The product where an operand is [0, 0], empty or the endpoint products
/// hold a NaN: never inlined, so that the common case stays small. [0, 0]
/// times a non-empty interval (an unbounded one too) is exactly [+0, +0] in
/// Boost's case analysis: the common case of a Jet's zero derivatives, kept
/// off Boost's nine-way analysis.
[[gnu::noinline]] inline Interval special_product(const Interval& x, const Interval& y) {
  const bool x_zero = x.lower() == 0.0 && x.upper() == 0.0, y_zero = y.lower() == 0.0 && y.upper() == 0.0;
  if ((x_zero && y.lower() <= y.upper()) || (y_zero && x.lower() <= x.upper())) return Interval(0.0, 0.0);
  return boost::numeric::operator*(x, y);
}
}  // namespace detail

/// The product of two intervals: Boost.Interval's bounds to the bit, without
/// its nine-way case analysis on the signs and its out-of-line call (a
/// quarter of a verification's time went there). The least and the greatest
/// of the four endpoint products in round-to-nearest, each pushed outward:
/// OutwardRounding's down and up are monotone, so this is Boost's choice of
/// products. An operand [0, 0] with a non-empty other gives exactly [0, 0],
/// as Boost does. Left to Boost: a NaN operand (empty) or product (0 * inf,
/// where its case analysis picks the meaningful products; also -inf + inf in
/// the test). Found by argument-dependent
/// lookup (ipwalk is an associated namespace of Interval, through its
/// rounding policy) and preferred to Boost's template as a non-template,
/// wherever intervals are multiplied: in ipwalk, in ceres::Jet, in Eigen.
/// tests/test_interval.cpp compares the two bit for bit.
inline Interval operator*(const Interval& x, const Interval& y) {
  const double xl = x.lower(), xu = x.upper(), yl = y.lower(), yu = y.upper();
  const double p0 = xl * yl, p1 = xl * yu, p2 = xu * yl, p3 = xu * yu;
  const bool plain = !std::isnan(p0 + p1 + p2 + p3) && (xl != 0.0 || xu != 0.0) && (yl != 0.0 || yu != 0.0);
  if (!plain) return detail::special_product(x, y);
  return Interval(OutwardRounding::down(std::min(std::min(p0, p1), std::min(p2, p3))),
                  OutwardRounding::up(std::max(std::max(p0, p1), std::max(p2, p3))));
}

}  // namespace ipwalk

// Eigen needs to know the interval type to hold it in ceres::Jet's derivative
// vector (forward-mode derivatives enclosed over boxes).
namespace Eigen {
template <>
struct NumTraits<ipwalk::Interval> : GenericNumTraits<double> {
  using Real = ipwalk::Interval;
  using NonInteger = ipwalk::Interval;
  using Nested = ipwalk::Interval;
  using Literal = double;
  enum { IsComplex = 0, IsInteger = 0, IsSigned = 1, RequireInitialization = 1, ReadCost = 2, AddCost = 8, MulCost = 16 };
};
}  // namespace Eigen

#include <ceres/jet.h>

namespace ipwalk {

/// An interval with enclosures of its derivatives with respect to the applied
/// step angle and the true leg length: the same templated step map,
/// evaluated with it, bounds the slopes over a box. (The true speed and the
/// push-off need none: every quantity is monotone in them, model.hpp.)
using SlopeInterval = ceres::Jet<Interval, 2>;

/// Midpoint, so that templates written on scalar_value (table lookup) accept
/// intervals; callers pass degenerate intervals where the point matters.
inline double scalar_value(const Interval& x) { return 0.5 * (x.lower() + x.upper()); }

/// Both ends finite (an empty interval has NaN ends, so it is not).
inline bool finite(const Interval& x) { return std::isfinite(x.lower()) && std::isfinite(x.upper()); }

/// A box of step inputs: true speed, applied push-off, applied step angle,
/// true leg length.
struct StepBox {
  Interval speed;
  Interval push_off;
  Interval step_angle;
  Interval leg_length;
};

/// What interval evaluation proves about one failure mode over a box.
enum class ModeStatus : int {
  excluded = 0,   ///< the margin is > 0 on the whole box: this mode cannot occur
  undecided = 1,  ///< neither proved nor disproved
  certain = 2,    ///< the margin is <= 0 on the whole box: this mode always occurs
};

/// Certified enclosure of one step over a box of inputs. A NaN anywhere counts
/// as "unknown": it proves nothing (no mode excluded, no mode certain, the
/// next speed unbounded).
struct StepEnclosure {
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  /// Contains w_next for every point of the box at which the step is fall-free.
  /// Empty (lower > upper) when no such point can exist.
  double next_lo = kInf;
  double next_hi = -kInf;
  /// Bounds on each signed failure margin over the box.
  /// Start as the identity of merge(): no box enclosed yet.
  std::array<double, kFailureModeCount> margin_lo = {kInf, kInf, kInf, kInf};
  std::array<double, kFailureModeCount> margin_hi = {-kInf, -kInf, -kInf, -kInf};

  /// A mode's bounds were enclosed (lo <= hi): false for NaN and for the
  /// empty identity, which prove nothing.
  bool enclosed(FailureMode mode) const;
  ModeStatus status(FailureMode mode) const;
  /// True when every failure mode is excluded: every step from the box is fall-free.
  bool fall_free() const;
  /// True when some mode is certain: every step from the box falls.
  bool falls() const;
  bool next_empty() const { return next_lo > next_hi; }
  /// Union with another enclosure (hull of next speeds, extremes of margins;
  /// NaN widens to unbounded).
  void merge(const StepEnclosure& other);
};

/// The applied inputs of a step as a command moving along a straight segment
/// plus an error box, s in [0, 1]:
///   push-off   = start.push_off   + s (end.push_off   - start.push_off)   + e_p, e_p in push_error
///   step angle = start.step_angle + s (end.step_angle - start.step_angle) + e_a, e_a in angle_error
///   leg length in leg_length.
/// A piece of a controller table is one such segment with D's actuation errors;
/// a plain box of inputs has start = end = 0 and the box as its errors.
struct CommandSegment {
  Control<Interval> start{Interval(0.0), Interval(0.0)}, end{Interval(0.0), Interval(0.0)};
  Interval push_error{0.0}, angle_error{0.0}, leg_length{1.0};
};

/// A command segment prepared for enclosures of its steps from a range of
/// true speeds. While every applied angle lies in (0, 45 deg), w_next and
/// each margin are monotone in the true speed and in the push-off error with
/// known signs, so each bound sits on a known face of those two. Along the
/// segment (position s) a bound is taken at both ends of the positions asked
/// about, less the most the quantity can bend between them (|f''| / 8 from
/// second derivatives over the whole box: second order in the change of
/// command, exact for a constant one). In the angle error and the leg length
/// the signs come from interval slopes (SlopeInterval), decided one at a
/// time: a coordinate whose sign is decided sits at its corner, which narrows
/// the slope of the other; where a sign stays undecided the range of true
/// speeds is halved first (a cell then uses only the halves it meets), then
/// the box where the remainder is largest (a small tree per bound), and at a
/// leaf the undecided coordinate gets the mean-value remainder. Corners are evaluated with thin intervals,
/// tight to rounding. The signs are decided once, over every true speed the
/// segment will see, so an enclosure costs a few point evaluations. Outside
/// (0, 45 deg) the natural extension over the whole box is used. Immutable
/// once built: safe to share between threads.
class SegmentEnclosure {
 public:
  /// `speeds`: every true speed enclose() will be asked about. `depth`: how
  /// often a box may be halved for one bound where a sign stays undecided.
  /// `reused`: the segment will be asked about many times: prepare each
  /// margin's floor (a lower bound over all of `speeds`, then taken instead
  /// of evaluating the margin) and outline(); without, outline() proves
  /// nothing (one enclosure costs less so).
  SegmentEnclosure(const CommandSegment& segment, const Walker& walker, const Interval& speeds, int depth = 4,
                   bool reused = true);
  /// Every step from true speeds `speed` (lower >= 0) under the part s in
  /// `position` of the segment (a sub-interval of [0, 1]).
  StepEnclosure enclose(const Interval& speed, const Interval& position = Interval(0.0, 1.0)) const;
  /// A quick enclosure of every step from true speeds `speed` under any
  /// position, looser than enclose(): each margin's least value over all the
  /// speeds the segment was prepared for, and the squared next speed between
  /// the chords of its bounds at a few anchor speeds, widened by its
  /// curvature in the speed. Only where every margin is proved positive over
  /// the whole segment; elsewhere it proves nothing (fall_free() false).
  StepEnclosure outline(const Interval& speed) const;
  const CommandSegment& segment() const { return segment_; }

  /// A part of the (true speed, angle error, leg length) box over which one
  /// bound's signs were decided: the end (0 low, 1 high) of each where it is
  /// attained, the slopes of those left undecided (mean-value remainder), and
  /// the geometry at that corner at both ends of the segment.
  struct Leaf {
    Interval speeds;  ///< the true speeds the decisions hold for
    Interval angle_error, leg_length;
    std::array<int, 2> end{};
    std::array<bool, 2> decided{};
    std::array<Interval, 2> slope;
    std::array<std::uint32_t, 2> corner{};  ///< the geometry at s = 0 and s = 1: indices into corners_
  };

 private:
  static constexpr int kAnchors = 2;  ///< even intervals of `speeds` between the outline's anchors
  struct Memo;  ///< geometries and slopes shared by the bounds while preparing
  void decide(int bound, Leaf& leaf, Memo& memo);
  void split(int bound, Leaf leaf, int depth, Memo& memo);
  struct CornerCache;  ///< geometries at clipped positions, shared by the bounds of one enclose()
  Interval value(int bound, double speed, const Leaf& leaf, const Interval& position, CornerCache* cache) const;
  Interval value_at(int bound, double speed, const Leaf& leaf, double s, bool whole, CornerCache* cache) const;
  StepEnclosure enclose_monotone(const Interval& speed, const Interval& position) const;
  /// One bound over every leaf that holds true speed w.
  Interval extreme(int bound, double w, const Interval& position, CornerCache* cache) const;
  void prepare_floors();
  void prepare_outline();
  /// The chord through `values` (bounds at the anchors) at true speed w,
  /// pushed `half_bend` (w - a)(b - w) outward: above every point's squared
  /// next speed (`above`) or below it.
  double chord_bound(double w, const std::array<double, kAnchors + 1>& values, double half_bend, bool above) const;
  Control<Interval> command_at(const Interval& position) const;

  CommandSegment segment_;
  Walker walker_;
  Interval speeds_;
  bool monotone_ = false;
  bool constant_ = false;           ///< the same command interval at both ends
  Interval push_box_, angle_box_;   ///< hull of the applied inputs
  Interval delta_push_, delta_angle_;
  StepGeometry<Interval> natural_;  ///< over the whole box
  std::array<double, 5> bend_{};    ///< per quantity: the most |d^2/ds^2| over the box
  std::vector<Leaf> leaves_;                ///< bound b's are [first_leaf_[b], first_leaf_[b + 1])
  std::array<std::uint32_t, 7> first_leaf_{};
  /// Per failure mode: a lower bound of its margin over all of `speeds` and
  /// every position (used where positive; -inf before the leaves are built,
  /// and where `speeds` reaches below 0).
  std::array<double, kFailureModeCount> margin_floor_{-StepEnclosure::kInf, -StepEnclosure::kInf, -StepEnclosure::kInf,
                                                      -StepEnclosure::kInf};
  bool outlined_ = false;            ///< the outline below is prepared (every margin floor positive)
  /// The anchor speeds, and the squared next speed's top and bottom at them.
  std::array<double, kAnchors + 1> anchor_speed_{}, anchor_top_{}, anchor_bottom_{};
  /// Half the most -d^2/dw^2 and d^2/dw^2 of the squared next speed over the box, rounded up.
  double half_bend_down_ = 0.0, half_bend_up_ = 0.0;
  std::vector<StepGeometry<Interval>> corners_;  ///< the leaves' corner geometries, each once
};

/// Certified enclosure of the step over `box` (a SegmentEnclosure of the box).
StepEnclosure enclose_step(const StepBox& box, const Walker& walker);

/// True when every angle of `step_angle` lies strictly inside (0, 45 deg),
/// where w_next and the margins are monotone in speed and push-off.
bool monotone_angle(const Interval& step_angle);

}  // namespace ipwalk
