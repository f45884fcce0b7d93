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

AnglePiece prepare_piece(const Interval& step_angle, const Interval& leg_length, const Walker& walker) {
  const double angle_mid = boost::numeric::median(step_angle), leg_mid = boost::numeric::median(leg_length);
  AnglePiece piece;
  piece.over = step_geometry(DualInterval(step_angle, 0), DualInterval(leg_length, 1), walker);
  piece.center = step_geometry(point(angle_mid), point(leg_mid), walker);
  piece.angle_offset = step_angle - point(angle_mid);
  piece.leg_offset = leg_length - point(leg_mid);
  piece.step_angle = step_angle;
  piece.leg_length = leg_length;
  piece.monotone = monotone_angle(step_angle);
  return piece;
}

namespace {

bool finite(const Interval& x) { return std::isfinite(x.lower()) && std::isfinite(x.upper()); }

/// Mean-value form over the piece, intersected with the natural extension:
/// q(box) lies in q(centre) + q'(box) (box - centre), and in q over the box.
Interval tight(const Interval& at_center, const DualInterval& over, const AnglePiece& piece) {
  const Interval& natural = over.a;
  if (!finite(at_center) || !finite(over.v[0]) || !finite(over.v[1]) || boost::numeric::empty(at_center)) return natural;
  const Interval mean_value = at_center + over.v[0] * piece.angle_offset + over.v[1] * piece.leg_offset;
  if (boost::numeric::empty(natural)) return mean_value;
  if (!boost::numeric::overlap(natural, mean_value)) return natural;  // cannot happen for sound bounds
  return boost::numeric::intersect(natural, mean_value);
}

}  // namespace

PieceSwing swing_down(double speed, const AnglePiece& piece) {
  PieceSwing s{swing_down(DualInterval(point(speed)), piece.over), swing_down(point(speed), piece.center), {}};
  s.flight_early = tight(flight_early_margin(s.center, piece.center), flight_early_margin(s.over, piece.over), piece);
  return s;
}

// Hot loop of the engine and the verifier: inline the interval and Jet
// arithmetic into it (GCC's flatten), which roughly halves its cost.
[[gnu::flatten]] StepEnclosure enclose_step_corners(const PieceSwing& slow, const PieceSwing& fast,
                                                    const Interval& push_off, const AnglePiece& piece,
                                                    bool next_if_fall_free_only) {
  // For fixed (phi, l) with phi in (0, 45 deg) and speed >= 0: speed_minus
  // rises with speed; speed_plus, speed_next and the fall_back margin rise with
  // speed and push-off; flight_early falls with speed; flight_late falls with
  // both; heel_strike rises with speed and falls with push-off. So each bound
  // is attained at one of the four (speed, push-off) corners, and enclosing
  // each quantity over (phi, l) there encloses it over the box.
  // Only what each corner bounds is evaluated: eq. 2 at both, eq. 3 and the
  // eq. 6 margins at both, eq. 5 at the two mixed corners; eq. 4 does not
  // depend on push-off and comes with the swings.
  const Interval p_lo = point(push_off.lower()), p_hi = point(push_off.upper());
  const DualInterval plus_low_over = speed_after_strike(slow.over, p_lo, piece.over);
  const Interval plus_low_center = speed_after_strike(slow.center, p_lo, piece.center);
  const DualInterval plus_high_over = speed_after_strike(fast.over, p_hi, piece.over);
  const Interval plus_high_center = speed_after_strike(fast.center, p_hi, piece.center);

  constexpr auto fe = static_cast<std::size_t>(FailureMode::flight_early);
  constexpr auto hs = static_cast<std::size_t>(FailureMode::heel_strike);
  constexpr auto fl = static_cast<std::size_t>(FailureMode::flight_late);
  constexpr auto fb = static_cast<std::size_t>(FailureMode::fall_back);
  StepEnclosure e;
  e.margin_lo[fe] = fast.flight_early.lower();
  e.margin_hi[fe] = slow.flight_early.upper();
  e.margin_lo[hs] = tight(heel_strike_margin(slow.center, p_hi, piece.center),
                          heel_strike_margin(slow.over, p_hi, piece.over), piece).lower();
  e.margin_hi[hs] = tight(heel_strike_margin(fast.center, p_lo, piece.center),
                          heel_strike_margin(fast.over, p_lo, piece.over), piece).upper();
  e.margin_lo[fl] = tight(flight_late_margin(plus_high_center, piece.center), flight_late_margin(plus_high_over, piece.over),
                          piece).lower();
  e.margin_hi[fl] = tight(flight_late_margin(plus_low_center, piece.center), flight_late_margin(plus_low_over, piece.over),
                          piece).upper();
  e.margin_lo[fb] = tight(fall_back_margin(plus_low_center, piece.center), fall_back_margin(plus_low_over, piece.over),
                          piece).lower();
  e.margin_hi[fb] = tight(fall_back_margin(plus_high_center, piece.center), fall_back_margin(plus_high_over, piece.over),
                          piece).upper();
  if (next_if_fall_free_only && !e.fall_free()) return e;
  if (e.margin_hi[fb] > 0.0) {
    // Every fall-free point has w_plus above the fall-back limit, where eq. 3
    // rises with w_plus, so the fast, strong corner bounds it from above...
    const Interval next_high = tight(swing_up(plus_high_center, piece.center), swing_up(plus_high_over, piece.over), piece);
    if (!boost::numeric::empty(next_high)) {
      e.next_hi = next_high.upper();
      // ... and the slow, weak corner from below only where that corner is
      // itself above the fall-back limit: below it, w_plus may even be
      // negative and its square large, and fall-free points come as close
      // to w_next = 0 as they like.
      e.next_lo = 0.0;
      if (e.margin_lo[fb] > 0.0) {
        const Interval next_low = tight(swing_up(plus_low_center, piece.center), swing_up(plus_low_over, piece.over), piece);
        if (!boost::numeric::empty(next_low)) e.next_lo = next_low.lower();
      }
    }
  }
  return e;
}

