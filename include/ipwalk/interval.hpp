// Outward-rounded interval arithmetic (Boost.Interval) and certified
// enclosures of the step map over boxes of speed, push-off, step angle and
// leg length.
#pragma once

#include <array>
#include <cmath>
#include <limits>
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
    const double r = x - (std::abs(x) * 0x1p-52 + std::numeric_limits<double>::denorm_min());
    return std::isnan(r) ? x : r;
  }
  static double up(double x) {
    const double r = x + (std::abs(x) * 0x1p-52 + std::numeric_limits<double>::denorm_min());
    return std::isnan(r) ? x : r;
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

/// The certified interval type of ipwalk.
using Interval = boost::numeric::interval<
    double, boost::numeric::interval_lib::policies<
                boost::numeric::interval_lib::save_state_nothing<OutwardRounding>,
                boost::numeric::interval_lib::checking_base<double>>>;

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

/// An interval with enclosures of its derivatives with respect to the step
/// angle and the leg length: the same templated step map, evaluated with it,
/// bounds the slopes over a box (for the mean-value form).
using DualInterval = ceres::Jet<Interval, 2>;

/// Midpoint, so that templates written on scalar_value (table lookup) accept
/// intervals; callers pass degenerate intervals where the point matters.
inline double scalar_value(const Interval& x) { return 0.5 * (x.lower() + x.upper()); }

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

/// Certified enclosure of one step over a StepBox.
struct StepEnclosure {
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  /// Contains w_next for every point of the box at which the step is fall-free.
  /// Empty (lower > upper) when no such point can exist.
  double next_lo = std::numeric_limits<double>::infinity();
  double next_hi = -std::numeric_limits<double>::infinity();
  /// Bounds on each signed failure margin over the box.
  /// Start as the identity of merge(): no box enclosed yet.
  std::array<double, kFailureModeCount> margin_lo = {kInf, kInf, kInf, kInf};
  std::array<double, kFailureModeCount> margin_hi = {-kInf, -kInf, -kInf, -kInf};

  ModeStatus status(FailureMode mode) const;
  /// True when every failure mode is excluded: every step from the box is fall-free.
  bool fall_free() const;
  /// True when some mode is certain: every step from the box falls.
  bool falls() const;
  bool next_empty() const { return next_lo > next_hi; }
  /// Union with another enclosure (hull of next speeds, extremes of margins).
  void merge(const StepEnclosure& other);
};

/// How hard enclose_step works for tightness.
struct EnclosureOptions {
  int angle_pieces = 2;  ///< initial uniform split of the step-angle interval
  int leg_pieces = 1;    ///< initial uniform split of the leg-length interval
  int max_depth = 3;     ///< extra bisections of a piece whose modes are undecided
};

/// Certified enclosure of the step over `box`. Speed and push-off are handled
/// exactly by monotonicity (corner evaluation) wherever the step angle lies in
/// (0, 45 deg); step angle and leg length by the mean-value form (slopes from
/// DualInterval), intersected with the natural interval extension. Outside
/// (0, 45 deg) the natural extension over the whole box is used. Step angle
/// and leg length are split and, where a mode is undecided, bisected further.
StepEnclosure enclose_step(const StepBox& box, const Walker& walker,
                           const EnclosureOptions& options = {});

/// True when every angle of `step_angle` lies strictly inside (0, 45 deg),
/// where w_next and the margins are monotone in speed and push-off.
bool monotone_angle(const Interval& step_angle);

/// One (step-angle, leg-length) piece, prepared for corner enclosures: its
/// geometry with slopes, and its geometry at the piece's centre. The engine
/// prepares each piece once and sweeps speed and push-off over it.
struct AnglePiece {
  StepGeometry<DualInterval> over;  ///< over the whole piece, with slopes
  StepGeometry<Interval> center;    ///< at the centre (thin intervals)
  Interval angle_offset;            ///< piece step angle - centre
  Interval leg_offset;              ///< piece leg length - centre
  Interval step_angle;              ///< the piece itself
  Interval leg_length;
  bool monotone = false;            ///< monotone_angle(piece step angle)
};
AnglePiece prepare_piece(const Interval& step_angle, const Interval& leg_length, const Walker& walker);

/// The push-off, step-angle and leg-length part of a StepBox, split into
/// prepared pieces: the verifier prepares each measured-speed piece's
/// controls once and encloses the steps of every true-speed cell with them.
struct PreparedControls {
  Interval push_off;
  std::vector<AnglePiece> pieces;
};
PreparedControls prepare_controls(const Interval& push_off, const Interval& step_angle, const Interval& leg_length,
                                  const Walker& walker, const EnclosureOptions& options = {});
/// enclose_step with the controls prepared (the same enclosure).
StepEnclosure enclose_step(const Interval& speed, const PreparedControls& controls, const Walker& walker,
                           const EnclosureOptions& options = {});

/// swing_down at one speed over a piece, in both forms.
struct PieceSwing {
  Swing<DualInterval> over;
  Swing<Interval> center;
  Interval flight_early;  ///< eq. 4's margin at this speed over the piece (no push-off in it)
};
PieceSwing swing_down(double speed, const AnglePiece& piece);

/// Corner enclosure over a monotone piece for true speeds between the two
/// speeds whose swings are given, and the push-off interval. With
/// `next_if_fall_free_only`, the next-speed enclosure is left empty unless
/// the whole box is proved fall-free (the engine needs no more, and saves
/// the work).
StepEnclosure enclose_step_corners(const PieceSwing& slow, const PieceSwing& fast, const Interval& push_off,
                                   const AnglePiece& piece, bool next_if_fall_free_only = false);

}  // namespace ipwalk
