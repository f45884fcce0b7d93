// The size-steps trade-off of goal sets, as the design engine sees it: for
// each number of worst-case steps, the smallest goal interval around a
// target (by width, or by radius about the target) whose level sets
// (synthesis.hpp) reach all of [0, speed_max] within that many steps. A design estimate in double precision: `design` builds the
// table of a chosen point and certifies it with the verifier.
#pragma once

#include <optional>
#include <vector>

#include "ipwalk/synthesis.hpp"

namespace ipwalk {

struct FrontOptions {
  SynthesisOptions synthesis;
  int offsets = 10;    ///< goal positions tried per width (where the target sits in the goal)
  int max_steps = 40;  ///< levels grown before a goal counts as "never entered"
};

/// One goal interval and the steps the design engine needs to enter it.
struct GoalChoice {
  Range goal;
  int steps = 0;
};

/// The narrowest goal interval around `target` that some command per measured
/// piece keeps invariant, searched over goal positions; nullopt if none.
std::optional<Range> narrowest_invariant_goal(const WindowModel& model, double target, const FrontOptions& options = {},
                                              GoalMeasure measure = GoalMeasure::width);

/// For a goal width: the position with the fewest steps (ties: the target
/// nearest the middle); nullopt if no position is invariant with finite steps.
std::optional<GoalChoice> best_goal_of_width(const WindowModel& model, double target, double width,
                                             const FrontOptions& options = {});

/// For a radius about the target: the goal [target - radius, target + radius]
/// (clipped to [0, speed_max]), else the best of a few goals of that radius
/// with one edge drawn in (fewest steps; ties: the target nearest the
/// middle); nullopt if none is invariant with finite steps.
std::optional<GoalChoice> best_goal_of_radius(const WindowModel& model, double target, double radius,
                                              const FrontOptions& options = {});

/// The best goal of a size in `measure` (best_goal_of_width or best_goal_of_radius).
std::optional<GoalChoice> best_goal_of(const WindowModel& model, double target, double size, GoalMeasure measure,
                                       const FrontOptions& options = {});

/// The front over sizes `measure_of(narrowest) * (1 + r)` for the given
/// relative excesses r: per step count k, the smallest goal found with at
/// most k steps (the list is sorted by steps, sizes strictly decreasing with
/// steps, so no point is dominated).
std::vector<GoalChoice> goal_front(const WindowModel& model, double target, Range narrowest,
                                   const std::vector<double>& excesses, const FrontOptions& options = {},
                                   GoalMeasure measure = GoalMeasure::width);

}  // namespace ipwalk
