#include "ipwalk/bounds.hpp"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <unordered_map>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <vector>

#include "ipwalk/interval.hpp"
#include "ipwalk/window.hpp"

namespace ipwalk {
namespace {

using R = OutwardRounding;

/// A window of true speeds that must step into a target, relaxed so that
/// refuting it refutes every (a, b) of a box: `landing` gives the speeds and
/// targets of the landing thresholds (its slowest speed lands at or above
/// next_lo, its fastest at or below next_hi), `ends` the slowest and the
/// fastest speed for the failure modes (its targets unused). The two differ
/// where one variable is both a speed and its target: the lowest window's
/// bottom a must land at or above a itself, the highest window's top b at or
/// below b.
struct Window {
  SpeedTarget<double> landing, ends;
};

/// A window whose thresholds all use the same speeds and target.
Window plain(double speed_lo, double speed_hi, double next_lo, double next_hi) {
  const SpeedTarget<double> t{speed_lo, speed_hi, next_lo, next_hi};
  return {t, t};
}

class Prover {
 public:
  /// Every proof goes through a Prover: the floating-point environment is
  /// checked here, once per proof (require_subnormals).
  Prover(const Config& config, const BoundOptions& options) : config_(config), options_(options) { require_subnormals(); }

  /// A command at step angle `angle` serves the window at every corner of D,
  /// in double precision: then no proof of the contrary is worth trying (this
  /// only ever skips a proof, so it cannot make the bound unsound).
  bool served_at(const Window& w, double angle) const {
    const Disturbance& d = config_.disturbance;
    double least = 0.0, most = config_.limits.push_off_max;
    // The corners in the order refuted() takes them, stopping where the
    // answer is no (least only rises and most only falls).
    for (const auto& [sa, sl] : {std::pair{-1.0, -1.0}, std::pair{1.0, 1.0}, std::pair{-1.0, 1.0}, std::pair{1.0, -1.0}}) {
      const double applied = angle + sa * d.step_angle;
      if (!(applied > 0.0 && applied < 0.25 * M_PI)) return false;
      const StepGeometry<double> g = step_geometry(applied, config_.walker.leg_length + sl * d.leg_length, config_.walker);
      const TargetThresholds<double> x =
          target_thresholds(swings(w, g), least_next(w), w.landing.next_hi, d.push_off, 0.0, g);
      if (!(x.flight_early > 0.0)) return false;
      least = std::max({least, x.reach, x.stall});
      most = std::min({most, x.overshoot, x.strike, x.lift});
      if (!(least < most - 1e-9)) return false;
    }
    return true;
  }

  /// A grid angle outward from the last serving one that serves the window
  /// (double precision): then the window is open.
  bool served_nearby(const Window& w) const {
    constexpr int kAngles = 64, kReach = 8;
    const double step = config_.limits.step_angle_max / kAngles;
    const int from = std::clamp(static_cast<int>(std::lround(hint_ / step)), 0, kAngles);
    for (int i = 0; i <= 2 * kReach; ++i) {
      const int k = from + ((i % 2 == 0) ? i / 2 : -(i + 1) / 2);
      if (k < 0 || k > kAngles) continue;
      if (served_at(w, step * k)) {
        hint_ = step * k;
        return true;
      }
    }
    return false;
  }

