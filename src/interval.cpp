#include "ipwalk/interval.hpp"

#include <algorithm>

namespace ipwalk {
namespace {

using boost::numeric::interval_lib::pi_half;

Interval point(double x) { return Interval(x, x); }

/// The whole-box natural interval extension: always sound, loose where the
/// box is wide, used where monotonicity in speed and push-off does not hold.
StepEnclosure enclose_natural(const Interval& speed, const Interval& push_off,
                              const StepGeometry<Interval>& geometry) {
  const Step<Interval> s = step(speed, push_off, geometry);
  StepEnclosure e;
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    e.margin_lo[m] = s.margins[m].lower();
    e.margin_hi[m] = s.margins[m].upper();
  }
  // Where the step is fall-free, speed_plus > sqrt(drop) >= 0 and the radicand
  // of eq. 3 is positive; boost's sqrt clips a partly negative radicand at 0.
  if (e.margin_hi[static_cast<int>(FailureMode::fall_back)] > 0.0 &&
      !boost::numeric::empty(s.speed_next)) {
    e.next_lo = s.speed_next.lower();
    e.next_hi = s.speed_next.upper();
  }
  return e;
}

}  // namespace

ModeStatus StepEnclosure::status(FailureMode mode) const {
  const auto m = static_cast<std::size_t>(mode);
  if (margin_lo[m] > 0.0) return ModeStatus::excluded;
  if (margin_hi[m] <= 0.0) return ModeStatus::certain;
  return ModeStatus::undecided;
}

bool StepEnclosure::fall_free() const {
  return std::all_of(margin_lo.begin(), margin_lo.end(), [](double lo) { return lo > 0.0; });
}

bool StepEnclosure::falls() const {
  return std::any_of(margin_hi.begin(), margin_hi.end(), [](double hi) { return hi <= 0.0; });
}

void StepEnclosure::merge(const StepEnclosure& other) {
  next_lo = std::min(next_lo, other.next_lo);
  next_hi = std::max(next_hi, other.next_hi);
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    margin_lo[m] = std::min(margin_lo[m], other.margin_lo[m]);
    margin_hi[m] = std::max(margin_hi[m], other.margin_hi[m]);
  }
}

bool monotone_angle(const Interval& step_angle) {
  // pi/4 from below: cos(2 phi) > 0 and sin(2 phi) > 0 on the whole piece.
  const double quarter_pi_lower = pi_half<Interval>().lower() * 0.5;
  return step_angle.lower() > 0.0 && step_angle.upper() < quarter_pi_lower;
}

StepEnclosure enclose_step_corners(const Interval& speed, const Interval& push_off,
                                   const StepGeometry<Interval>& geometry) {
  // For fixed (phi, l) with phi in (0, 45 deg) and speed >= 0: speed_minus
  // rises with speed; speed_plus, speed_next and the fall_back margin rise with
  // speed and push-off; flight_early falls with speed; flight_late falls with
  // both; heel_strike rises with speed and falls with push-off. So each bound
  // is attained at one of the four (speed, push-off) corners, and evaluating
  // there with the geometry intervals encloses it.
  const Interval w_lo = point(speed.lower()), w_hi = point(speed.upper());
  const Interval p_lo = point(push_off.lower()), p_hi = point(push_off.upper());
  const Step<Interval> low = step(w_lo, p_lo, geometry);
  const Step<Interval> high = step(w_hi, p_hi, geometry);
  const Step<Interval> slow_strong = step(w_lo, p_hi, geometry);
  const Step<Interval> fast_weak = step(w_hi, p_lo, geometry);

  constexpr auto fe = static_cast<std::size_t>(FailureMode::flight_early);
  constexpr auto hs = static_cast<std::size_t>(FailureMode::heel_strike);
  constexpr auto fl = static_cast<std::size_t>(FailureMode::flight_late);
  constexpr auto fb = static_cast<std::size_t>(FailureMode::fall_back);
  StepEnclosure e;
  e.margin_lo[fe] = high.margins[fe].lower();
  e.margin_hi[fe] = low.margins[fe].upper();
  e.margin_lo[hs] = slow_strong.margins[hs].lower();
  e.margin_hi[hs] = fast_weak.margins[hs].upper();
  e.margin_lo[fl] = high.margins[fl].lower();
  e.margin_hi[fl] = low.margins[fl].upper();
  e.margin_lo[fb] = low.margins[fb].lower();
  e.margin_hi[fb] = high.margins[fb].upper();
  if (e.margin_hi[fb] > 0.0 && !boost::numeric::empty(high.speed_next)) {
    // At the low corner the radicand may be negative where that corner itself
    // falls back; every fall-free point is then still above 0.
    e.next_lo = boost::numeric::empty(low.speed_next) ? 0.0 : low.speed_next.lower();
    e.next_hi = high.speed_next.upper();
  }
  return e;
}

namespace {

StepEnclosure enclose_piece(const Interval& speed, const Interval& push_off,
                            const Interval& step_angle, const Interval& leg_length,
                            const Walker& walker, int depth_left) {
  const StepGeometry<Interval> geometry = step_geometry(step_angle, leg_length, walker);
  StepEnclosure e = monotone_angle(step_angle)
                        ? enclose_step_corners(speed, push_off, geometry)
                        : enclose_natural(speed, push_off, geometry);
  bool undecided = false;
  for (FailureMode mode : kFailureModes) undecided |= e.status(mode) == ModeStatus::undecided;
  if (!undecided || e.falls() || depth_left <= 0) return e;

  // Bisect the relatively wider of step angle and leg length.
  const double angle_rel = boost::numeric::width(step_angle) / std::max(1e-12, std::abs(boost::numeric::median(step_angle)));
  const double leg_rel = boost::numeric::width(leg_length) / std::max(1e-12, std::abs(boost::numeric::median(leg_length)));
  StepEnclosure out;
  if (angle_rel >= leg_rel) {
    const auto [a, b] = boost::numeric::bisect(step_angle);
    out = enclose_piece(speed, push_off, a, leg_length, walker, depth_left - 1);
    out.merge(enclose_piece(speed, push_off, b, leg_length, walker, depth_left - 1));
  } else {
    const auto [a, b] = boost::numeric::bisect(leg_length);
    out = enclose_piece(speed, push_off, step_angle, a, walker, depth_left - 1);
    out.merge(enclose_piece(speed, push_off, step_angle, b, walker, depth_left - 1));
  }
  return out;
}

/// Piece k of n of an interval, with shared end points so the pieces cover it.
Interval piece(const Interval& x, int k, int n) {
  const double lo = x.lower(), hi = x.upper(), w = hi - lo;
  const double a = (k == 0) ? lo : lo + w * k / n;
  const double b = (k == n - 1) ? hi : lo + w * (k + 1) / n;
  return Interval(a, b);
}

}  // namespace

StepEnclosure enclose_step(const StepBox& box, const Walker& walker,
                           const EnclosureOptions& options) {
  const int angle_pieces = std::max(1, options.angle_pieces);
  const int leg_pieces = std::max(1, options.leg_pieces);
  StepEnclosure out;
  for (int a = 0; a < angle_pieces; ++a) {
    for (int b = 0; b < leg_pieces; ++b) {
      out.merge(enclose_piece(box.speed, box.push_off, piece(box.step_angle, a, angle_pieces),
                              piece(box.leg_length, b, leg_pieces), walker, options.max_depth));
    }
  }
  return out;
}

}  // namespace ipwalk
