// The inverted-pendulum walking model (docs/model.md): parameters, limits,
// disturbance bounds, and the step-to-step map written once as a template on
// its scalar type (double for simulation, ipwalk::Interval for certification,
// ceres::Jet for derivatives).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace ipwalk {

/// Bad input (a parameter file, a table, an option): the message names the
/// file or source, the key and the offending value.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Physical parameters of the point-mass walker (SI units).
struct Walker {
  double mass = 9.91;        ///< kg
  double gravity = 9.81;     ///< m/s^2
  double leg_length = 0.96;  ///< m (nominal; the true one is leg_length + dl)
};

/// Actuator limits and the speed range the controller must cover.
struct Limits {
  double push_off_max = 12.165;         ///< kg m/s; push-off p in [0, push_off_max]
  double step_angle_max = 0.5235987756;  ///< rad; step angle phi in [0, step_angle_max]
  double speed_max = 2.557;             ///< rad/s; Omega_I = [0, speed_max]
};

/// Half-widths of the closed disturbance box D (paper eqs. 7-12).
struct Disturbance {
  double leg_length = 0.0;  ///< dl, m (model error)
  double push_off = 0.0;    ///< dp, kg m/s (actuation)
  double step_angle = 0.0;  ///< dphi, rad (actuation)
  double speed = 0.0;       ///< dw, rad/s (sensing: measured = true + dw)
};

/// Resolution settings of the design engine (YAML section `engine:`).
struct EngineSettings {
  int step_angle_steps = 128;  ///< commanded step angles on the engine's grid (push-offs are continuous)
  int measured_pieces = 8;     ///< measured-speed pieces per speed error dw
  int max_nodes = 100;         ///< most nodes of a designed table
};

/// One shipped parameter file: walker, limits, disturbances, targets.
struct Config {
  std::string name;              ///< short name, used for output files
  Walker walker;
  Limits limits;
  Disturbance disturbance;
  std::vector<double> targets;   ///< target mid-stance speeds w*, rad/s
  int table_points = 50;         ///< nodes of an exported controller table
  int verify_cells = 1000;       ///< true-speed cells of the certified verifier
  EngineSettings engine;
};

/// Every half-width of D multiplied by `scale`.
inline Disturbance scaled(const Disturbance& d, double scale) {
  return {d.leg_length * scale, d.push_off * scale, d.step_angle * scale, d.speed * scale};
}
/// The config with every half-width of D multiplied by `scale`.
inline Config scaled(const Config& config, double scale) {
  Config c = config;
  c.disturbance = scaled(config.disturbance, scale);
  return c;
}

/// Push-off and step angle commanded by a controller.
template <typename T>
struct Control {
  T push_off;    ///< kg m/s
  T step_angle;  ///< rad
};

/// The four ways a step fails (docs/model.md), in the order of `Step::margins`.
enum class FailureMode : int { flight_early = 0, heel_strike = 1, flight_late = 2, fall_back = 3 };
inline constexpr std::size_t kFailureModeCount = 4;
inline constexpr std::array<FailureMode, kFailureModeCount> kFailureModes = {
    FailureMode::flight_early, FailureMode::heel_strike, FailureMode::flight_late,
    FailureMode::fall_back};

/// "flight_early", "heel_strike", "flight_late", "fall_back".
std::string_view to_string(FailureMode mode);
/// Inverse of to_string; std::nullopt for an unknown name.
std::optional<FailureMode> failure_mode_from_string(std::string_view name);

/// The plain value of a scalar: itself for double, the `.a` part of a Jet.
inline double scalar_value(double x) { return x; }
template <typename Jet>
  requires requires(const Jet& j) { j.a; }
double scalar_value(const Jet& j) {
  return j.a;
}

/// A double as the scalar type T, also for nested types such as
/// ceres::Jet<ceres::Jet<double>> (second derivatives), which take no double.
template <typename T>
T constant(double x) {
  if constexpr (std::is_constructible_v<T, double>) {
    return T(x);
  } else {
    return T(constant<typename T::Scalar>(x));
  }
}

/// The quantities of a step that depend only on the applied step angle and
/// the true leg length. Computing them once lets the speed/push-off corners of
/// an interval box share the trigonometry; `step` below is the only place the
/// equations are written.
template <typename T>
struct StepGeometry {
  T drop;              ///< 2 (g/l)(1 - cos phi): squared-speed loss swinging down
  T cos_twice;         ///< cos(2 phi)
  T sin_twice;         ///< sin(2 phi)
  T flight_limit;      ///< sqrt((g/l) cos phi): speed at which the leg unloads
  T mass_leg;          ///< m l
  T fall_back_limit;   ///< sqrt(drop): least speed that reaches the next mid-stance
  T push_gain;         ///< sin(2 phi) / (m l): speed gained per unit push-off (eq. 2)
};