  /// No command serves the window at every corner of D (proved).
  bool refuted(const Window& w) const {
    // Nearby boxes are usually served where the last open window was.
    if (served_nearby(w)) return false;
    const Disturbance& d = config_.disturbance;
    // Commanded step angles still to refute: node k of the dyadic tree over
    // [0, step_angle_max] (root 1, children 2k and 2k + 1), its depth left.
    std::vector<std::pair<std::uint32_t, int>> open = {{1u, options_.angle_depth}};
    while (!open.empty()) {
      const auto [node, depth] = open.back();
      open.pop_back();
      const Corners& corners = corners_of(node);
      // At or below dphi the applied angle can be 0 or less: with the
      // push-off error at its top (> 0, or a push-off of 0) eq. 5's margin is <= 0.
      if (corners.angle.upper() <= d.step_angle) continue;
      // The mean-value form, intersected with the natural extension its Jets
      // carry. (The natural extension on its own was tried first until
      // 2026-12-18, at about a quarter of the cost of every node. It decided
      // 3-7 % of the nodes, and in 7.4 M nodes of both configs' designs and
      // 3-step limits, and 46 M of a review's random windows, this decides
      // each of them too at the default depth. Not by construction: a Jet
      // divides as f (1/g), which can be an ulp wider than f / g, and at
      // depth 3 the review found 4 nodes, margins of 1e-14, that only the
      // natural extension refuted. Either way the bound is proved.)
      // The corners in the order that decides soonest (the least push-off is
      // mostly set at the long leg and the larger angle, corner 3, the most
      // at the short leg and the smaller, corner 0: 95 % of the decided nodes
      // need only these two), stopping where decided: least only rises and
      // most only falls (std::max and std::min pass NaN over), so a decision
      // on some corners is the decision on all four.
      double least = 0.0, most = config_.limits.push_off_max;
      bool decided = false;
      for (const std::size_t k : {0u, 3u, 1u, 2u}) {
        const std::optional<Corner>& c = corners.corner[k];
        if (!c) continue;  // outside (0, 45 deg) the thresholds turn around: this corner says nothing
        const Thresholds t = thresholds(w, *c, corners.angle);
        least = std::max({least, t.reach.lower(), t.stall.lower()});
        most = std::min({most, t.overshoot.upper(), t.strike.upper(), t.lift.upper()});
        // Eq. 4 failing for every angle of the interval decides it too; NaN thresholds prove nothing.
        decided = t.flight_early.upper() <= 0.0 || (least > most && !std::isnan(least) && !std::isnan(most));
        if (decided) break;
      }
      if (decided) continue;
      if (depth <= 0) {
        hint_ = boost::numeric::median(corners.angle);
        return false;
      }
      // The half nearer to the last serving angle first: an open window is
      // usually open there.
      const bool upper_first = hint_ > boost::numeric::median(corners.angle);
      open.push_back({upper_first ? 2 * node : 2 * node + 1, depth - 1});
      open.push_back({upper_first ? 2 * node + 1 : 2 * node, depth - 1});
    }
    return true;
  }

  /// Some window of every interval [a, b], a in [a0, a1], b in [b0, b1], is refuted.
  bool box_refuted(double a0, double a1, double b0, double b1) const {
    const double dw = config_.disturbance.speed;
    const double two_dw_lo = R::down(2.0 * dw), two_dw_hi = R::up(2.0 * dw);
    // The lowest window [a, min(b, a + 2 dw)] and the highest [max(a, b - 2 dw), b]:
    // the thresholds fall with the slowest speed and rise with the fastest, so
    // the box's most favourable ends give conditions every (a, b) must meet.
    // The lowest window's bottom a lands at or above a: its threshold rises
    // with a, so a0 bounds it; the highest's top b at or below b: b1 bounds it.
    const double low_top = std::min(b0, R::down(a0 + two_dw_lo)), high_bottom = std::max(a1, R::up(b1 - two_dw_lo));
    if (refuted({{a0, low_top, a0, b1}, {a1, low_top, a0, b1}})) return true;
    if (refuted({{high_bottom, b1, a0, b1}, {high_bottom, b0, a0, b1}})) return true;
    // Windows [s, s + 2 dw] in between, s = a + theta (b - a - 2 dw) (rising in
    // a and b), where every interval of the box is wider than 2 dw.
    if (!(R::down(b0 - a1) > two_dw_hi)) return false;
    const Interval two_dw = Interval(2.0) * Interval(dw);
    for (int k = 1; k <= options_.middle_windows; ++k) {
      const Interval theta = Interval(static_cast<double>(k)) / Interval(options_.middle_windows + 1.0);
      const Interval s_lo = Interval(a0) + theta * (Interval(b0) - Interval(a0) - two_dw);
      const Interval s_hi = Interval(a1) + theta * (Interval(b1) - Interval(a1) - two_dw);
      if (refuted(plain(s_hi.upper(), (s_lo + two_dw).lower(), a0, b1))) return true;
    }
    return false;
  }

