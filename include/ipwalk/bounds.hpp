// A proved lower bound on how narrow a goal set can be: no static feedback of
// the measured speed, however it is built, holds an interval of true speeds
// around the target narrower than this (or of smaller radius about it).
//
// What the bound assumes: the step map and failure modes of docs/model.md; the
// disturbance box D of the config, whose errors may take any value in it at
// every step (width_lower_bound and radius_lower_bound use only its corners in
// (dl, dphi) and the ends of dp, so they also hold if the errors only take
// those values; steps_width_lower_bound needs the whole box, whose landings
// from a window form an interval); commands in
// [0, push_off_max] x [0, step_angle_max] chosen as any function of the
// measured speed; and "holds" meaning robust invariance: from every true
// speed of [a, b] and every measurement of it, every step is fall-free and
// lands in [a, b] again.
//
// The proof: a command at measured speed y serves every true speed of
// [y - dw, y + dw] inside [a, b] at once. For the lowest such window
// [a, min(b, a + 2 dw)], the highest [max(a, b - 2 dw), b] and windows in
// between, branch and bound over boxes of (a, b) shows with outward-rounded
// interval arithmetic (an inner bisection over the commanded step angle,
// push-off thresholds in closed form, window.hpp) that some window has no
// command at all: every box whose narrowest interval is narrower than the
// bound is refuted.
#pragma once

#include <chrono>
#include <cstddef>
#include <optional>

#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

struct BoundOptions {
  double tolerance = 1e-3;     ///< rad/s: the (a, b) boxes left unrefuted at the end are this small
  int angle_depth = 12;        ///< bisections of the commanded step angle per window (at most 30)
  int middle_windows = 3;      ///< windows tried between the lowest and the highest
  std::size_t max_boxes = 400000;  ///< give up (no bound) beyond this many (a, b) boxes
  /// rad/s: the finest box of speeds, goal bottoms and landings of the K-step
  /// proof (steps_width_lower_bound); coarser is quicker and weaker.
  double reach_step = 1.0 / 1024;
  /// Past this, the search stops with the bound proved so far (timed_out).
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
};

struct GoalBound {
  double bound = 0.0;          ///< no invariant interval around the target has width (or radius) below this
  Range witness{};             ///< the (a, b) box edge where the search stopped: intervals near it are not refuted
  std::size_t boxes = 0;       ///< (a, b) boxes examined
  double seconds = 0.0;
  /// Stopped at the deadline: `bound` is still proved (every interval not yet
  /// refuted is at least this wide) but weaker than the search would give.
  bool timed_out = false;
};

/// The proved lower bounds on the width b - a and on the radius
/// max(target - a, b - target) of any robustly invariant interval [a, b]
/// holding `target`; nullopt if the search exceeds options.max_boxes.
std::optional<GoalBound> width_lower_bound(const Config& config, double target, const BoundOptions& options = {});
std::optional<GoalBound> radius_lower_bound(const Config& config, double target, const BoundOptions& options = {});

/// A proved lower bound on the width (or the radius about the target) of a
/// goal set that every speed enters within a number of worst-case steps.
struct StepsBound {
  int steps = 0;
  /// bound: no such goal set holding the target is narrower (has a smaller
  /// radius); boxes: widths (radii) tried
  GoalBound goal;
  bool from_reach = false;  ///< the reach proof raised it above the invariance bound
};

/// The proved lower bound on the width of any goal set [a, b] holding
/// `target` that a static measured-speed feedback holds (width_lower_bound's
/// proof) and makes every true speed of [0, speed_max], standstill and
/// speed_max included, enter within `steps` worst-case steps. For each goal,
/// it refutes the chain of the slowest reachable speeds up from standstill or
/// that of the fastest down from speed_max: the end window of one
/// measurement, single reachable speeds after it (a relaxation), and at the
/// last step the window of the spread a landing surely has, served into the
/// goal. Widths bisected to options.tolerance; same assumptions as above.
std::optional<StepsBound> steps_width_lower_bound(const Config& config, double target, int steps,
                                                  const BoundOptions& options = {});

/// The same for the radius max(target - a, b - target): every goal of radius
/// at most r lies inside [target - r, target + r], so refuting the chains'
/// entry into that one interval refutes them all; bisected on r from
/// radius_lower_bound's bound.
std::optional<StepsBound> steps_radius_lower_bound(const Config& config, double target, int steps,
                                                   const BoundOptions& options = {});

/// The inner test, exposed for tests: true when it is proved that no command
/// keeps every true speed of [speed_lo, speed_hi] stepping fall-free into
/// [next_lo, next_hi] at every corner of D.
bool window_refuted(const Config& config, double speed_lo, double speed_hi, double next_lo, double next_hi,
                    const BoundOptions& options = {});

}  // namespace ipwalk
