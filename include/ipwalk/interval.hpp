// Outward-rounded interval arithmetic (Boost.Interval) and certified
// enclosures of the step map over boxes of speed, push-off, step angle and
// leg length.
#pragma once

#include <array>
#include <cmath>
#include <limits>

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

  static double down(double x) { return std::nextafter(x, -std::numeric_limits<double>::infinity()); }
  static double up(double x) { return std::nextafter(x, std::numeric_limits<double>::infinity()); }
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
  int angle_pieces = 4;  ///< initial uniform split of the step-angle interval
  int leg_pieces = 2;    ///< initial uniform split of the leg-length interval
  int max_depth = 3;     ///< extra bisections of a piece whose modes are undecided
};

/// Certified enclosure of the step over `box`. Speed and push-off are handled
/// exactly by monotonicity (corner evaluation) wherever the step angle lies in
/// (0, 45 deg); elsewhere by the natural interval extension. Step angle and
/// leg length are split and, where a mode is undecided, bisected further.
StepEnclosure enclose_step(const StepBox& box, const Walker& walker,
                           const EnclosureOptions& options = {});

/// The same, with the geometry (trigonometry of one step-angle x leg-length
/// piece) precomputed; used by the engine, which sweeps speed and push-off
/// over fixed angle pieces. `speed` and `push_off` are handled by corners,
/// which requires every angle in the piece to lie in (0, 45 deg); callers
/// check with monotone_angle().
StepEnclosure enclose_step_corners(const Interval& speed, const Interval& push_off,
                                   const StepGeometry<Interval>& geometry);

/// True when every angle of `step_angle` lies strictly inside (0, 45 deg),
/// where w_next and the margins are monotone in speed and push-off.
bool monotone_angle(const Interval& step_angle);

}  // namespace ipwalk