template <typename T>
StepGeometry<T> step_geometry(const T& step_angle, const T& leg_length, const Walker& walker) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  // Constants as T, so that scalar types without mixed double arithmetic
  // (ceres::Jet over intervals) work too.
  const T one = constant<T>(1.0), two = constant<T>(2.0);
  const T gravity_over_leg = constant<T>(walker.gravity) / leg_length;
  const T cos_angle = cos(step_angle);
  const T drop = two * gravity_over_leg * (one - cos_angle);
  const T sin_twice = sin(two * step_angle);
  const T mass_leg = constant<T>(walker.mass) * leg_length;
  return StepGeometry<T>{drop,
                         cos(two * step_angle),
                         sin_twice,
                         sqrt(gravity_over_leg * cos_angle),
                         mass_leg,
                         sqrt(drop),
                         sin_twice / mass_leg};
}

/// A geometry with `f` applied to each of its quantities (e.g. to move the
/// derivatives of a Jet in angle and leg length into a wider Jet).
template <typename U, typename T, typename F>
StepGeometry<U> map_geometry(const StepGeometry<T>& g, F f) {
  return StepGeometry<U>{f(g.drop),     f(g.cos_twice),       f(g.sin_twice), f(g.flight_limit),
                         f(g.mass_leg), f(g.fall_back_limit), f(g.push_gain)};
}

/// Result of one step from mid-stance to mid-stance. Margins are signed,
/// positive = safe; a margin <= 0 means the step fails in that mode.
template <typename T>
struct Step {
  T speed_minus;  ///< rad/s, just before push-off (eq. 1)
  T speed_plus;   ///< rad/s, just after heel-strike (eq. 2)
  T speed_next;   ///< rad/s, at the next mid-stance (eq. 3); meaningless if fall_back fails
  std::array<T, kFailureModeCount> margins;  ///< indexed by FailureMode
};

/// The part of a step that does not depend on the push-off: computing it once
/// lets the engine sweep push-off values cheaply.
template <typename T>
struct Swing {
  T speed_minus;      ///< speed just before push-off (eq. 1)
  T speed_unpowered;  ///< w- cos(2 phi): speed after heel-strike without push-off (eq. 2, first term)
  T strike;           ///< m l w- sin(2 phi): how much push-off heel-strike allows (eq. 5, first term)
};

/// The swing quantities at a given speed just before push-off.
template <typename T>
Swing<T> swing_at(const T& speed_minus, const StepGeometry<T>& geometry) {
  return {speed_minus, speed_minus * geometry.cos_twice, geometry.mass_leg * speed_minus * geometry.sin_twice};
}

/// Swing-down from mid-stance to just before push-off (eq. 1).
template <typename T>
Swing<T> swing_down(const T& speed, const StepGeometry<T>& geometry) {
  using std::sqrt;
  return swing_at(T(sqrt(speed * speed + geometry.drop)), geometry);  // eq. 1
}

/// Heel-strike margin: the collision impulse must push (eq. 5, as corrected
/// in docs/model.md). The push-off may be of a plainer type P than T (a
/// constant interval beside intervals with slopes), which saves work.
template <typename T, typename P = T>
T heel_strike_margin(const Swing<T>& swing, const P& push_off, const StepGeometry<T>& geometry) {
  return swing.strike - push_off * geometry.cos_twice;  // eq. 5
}

/// Speed just after heel-strike (eq. 2).
template <typename T, typename P = T>
T speed_after_strike(const Swing<T>& swing, const P& push_off, const StepGeometry<T>& geometry) {
  return swing.speed_unpowered + push_off * geometry.push_gain;  // eq. 2
}

/// The squared speed at the next mid-stance (eq. 3 before its root): smooth
/// everywhere, so the enclosures bound it rather than its root.
template <typename T>
T squared_speed_next(const T& speed_plus, const StepGeometry<T>& geometry) {
  return speed_plus * speed_plus - geometry.drop;  // eq. 3, squared
}

/// Speed at the next mid-stance after swinging up (eq. 3); meaningless where
/// the fall_back margin is not positive.
template <typename T>
T swing_up(const T& speed_plus, const StepGeometry<T>& geometry) {
  using std::sqrt;
  return sqrt(squared_speed_next(speed_plus, geometry));  // eq. 3
}

/// eq. 3 for optimisers: where the step would not reach the next mid-stance
/// it counts as w_next = 0 (the radicand kept off 0, so that the derivative
/// stays finite). Used by the refinement and the NLP's start problem.
template <typename T>
T swing_up_or_stall(const T& speed_plus, const StepGeometry<T>& geometry) {
  using std::sqrt;
  const T floor = constant<T>(1e-12);
  return squared_speed_next(speed_plus, geometry) > floor ? swing_up(speed_plus, geometry) : T(sqrt(floor));
}

