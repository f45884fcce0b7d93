// The walker seen through one measurement: which commanded controls keep a
// window of true speeds on target. A controller that sees the measured speed
// y knows only that the true speed lies in [y - dw, y + dw] (intersected with
// whatever it knows already, e.g. that the speed is in the goal set); its
// command K(y) must serve every true speed of that window at once. For a
// commanded step angle, each condition on the step is a threshold on the
// applied push-off (model.hpp, "the step solved for the push-off"), so the
// commanded push-offs that serve a window form an interval, in closed form.
//
// Written once as templates on the scalar type: the design engine evaluates
// them in double precision at the corners of D (a design tool; what it builds
// is certified by the verifier), the proved lower bound of `bounds.hpp` with
// outward-rounded intervals.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <span>
#include <type_traits>
#include <vector>

#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// True speeds [speed_lo, speed_hi] whose next speeds must all lie in
/// [next_lo, next_hi].
template <typename T>
struct SpeedTarget {
  T speed_lo, speed_hi;
  T next_lo, next_hi;
};

/// The thresholds one target sets for one applied step angle and leg length
/// (a geometry), on the commanded push-off p, so that every applied push-off
/// in [p - dp, p + dp] serves it: p >= reach (the slowest speed lands at or
/// above next_lo, eqs. 2-3 inverted), p >= stall (it reaches mid-stance, eq. 6
/// lower), p <= overshoot (the fastest lands at or below next_hi), p <= strike
/// (eq. 5, less `heel_margin`), p <= lift (eq. 6 upper); and eq. 4's margin at
/// the fastest speed, which no push-off changes (> 0 required). next_lo must
/// be >= 0.
template <typename T>
struct TargetThresholds {
  T reach, stall, overshoot, strike, lift, flight_early;
};

/// The swings (eq. 1) at the slowest and the fastest speed a threshold is
/// taken at: the landing thresholds (reach, overshoot) at `landing_*`, the
/// failure modes (stall, strike, lift, flight_early) at `ends_*`. One target
/// passes the same swings twice; a caller relaxing a family of targets passes
/// different ones (and computes each distinct swing once).
template <typename T>
struct ThresholdSwings {
  Swing<T> landing_slow, landing_fast, ends_slow, ends_fast;
};

template <typename T>
TargetThresholds<T> target_thresholds(const ThresholdSwings<T>& s, const T& next_lo, const T& next_hi,
                                      const T& push_error, const T& heel_margin, const StepGeometry<T>& geometry) {
  return {push_off_for(s.landing_slow, speed_after_strike_for(next_lo, geometry), geometry) + push_error,
          push_off_for(s.ends_slow, geometry.fall_back_limit, geometry) + push_error,             // eq. 6, lower
          push_off_for(s.landing_fast, speed_after_strike_for(next_hi, geometry), geometry) - push_error,
          heel_strike_push_limit(s.ends_slow, geometry) - heel_margin - push_error,               // eq. 5
          push_off_for(s.ends_fast, geometry.flight_limit, geometry) - push_error,                // eq. 6, upper
          flight_early_margin(s.ends_fast, geometry)};                                            // eq. 4
}

template <typename T>
TargetThresholds<T> target_thresholds(const SpeedTarget<T>& t, const T& push_error, const T& heel_margin,
                                      const StepGeometry<T>& geometry) {
  const Swing<T> slow = swing_down(t.speed_lo, geometry), fast = swing_down(t.speed_hi, geometry);
  return target_thresholds(ThresholdSwings<T>{slow, fast, slow, fast}, t.next_lo, t.next_hi, push_error, heel_margin,
                           geometry);
}

/// Whether two speeds are the same (their swings then are): compared in
/// double; other scalar types never count as the same.
template <typename T>
bool same_value(const T& a, const T& b) {
  if constexpr (std::is_same_v<T, double>) {
    return a == b;
  } else {
    return false;
  }
}

/// For one geometry: the commanded push-offs that serve every target lie in
/// [least, most]; eq. 4's margin at the fastest speed must be > 0. Targets
/// must be non-empty; a next_lo below 0 counts as 0 (any speed that reaches
/// mid-stance).
template <typename T>
struct PushOffWindow {
  T least;
  T most;
  T flight_early;
};