 private:
  using AngleSlope = ceres::Jet<Interval, 1>;
  using Thresholds = TargetThresholds<Interval>;

  /// One corner of (dphi, dl) over a node's interval of commanded angles: the
  /// geometry with its slope in the angle, and at the interval's centre.
  struct Corner {
    StepGeometry<AngleSlope> over;
    StepGeometry<Interval> centre;
  };
  /// A node of the step-angle tree with its four corners, shared by every
  /// window the search tries.
  struct Corners {
    Interval angle;
    std::array<std::optional<Corner>, 4> corner;
  };

  /// The thresholds of a window over a node's angles: the mean-value form
  /// (the centre's value plus the slope times the offset), intersected with
  /// the natural extension (the value part of the Jets).
  Thresholds thresholds(const Window& w, const Corner& c, const Interval& angle) const {
    const Interval offset = angle - Interval(boost::numeric::median(angle));
    const auto tight = [&](const Interval& centre, const AngleSlope& x) {
      const Interval mean_value = centre + x.v[0] * offset;
      if (!std::isfinite(mean_value.lower()) || !std::isfinite(mean_value.upper())) return x.a;
      if (!boost::numeric::overlap(mean_value, x.a)) return x.a;  // cannot happen for sound bounds
      return boost::numeric::intersect(mean_value, x.a);
    };
    const Interval next_lo(least_next(w)), next_hi(w.landing.next_hi);
    const Interval push_error(config_.disturbance.push_off), no_margin(0.0);
    const Thresholds at_centre = target_thresholds(swings(w, c.centre), next_lo, next_hi, push_error, no_margin, c.centre);
    const TargetThresholds<AngleSlope> over = target_thresholds(
        swings(w, c.over), AngleSlope(next_lo), AngleSlope(next_hi), AngleSlope(push_error), AngleSlope(no_margin), c.over);
    return Thresholds{tight(at_centre.reach, over.reach),         tight(at_centre.stall, over.stall),
                      tight(at_centre.overshoot, over.overshoot), tight(at_centre.strike, over.strike),
                      tight(at_centre.lift, over.lift),           tight(at_centre.flight_early, over.flight_early)};
  }

  /// The least next speed of a window's landing (below 0 counts as 0: any
  /// speed that reaches mid-stance).
  static double least_next(const Window& w) { return std::max(0.0, w.landing.next_lo); }

  /// The swings of a window's thresholds (the landing thresholds at its
  /// `landing` speeds, the failure modes at its `ends`), each distinct speed's once.
  template <typename T>
  static ThresholdSwings<T> swings(const Window& w, const StepGeometry<T>& g) {
    const auto at = [&](double speed) { return swing_down(T(speed), g); };
    const Swing<T> landing_slow = at(w.landing.speed_lo), landing_fast = at(w.landing.speed_hi);
    return {landing_slow, landing_fast, w.ends.speed_lo == w.landing.speed_lo ? landing_slow : at(w.ends.speed_lo),
            w.ends.speed_hi == w.landing.speed_hi ? landing_fast : at(w.ends.speed_hi)};
  }

  const Corners& corners_of(std::uint32_t node) const {
    auto [it, fresh] = corners_.try_emplace(node);
    if (fresh) {
      Corners& c = it->second;
      // The node's interval: bisect from the root along the node's bits.
      c.angle = Interval(0.0, config_.limits.step_angle_max);
      for (int bit = std::bit_width(node) - 2; bit >= 0; --bit) {
        const auto [lo, hi] = boost::numeric::bisect(c.angle);
        c.angle = (node >> bit & 1u) ? hi : lo;
      }
      const Disturbance& d = config_.disturbance;
      const double quarter_pi = boost::numeric::interval_lib::pi_half<Interval>().lower() * 0.5;
      const Interval centre(boost::numeric::median(c.angle));
      int k = 0;
      for (double sa : {-1.0, 1.0}) {
        for (double sl : {-1.0, 1.0}) {
          const Interval applied = c.angle + Interval(sa * d.step_angle);
          const Interval leg = Interval(config_.walker.leg_length) + Interval(sl * d.leg_length);
          if (applied.lower() > 0.0 && applied.upper() < quarter_pi) {
            c.corner[static_cast<std::size_t>(k)] =
                Corner{step_geometry(AngleSlope(applied, 0), AngleSlope(leg), config_.walker),
                       step_geometry(centre + Interval(sa * d.step_angle), leg, config_.walker)};
          }
          ++k;
        }
      }
    }
    return it->second;
  }

