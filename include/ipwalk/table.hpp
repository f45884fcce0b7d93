// Controller tables: measured speed -> (push-off, step angle), evaluated by
// linear interpolation and clamped to the end values outside the table, as
// the paper's code does (docs/model.md).
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "ipwalk/interval.hpp"
#include "ipwalk/model.hpp"

namespace ipwalk {

/// A closed interval [lo, hi] of speeds (rad/s).
using Range = std::array<double, 2>;

/// The size of a goal interval: its width b - a, or its radius about a
/// target, max(target - a, b - target) (the farthest an edge lies from it).
enum class GoalMeasure { width, radius };
inline double measure_of(const Range& goal, double target, GoalMeasure measure) {
  return measure == GoalMeasure::width ? goal[1] - goal[0] : std::max(target - goal[0], goal[1] - target);
}

/// The IEEE arithmetic a robot evaluates a table in: the exported C header's
/// `double` (binary64) or `float` (binary32) version.
enum class Arithmetic { binary64, binary32 };
const char* to_string(Arithmetic a);

/// A bound on how far the robot's interpolation a + (b - a) t, 0 <= t <= 1
/// (t itself computed as (y - s0) / (s1 - s0)), lies from the real-valued
/// one, for node values up to `largest` in magnitude: 16 unit roundoffs of
/// 2 * largest, whatever the order of evaluation, FMA contraction or not,
/// and an evaluation in wider precision (x87) (about 11 are needed: t's 3
/// roundings times |b - a| <= 2 largest, the difference's, the product's and
/// the sum's), plus underflow.
double interpolation_rounding(double largest, Arithmetic arithmetic = Arithmetic::binary64);

/// n evenly spaced values over [0, hi], the last exactly hi (table speeds,
/// control grids).
std::vector<double> evenly_spaced(double hi, int n);

/// Hull of the interpolated controller over a measured-speed interval.
struct ControlHull {
  Interval push_off;
  Interval step_angle;
};

/// A controller table K: strictly increasing measured speeds with a push-off
/// and a step angle at each. Immutable once built; construction validates.
class ControllerTable {
 public:
  /// Throws InputError (naming `source`) if the columns differ in length,
  /// have fewer than 2 rows, hold a non-finite value, the speeds are not
  /// strictly increasing, or a difference between neighbouring values
  /// overflows (no double-precision controller could interpolate it).
  /// `lines`: the file line of each row, for messages (empty: rows by number).
  ControllerTable(std::vector<double> speeds, std::vector<double> push_off,
                  std::vector<double> step_angle, const std::string& source = "table",
                  std::vector<std::size_t> lines = {});

  /// Throws InputError (naming `source`) if a push-off lies outside
  /// [0, push_off_max] or a step angle outside [0, step_angle_max].
  void check_limits(const Limits& limits, const std::string& source = "table") const;

  /// The table as a robot evaluating it in `float` holds it: every node
  /// rounded to the nearest float, evaluated in binary32 (hull and
  /// node_rounding bound that arithmetic). InputError if rounding makes two
  /// speeds equal or a value overflow.
  ControllerTable in_binary32() const;
  Arithmetic arithmetic() const { return arithmetic_; }
  /// interpolation_rounding for the nodes k0..k1 (inclusive), in the table's arithmetic.
  double node_rounding(const std::vector<double>& values, std::size_t k0, std::size_t k1) const;

  std::size_t size() const { return speeds_.size(); }
  const std::vector<double>& speeds() const { return speeds_; }
  const std::vector<double>& push_off() const { return push_off_; }
  const std::vector<double>& step_angle() const { return step_angle_; }
  Control<double> node(std::size_t k) const { return {push_off_[k], step_angle_[k]}; }