template <typename T>
PushOffWindow<T> push_off_window(std::span<const SpeedTarget<T>> targets, const T& push_error, const T& heel_margin,
                                 const StepGeometry<T>& geometry) {
  using std::max;
  using std::min;
  // target_thresholds for every target, with the divisions taken out: each
  // threshold rises with its numerator (push_gain, cos(2 phi) > 0), and so does
  // its rounded value in double, so the extreme of the thresholds is the
  // threshold of the extreme numerator, bit for bit; that is divided once. A
  // swing is computed once where a target starts at the speed the last ends.
  const T zero = constant<T>(0.0), inf = constant<T>(std::numeric_limits<double>::infinity());
  T least = -inf, most = inf, flight_early = inf;
  Swing<T> least_strike{zero, zero, inf};  // only its strike is read (eq. 5)
  const SpeedTarget<T>* last = nullptr;
  Swing<T> last_fast{};
  for (const SpeedTarget<T>& t : targets) {
    const Swing<T> slow = last && same_value(t.speed_lo, last->speed_hi) ? last_fast : swing_down(t.speed_lo, geometry);
    const Swing<T> fast = swing_down(t.speed_hi, geometry);
    least = max(least, max(push_off_gain_needed(slow, speed_after_strike_for(max(t.next_lo, zero), geometry)),
                           push_off_gain_needed(slow, geometry.fall_back_limit)));  // eq. 6, lower
    most = min(most, min(push_off_gain_needed(fast, speed_after_strike_for(t.next_hi, geometry)),
                         push_off_gain_needed(fast, geometry.flight_limit)));       // eq. 6, upper
    least_strike.strike = min(least_strike.strike, slow.strike);                     // eq. 5
    flight_early = min(flight_early, flight_early_margin(fast, geometry));           // eq. 4
    last = &t;
    last_fast = fast;
  }
  return {push_off_adding(least, geometry) + push_error,
          min(push_off_adding(most, geometry) - push_error,
              heel_strike_push_limit(least_strike, geometry) - heel_margin - push_error),
          flight_early};
}

/// Margins the design keeps so that what it builds can be proved.
struct DesignMargins {
  double heel_strike = 0.0;  ///< kg m/s kept from eq. 5's limit
  double push_off = 0.0;     ///< kg m/s of slack a chosen push-off keeps on each side
  /// A margin beyond D (`design --safe-scale`): with a scale S > 1 every
  /// command must also keep each true speed its measurement can come from
  /// under S x D (the window [y - S dw, y + S dw] in [0, speed_max]) fall-free
  /// and inside [0, speed_max] under S x D's actuation errors, so that [0,
  /// speed_max] stays invariant under S x D. Angles whose S x D box reaches 0
  /// or 45 deg are not offered.
  double safe_scale = 1.0;
};

/// A commanded push-off interval (empty when lo > hi).
struct PushOffRange {
  double lo = 1.0, hi = 0.0;
  bool empty() const { return !(lo <= hi); }
  double slack() const { return 0.5 * (hi - lo); }
};

/// The design engine's walker: a grid of commanded step angles, each with the
/// geometry of the four corners of its (dphi, dl) box, evaluated in double
/// precision. Angles whose actuation box reaches 0 or 45 deg are not offered
/// (there the heel strike can pull, or the thresholds turn around).
class WindowModel {
 public:
  WindowModel(const Config& config, int step_angle_steps, const DesignMargins& margins = {});

  int angles() const { return static_cast<int>(angles_.size()); }
  double angle(int k) const { return angles_[static_cast<std::size_t>(k)].angle; }
  const Config& config() const { return config_; }
  const DesignMargins& margins() const { return margins_; }

  /// Commanded push-offs at grid angle k that serve every target (within
  /// [0, push_off_max]); with a safe scale, also the guard of the window the
  /// targets cover (DesignMargins::safe_scale).
  PushOffRange push_off_range(int k, std::span<const SpeedTarget<double>> targets) const;
  /// push_off_range at the grid angles first..first + 3 (first >= 0, first +
  /// 3 < angles()), evaluated at once on the vector path where the CPU has
  /// AVX2: the same ranges, bit for bit.
  std::array<PushOffRange, 4> push_off_ranges(int first, std::span<const SpeedTarget<double>> targets) const;
  /// Least slack (kg m/s) of a commanded control over every corner and
  /// target: min(p - least, most - p); negative where it fails, -inf where
  /// eq. 4 fails or the angle box leaves (0, 45 deg).
  double slack(const Control<double>& control, std::span<const SpeedTarget<double>> targets) const;

 private:
  using Corners = std::array<StepGeometry<double>, 4>;
  struct Angle {
    double angle;
    Corners corners;  ///< of the (dphi, dl) box of D
    Corners guard;    ///< of S x D's (the same when margins.safe_scale is 1)
  };
  /// For the vector path: each corner's geometry at every angle, one column
  /// per StepGeometry field (in its order).
  using Columns = std::array<std::array<std::vector<double>, 7>, 4>;

  /// The commanded push-offs at the corners that serve the targets with
  /// `push_error` on the push-off (within [0, push_off_max]).
  PushOffRange range_at(const Corners& corners, double push_error, std::span<const SpeedTarget<double>> targets) const;
  /// The safe-scale guard's single target for what `targets` cover (the D
  /// window of one measurement), and its push-off range at grid angle k.
  SpeedTarget<double> guard_target(std::span<const SpeedTarget<double>> targets) const;
  PushOffRange guard_range(int k, std::span<const SpeedTarget<double>> targets) const;
  double slack_at(const Corners& corners, double push_off, double push_error,
                  std::span<const SpeedTarget<double>> targets) const;
  Corners corners_at(const Disturbance& disturbance, double step_angle) const;
  bool usable(double step_angle) const;
  bool guarded() const { return margins_.safe_scale != 1.0; }

  Config config_;
  DesignMargins margins_;
  Disturbance guard_disturbance_;  ///< S x D
  std::vector<Angle> angles_;
  Columns columns_, guard_columns_;
  bool lanes_ = false;  ///< the vector path is built and the CPU runs it
};

}  // namespace ipwalk