  const Config& config_;
  const BoundOptions& options_;
  mutable std::unordered_map<std::uint32_t, Corners> corners_;
  mutable double hint_ = 0.0;  ///< a step angle that served a recent window (one prover per search, one thread)
};

struct Box {
  double a0, a1, b0, b1;
  double key;
  bool operator>(const Box& o) const { return key > o.key; }
};

/// Branch and bound over boxes of (a, b), a <= target <= b, in order of the
/// least objective a box holds: the first box too small to split that is not
/// refuted has the least objective of everything not refuted.
std::optional<GoalBound> bound(const Config& config, double target, const BoundOptions& options,
                               const std::function<double(const Box&)>& least_objective) {
  const auto start = std::chrono::steady_clock::now();
  if (!(target >= 0.0 && target <= config.limits.speed_max)) {
    throw InputError("limits: target " + std::to_string(target) + " is outside [0, speed_max = " +
                     std::to_string(config.limits.speed_max) + "]");
  }
  if (!(options.tolerance > 0.0)) throw InputError("limits: the tolerance must be positive");
  const Prover prover(config, options);
  const double span = config.limits.speed_max;  // no goal set of interest is wider
  std::priority_queue<Box, std::vector<Box>, std::greater<Box>> open;
  Box whole{std::max(0.0, target - span), target, target, target + span, 0.0};
  whole.key = least_objective(whole);
  open.push(whole);
  GoalBound out;
  while (!open.empty()) {
    const Box b = open.top();
    open.pop();
    if (++out.boxes > options.max_boxes) return std::nullopt;
    // Past the deadline, the search stops where it is: best first, every box
    // still open, and this one, has at least this least objective.
    out.timed_out = std::chrono::steady_clock::now() > options.deadline;
    if (!out.timed_out && prover.box_refuted(b.a0, b.a1, b.b0, b.b1)) continue;
    const bool small = b.a1 - b.a0 <= options.tolerance && b.b1 - b.b0 <= options.tolerance;
    if (small || out.timed_out) {
      out.bound = std::max(0.0, b.key);
      out.witness = {b.a0, b.b1};
      out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      return out;
    }
    Box x = b, y = b;
    if (b.a1 - b.a0 >= b.b1 - b.b0) {
      const double mid = 0.5 * (b.a0 + b.a1);
      x.a1 = mid;
      y.a0 = mid;
    } else {
      const double mid = 0.5 * (b.b0 + b.b1);
      x.b1 = mid;
      y.b0 = mid;
    }
    x.key = least_objective(x);
    y.key = least_objective(y);
    open.push(x);
    open.push(y);
  }
  // Everything refuted: no invariant interval of width (or radius) below the
  // whole search region; the bound is its edge.
  out.bound = span;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

/// The K-step reach bound (steps_width_lower_bound). For goals [a, b] with a
/// in a given range and b - a <= W, it refutes every chain of reachable speeds
/// that enters the goal within K steps from one end of [0, speed_max]: up from
/// standstill, following the slowest reachable speeds, or down from speed_max,
/// following the fastest. A chain starts at the end window ([0, 2 dw] or
/// [speed_max - 2 dw, speed_max]: one measurement serves it), goes on through
/// single reachable speeds (a relaxation: one speed is easier to serve than a
/// window), and at the last step must serve the window of the spread that one
/// speed's landing surely has (all of it reachable, within one measurement).
class ReachProver {
 public:
  enum class From { standstill, speed_max };

  /// `step`: the finest box of speeds, goals and landings (rad/s).
  ReachProver(const Config& config, const Prover& prover, From from, Range goal_bottom, double width, double step)
      : prover_(prover), config_(config), rising_(from == From::standstill), goal_bottom_(goal_bottom),
        width_(width), step_(step) {}

  /// The edges a proof found: the speeds beyond which last-step windows (per
  /// spread) and single speeds of earlier steps (nearest the last first) are
  /// refuted. A proof for fewer goals (a narrower range of a, or a smaller
  /// width) refutes at least as much, so it may start from them.
  struct Edges {
    std::vector<double> last, singles;
  };

  /// No chain of `steps` steps from the end enters a goal (proved). `edges`:
  /// where a proof for more goals stopped (empty: from the end), updated.
  bool refuted(int steps, Edges& edges) {
    // The end window of one measurement (y = dw, or speed_max - dw), rounded
    // inward: a part of a window is served wherever the window is.
    const double two_dw = R::down(2.0 * config_.disturbance.speed), top = config_.limits.speed_max;
    const Window start = rising_ ? plain(0.0, std::min(two_dw, top), 0.0, 0.0)
                                 : plain(std::min(top, std::max(0.0, R::up(top - two_dw))), top, 0.0, 0.0);
    if (steps == 1) return goal_refuted(start);
    const std::vector<double> s = spreads();
    const double end = rising_ ? 0.0 : top;
    edges.last.resize(s.size(), end);
    edges.singles.resize(static_cast<std::size_t>(steps - 2), end);
    // Last step: windows of spread s_i refuted beyond edge_[i] (below it rising, above it falling).
    for (std::size_t i = 0; i < s.size(); ++i) {
      // A window holding a refuted one is refuted: a wider spread's edge is
      // at least the narrower's.
      const double from = i == 0 ? edges.last[i]
                          : rising_ ? std::max(edges.last[i], edges.last[i - 1])
                                    : std::min(edges.last[i], edges.last[i - 1]);
      edges.last[i] = first_open(from, s[i], [&](const Window& w) { return goal_refuted(w); });
    }
    edge_ = edges.last;
    if (steps == 2) return spread_refuted(start);
    // Single speeds one step before the last, and earlier, refuted beyond their edge.
    edges.singles[0] = first_open(edges.singles[0], -1.0, [&](const Window& w) { return spread_refuted(w); });
    for (std::size_t k = 1; k < edges.singles.size(); ++k) {
      const double beyond = edges.singles[k - 1];
      edges.singles[k] = first_open(edges.singles[k], -1.0, [&](const Window& w) { return beyond_refuted(w, beyond); });
    }
    return beyond_refuted(start, edges.singles.back());
  }

 private:
  static constexpr double kUnbounded = 1e6;  ///< rad/s: a next speed no step reaches

  /// The window spreads of the last step, 0 to 2 dw.
  std::vector<double> spreads() const {
    constexpr int kSpreads = 8;
    std::vector<double> s;
    for (int i = 0; i <= kSpreads; ++i) s.push_back(R::down(2.0 * config_.disturbance.speed * i / kSpreads));
    return s;
  }

  /// No command steps w into a goal: for a in [a0, a1], into [a0, a1 + W].
  bool goal_refuted(const Window& w) const {
    return split_refuted(goal_bottom_[0], goal_bottom_[1], [&](double a0, double a1) {
      return prover_.refuted(with_next(w, a0, R::up(a1 + width_)));
    });
  }
  /// No command lands w's tracked speed (its slowest rising, fastest falling) beyond `edge`.
  bool beyond_refuted(const Window& w, double edge) const {
    return prover_.refuted(rising_ ? with_next(w, edge, kUnbounded) : with_next(w, 0.0, edge));
  }
  /// Every landing of w leaves a last-step window refuted. A landing with
  /// tracked speed e and spread sigma in the class [s_i, s_{i+1}) holds the
  /// reachable window of spread min(sigma, 2 dw) >= s_i at e, refuted unless
  /// e is at or beyond edge_[i]; so landings with e between edge_[i] and the
  /// outermost edge and spread below s_{i+1}, and all landings beyond the
  /// outermost edge, must be refuted.
  bool spread_refuted(const Window& w) const {
    const std::vector<double> s = spreads();
    const double outer = rising_ ? *std::max_element(edge_.begin(), edge_.end())
                                 : *std::min_element(edge_.begin(), edge_.end());
    if (!beyond_refuted(w, outer)) return false;
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double next = i + 1 < s.size() ? s[i + 1] : kUnbounded;
      const double lo = rising_ ? edge_[i] : outer, hi = rising_ ? outer : edge_[i];
      if (!(lo < hi)) continue;
      const bool ok = split_refuted(lo, hi, [&](double e0, double e1) {
        return prover_.refuted(rising_ ? with_next(w, e0, R::up(e1 + next))
                                       : with_next(w, std::max(0.0, R::down(e0 - next)), e1));
      });
      if (!ok) return false;
    }
    return true;
  }

  /// refute(lo', hi') for boxes covering [lo, hi], bisected down to step_.
  template <typename Refute>
  bool split_refuted(double lo, double hi, const Refute& refute) const {
    if (refute(lo, hi)) return true;
    if (hi - lo <= step_) return false;
    const double mid = 0.5 * (lo + hi);
    return split_refuted(lo, mid, refute) && split_refuted(mid, hi, refute);
  }

  /// The first tracked speed e from `from` (refuted before it) away from the
  /// chain's end (a box of step_) whose window of `spread` at e ([e, e +
  /// spread] rising, [e - spread, e] falling; spread < 0: the single speed e)
  /// is not refuted: every e before it is. The far end of [0, speed_max] if
  /// none is open.
  template <typename Refute>
  double first_open(double from, double spread, const Refute& refute) const {
    std::vector<std::pair<double, double>> open = {rising_ ? std::pair{from, config_.limits.speed_max}
                                                           : std::pair{0.0, from}};
    while (!open.empty()) {
      const auto [lo, hi] = open.back();
      open.pop_back();
      // Every window of the box holds its windows' common part (rounded
      // inward): refuting it (thresholds at their most favourable ends)
      // refutes them all.
      const double bottom = rising_ || spread < 0.0 ? hi : R::up(hi - spread);
      const double top = !rising_ || spread < 0.0 ? lo : R::down(lo + spread);
      if (refute(plain(bottom, top, 0.0, 0.0))) continue;
      if (hi - lo <= step_) return rising_ ? lo : hi;
      const double mid = 0.5 * (lo + hi);
      // Nearest the chain's end last, so that it is taken first.
      open.push_back(rising_ ? std::pair{mid, hi} : std::pair{lo, mid});
      open.push_back(rising_ ? std::pair{lo, mid} : std::pair{mid, hi});
    }
    return rising_ ? config_.limits.speed_max : 0.0;
  }

  static Window with_next(Window w, double next_lo, double next_hi) {
    w.landing.next_lo = w.ends.next_lo = next_lo;
    w.landing.next_hi = w.ends.next_hi = next_hi;
    return w;
  }

  const Prover& prover_;
  const Config& config_;
  bool rising_;
  Range goal_bottom_;  ///< the range of the goal's bottom a
  double width_, step_;
  std::vector<double> edge_;
};

/// Every goal [a, b] holding `target` of the given size is refuted by one of
/// the two chains, each starting from its `edges` (updated). Width w: the
/// goals with a in [target - w, target] and b - a <= w. Radius r: the one
/// interval [target - r, target + r] (a bottom range of one point), which
/// holds every goal of radius at most r. (Splitting the range of a between
/// the chains was tried: on the shipped configs each bound comes from one
/// chain alone, at 4-5x the time.)
bool steps_refuted(const Config& config, const Prover& prover, double target, int steps, double size,
                   GoalMeasure measure, double step, ReachProver::Edges& up, ReachProver::Edges& down) {
  const double bottom = std::max(0.0, R::down(target - size));
  const Range a = measure == GoalMeasure::width ? Range{bottom, target} : Range{bottom, bottom};
  const double width = measure == GoalMeasure::width ? size : R::up(R::up(target + size) - bottom);
  return ReachProver(config, prover, ReachProver::From::standstill, a, width, step).refuted(steps, up) ||
         ReachProver(config, prover, ReachProver::From::speed_max, a, width, step).refuted(steps, down);
}

/// steps_width_lower_bound and steps_radius_lower_bound: bisection on the
/// size from the invariance bound.
std::optional<StepsBound> steps_lower_bound(const Config& config, double target, int steps, GoalMeasure measure,
                                            const BoundOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (steps < 1) throw InputError("limits: the step count must be at least 1, got " + std::to_string(steps));
  const std::optional<GoalBound> invariant = measure == GoalMeasure::width ? width_lower_bound(config, target, options)
                                                                           : radius_lower_bound(config, target, options);
  if (!invariant) return std::nullopt;
  StepsBound out{steps, *invariant, false};
  out.goal.boxes = 0;
  // Bisection on the size, refuted at `proved`, not (yet) at `open`: first
  // with coarse boxes (each proof quick), then with fine ones just above.
  if (!(options.reach_step > 0.0)) throw InputError("limits: the reach proof's step must be positive");
  const double fine = options.reach_step, coarse = std::max(fine, 1.0 / 256), reach = 0.01;
  const Prover prover(config, options);
  // The edges of the smallest size not refuted: a proof for a size at most
  // that (fewer goals) may start from them, never one for a larger one.
  ReachProver::Edges open_up, open_down;
  double open_size = std::numeric_limits<double>::infinity();
  const auto refuted = [&](double size, double step) {
    ++out.goal.boxes;
    if (std::chrono::steady_clock::now() > options.deadline) out.goal.timed_out = true;
    if (out.goal.timed_out) return false;
    const bool seeded = size <= open_size;
    ReachProver::Edges up = seeded ? open_up : ReachProver::Edges{}, down = seeded ? open_down : ReachProver::Edges{};
    if (steps_refuted(config, prover, target, steps, size, measure, step, up, down)) return true;
    if (seeded) {
      open_up = std::move(up);
      open_down = std::move(down);
      open_size = size;
    }
    return false;
  };
  const double largest = config.limits.speed_max;
  double proved = invariant->bound, open = largest;
  const auto bisect = [&](double step) {
    while (open - proved > options.tolerance && !out.goal.timed_out) {
      const double mid = 0.5 * (proved + open);
      (refuted(mid, step) ? proved : open) = mid;
    }
  };
  if (refuted(proved, coarse) || (fine < coarse && refuted(proved, fine))) {
    bisect(coarse);
    if (fine < coarse) {
      open = std::min(largest, proved + reach);
      while (open < largest && refuted(open, fine)) {
        proved = open;
        open = std::min(largest, open + reach);
      }
      bisect(fine);
    }
    out.from_reach = proved > invariant->bound;
  }
  out.goal.bound = proved;
  // The goal bottoms of the smallest size not refuted.
  out.goal.witness = {std::max(0.0, target - open), measure == GoalMeasure::width ? target : target + open};
  out.goal.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace

std::optional<GoalBound> width_lower_bound(const Config& config, double target, const BoundOptions& options) {
  return bound(config, target, options, [](const Box& b) { return R::down(b.b0 - b.a1); });
}

std::optional<GoalBound> radius_lower_bound(const Config& config, double target, const BoundOptions& options) {
  return bound(config, target, options,
               [&](const Box& b) { return std::max({R::down(target - b.a1), R::down(b.b0 - target), 0.0}); });
}

std::optional<StepsBound> steps_width_lower_bound(const Config& config, double target, int steps,
                                                  const BoundOptions& options) {
  return steps_lower_bound(config, target, steps, GoalMeasure::width, options);
}

std::optional<StepsBound> steps_radius_lower_bound(const Config& config, double target, int steps,
                                                   const BoundOptions& options) {
  return steps_lower_bound(config, target, steps, GoalMeasure::radius, options);
}

bool window_refuted(const Config& config, double speed_lo, double speed_hi, double next_lo, double next_hi,
                    const BoundOptions& options) {
  return Prover(config, options).refuted(plain(speed_lo, speed_hi, next_lo, next_hi));
}

}  // namespace ipwalk