namespace {

StepEnclosure enclose_piece(const Interval& speed, const Interval& push_off, const AnglePiece& piece,
                            const Walker& walker, int depth_left) {
  const StepEnclosure e =
      piece.monotone
          ? enclose_step_corners(swing_down(speed.lower(), piece), swing_down(speed.upper(), piece), push_off, piece)
          : enclose_natural(speed, push_off, step_geometry(piece.step_angle, piece.leg_length, walker));
  bool undecided = false;
  for (FailureMode mode : kFailureModes) undecided |= e.status(mode) == ModeStatus::undecided;
  if (!undecided || e.falls() || depth_left <= 0) return e;

  // Bisect the relatively wider of step angle and leg length.
  const Interval& angle = piece.step_angle;
  const Interval& leg = piece.leg_length;
  const double angle_rel = boost::numeric::width(angle) / std::max(1e-12, std::abs(boost::numeric::median(angle)));
  const double leg_rel = boost::numeric::width(leg) / std::max(1e-12, std::abs(boost::numeric::median(leg)));
  const bool split_angle = angle_rel >= leg_rel;
  const auto [a, b] = boost::numeric::bisect(split_angle ? angle : leg);
  StepEnclosure out = enclose_piece(speed, push_off, prepare_piece(split_angle ? a : angle, split_angle ? leg : a, walker),
                                    walker, depth_left - 1);
  out.merge(enclose_piece(speed, push_off, prepare_piece(split_angle ? b : angle, split_angle ? leg : b, walker), walker,
                          depth_left - 1));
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

PreparedControls prepare_controls(const Interval& push_off, const Interval& step_angle, const Interval& leg_length,
                                  const Walker& walker, const EnclosureOptions& options) {
  const int angle_pieces = std::max(1, options.angle_pieces);
  const int leg_pieces = std::max(1, options.leg_pieces);
  PreparedControls out{push_off, {}};
  for (int a = 0; a < angle_pieces; ++a)
    for (int b = 0; b < leg_pieces; ++b)
      out.pieces.push_back(prepare_piece(piece(step_angle, a, angle_pieces), piece(leg_length, b, leg_pieces), walker));
  return out;
}

StepEnclosure enclose_step(const Interval& speed, const PreparedControls& controls, const Walker& walker,
                           const EnclosureOptions& options) {
  StepEnclosure out;
  for (const AnglePiece& p : controls.pieces) out.merge(enclose_piece(speed, controls.push_off, p, walker, options.max_depth));
  return out;
}

StepEnclosure enclose_step(const StepBox& box, const Walker& walker, const EnclosureOptions& options) {
  return enclose_step(box.speed, prepare_controls(box.push_off, box.step_angle, box.leg_length, walker, options), walker,
                      options);
}

}  // namespace ipwalk