  /// Index k of the segment [speeds[k], speeds[k+1]] that holds `measured`
  /// (0 below the table, size()-2 above it).
  std::size_t segment(double measured) const {
    const std::size_t last = speeds_.size() - 2;
    if (uniform_) {
      // Evenly spaced nodes (the paper's tables): guess the segment from the
      // spacing, then correct it, so the answer equals the search below.
      const double guess = (measured - speeds_.front()) * inverse_spacing_;
      std::size_t k = guess <= 0.0 ? 0 : guess >= static_cast<double>(last) ? last : static_cast<std::size_t>(guess);
      while (k < last && speeds_[k + 1] <= measured) ++k;
      while (k > 0 && speeds_[k] > measured) --k;
      return k;
    }
    const auto it = std::upper_bound(speeds_.begin() + 1, speeds_.end() - 1, measured);
    return static_cast<std::size_t>(it - speeds_.begin()) - 1;
  }

  /// K(measured): linear interpolation, clamped to the end values. Templated
  /// so that the same lookup serves double, Interval and ceres::Jet.
  template <typename T>
  Control<T> at(const T& measured) const {
    const double value = scalar_value(measured);
    if (!(value > speeds_.front())) return {T(push_off_.front()), T(step_angle_.front())};
    if (!(value < speeds_.back())) return {T(push_off_.back()), T(step_angle_.back())};
    const std::size_t k = segment(value);
    // Differences in T: exact enclosures for intervals, as before for double.
    const auto at = [](const std::vector<double>& v, std::size_t i) { return constant<T>(v[i]); };
    return interpolate(measured, at(speeds_, k), at(speeds_, k + 1), at(push_off_, k), at(push_off_, k + 1),
                       at(step_angle_, k), at(step_angle_, k + 1));
  }

  /// The interpolation of `at` on the segment from node (speed0, push0,
  /// angle0) to node (speed1, push1, angle1): the one formula, also for
  /// callers that find the segments themselves (the simulator's vector path).
  template <typename T>
  static Control<T> interpolate(const T& measured, const T& speed0, const T& speed1, const T& push0, const T& push1,
                                const T& angle0, const T& angle1) {
    const T t = (measured - speed0) / (speed1 - speed0);
    return {push0 + (push1 - push0) * t, angle0 + (angle1 - angle0) * t};
  }

  /// Interval extension of K over measured speeds [lo, hi]: the hull of the
  /// end values and of every node inside, widened by interpolation_rounding
  /// of the nodes it involves (it contains the real-valued interpolant and
  /// its evaluation in the table's arithmetic).
  ControlHull hull(double lo, double hi) const;

  /// Enclosure of K's slopes dK/dw (per rad/s) over measured speeds [lo, hi]:
  /// the hull of the slopes of every segment the range meets, and 0 where it
  /// reaches past an end node (K is clamped there). K is continuous and
  /// piecewise linear, so K(x) - K(y) lies in this hull times (x - y) for x, y
  /// in [lo, hi] (the real-valued interpolant; `hull` adds the ulps).
  ControlHull slope_hull(double lo, double hi) const;
  /// The steepest slope of each control over all speeds (per rad/s of
  /// measured speed; upper ends of |slope_hull|, rounded outward).
  Control<double> steepest() const;

 private:
  std::vector<double> speeds_;
  std::vector<double> push_off_;
  std::vector<double> step_angle_;
  std::vector<std::size_t> lines_;  ///< file line of each row (messages only)
  Arithmetic arithmetic_ = Arithmetic::binary64;
  bool uniform_ = false;          ///< nodes evenly spaced (to within 1e-9 of the spacing)
  double inverse_spacing_ = 0.0;  ///< (size - 1) / (last speed - first speed)
};

/// Bounds on a table's slopes per rad/s of measured speed (`design
/// --max-slope-push-off`, `--max-slope-step-angle`); none: free.
struct SlopeLimits {
  std::optional<double> push_off;    ///< kg m/s per rad/s
  std::optional<double> step_angle;  ///< rad per rad/s
  bool any() const { return push_off.has_value() || step_angle.has_value(); }
  /// Whether `table` keeps them (ControllerTable::steepest, outward rounded).
  bool kept_by(const ControllerTable& table) const;
};

}  // namespace ipwalk