/// The leg must stay loaded before push-off (eq. 4).
template <typename T>
T flight_early_margin(const Swing<T>& swing, const StepGeometry<T>& geometry) {
  return geometry.flight_limit - swing.speed_minus;  // eq. 4
}
/// ... and after heel-strike (eq. 6, upper).
template <typename T>
T flight_late_margin(const T& speed_plus, const StepGeometry<T>& geometry) {
  return geometry.flight_limit - speed_plus;  // eq. 6, upper
}
/// The new stance must reach the next mid-stance (eq. 6, lower).
template <typename T>
T fall_back_margin(const T& speed_plus, const StepGeometry<T>& geometry) {
  return speed_plus - geometry.fall_back_limit;  // eq. 6, lower
}

// The step solved for the push-off. For an applied step angle in (0, 45 deg),
// cos(2 phi) > 0 and sin(2 phi) > 0, so w_next, the fall_back margin rise and
// the heel_strike, flight_late margins fall with the push-off: each condition
// on a step is a threshold on the applied push-off, given here in closed form.
// The design engine and the proved lower bound work with these thresholds.

/// Eq. 3 solved for the speed after heel-strike: the w+ at which the next
/// mid-stance speed is `speed_next` (>= 0).
template <typename T>
T speed_after_strike_for(const T& speed_next, const StepGeometry<T>& geometry) {
  using std::sqrt;
  return sqrt(speed_next * speed_next + geometry.drop);  // eq. 3 inverted
}

/// Eq. 2 solved for the push-off, before its division by push_gain: the
/// speed the push-off must add to the unpowered heel-strike's.
template <typename T>
T push_off_gain_needed(const Swing<T>& swing, const T& speed_plus) {
  return speed_plus - swing.speed_unpowered;  // eq. 2 inverted, numerator
}

/// ... and the push-off that adds it (eq. 2: push_gain per unit push-off).
template <typename T>
T push_off_adding(const T& gain_needed, const StepGeometry<T>& geometry) {
  return gain_needed / geometry.push_gain;  // eq. 2 inverted
}

/// Eq. 2 solved for the push-off: the applied push-off after which the speed
/// just after heel-strike is `speed_plus`.
template <typename T>
T push_off_for(const Swing<T>& swing, const T& speed_plus, const StepGeometry<T>& geometry) {
  return push_off_adding(push_off_gain_needed(swing, speed_plus), geometry);
}

/// Eq. 5 solved for the push-off: heel-strike pushes only below this.
template <typename T>
T heel_strike_push_limit(const Swing<T>& swing, const StepGeometry<T>& geometry) {
  return swing.strike / geometry.cos_twice;  // eq. 5 at zero margin
}

/// The four signed failure margins (positive = safe), in FailureMode order,
/// from the speeds before push-off and after heel-strike.
template <typename T, typename P = T>
std::array<T, kFailureModeCount> failure_margins(const Swing<T>& swing, const T& speed_plus, const P& push_off,
                                                 const StepGeometry<T>& geometry) {
  return {flight_early_margin(swing, geometry), heel_strike_margin(swing, push_off, geometry),
          flight_late_margin(speed_plus, geometry), fall_back_margin(speed_plus, geometry)};
}

/// The rest of the step from the swing-down.
template <typename T, typename P = T>
Step<T> step_from_swing(const Swing<T>& swing, const P& push_off, const StepGeometry<T>& geometry) {
  const T speed_plus = speed_after_strike(swing, push_off, geometry);  // eq. 2
  return Step<T>{swing.speed_minus, speed_plus, swing_up(speed_plus, geometry),
                 failure_margins(swing, speed_plus, push_off, geometry)};
}

/// One step with the given true speed and applied push-off, on a geometry
/// computed by step_geometry from the applied step angle and true leg length.
template <typename T>
Step<T> step(const T& speed, const T& push_off, const StepGeometry<T>& geometry) {
  return step_from_swing(swing_down(speed, geometry), push_off, geometry);
}

/// One step from true speed `speed` with applied push-off, applied step angle
/// and true leg length.
template <typename T>
Step<T> step(const T& speed, const T& push_off, const T& step_angle, const T& leg_length,
             const Walker& walker) {
  return step(speed, push_off, step_geometry(step_angle, leg_length, walker));
}

/// The first failing mode of a double-precision step, if any.
inline std::optional<FailureMode> first_failure(const Step<double>& s) {
  for (FailureMode mode : kFailureModes) {
    // `!(m > 0)` also catches NaN margins.
    if (!(s.margins[static_cast<std::size_t>(mode)] > 0.0)) return mode;
  }
  return std::nullopt;
}

/// Sqrt(g / l) for the nominal leg: the speed unit of the paper's text.
inline double speed_unit(const Walker& walker) { return std::sqrt(walker.gravity / walker.leg_length); }

}  // namespace ipwalk
