#include "ipwalk/front.hpp"

#include <algorithm>
#include <cmath>

namespace ipwalk {
namespace {

/// The least top b >= target for which [a, b] is invariant, to `tolerance`;
/// nullopt if even [a, a + widest] is not.
std::optional<double> least_top(const WindowModel& model, double a, double target, double widest, double tolerance,
                                const FrontOptions& options, std::vector<int>& hints) {
  const double smax = model.config().limits.speed_max;
  const auto invariant = [&](double b) { return Synthesis(model, {a, b}, options.synthesis).goal_invariant(hints); };
  double holds = std::min(smax, a + widest), fails = std::max(target, a);
  if (!invariant(holds)) return std::nullopt;
  if (invariant(fails)) return fails;
  while (holds - fails > tolerance) {
    const double mid = 0.5 * (holds + fails);
    (invariant(mid) ? holds : fails) = mid;
  }
  return holds;
}

}  // namespace

std::optional<Range> narrowest_invariant_goal(const WindowModel& model, double target, const FrontOptions& options,
                                              GoalMeasure measure) {
  const double smax = model.config().limits.speed_max;
  const double widest = std::min(smax, 1.5), tolerance = 0.5 * options.synthesis.tolerance;
  std::vector<int> hints;
  std::optional<Range> best;
  const auto consider = [&](double a) {
    if (a < 0.0 || a > target) return;
    const std::optional<double> b = least_top(model, a, target, widest, tolerance, options, hints);
    if (b && (!best || measure_of({a, *b}, target, measure) < measure_of(*best, target, measure))) best = Range{a, *b};
  };
  // A coarse scan of the goal's bottom edge, then a finer one around the best.
  const double low = std::max(0.0, target - widest);
  constexpr int kCoarse = 16, kFine = 8;
  for (int i = 0; i <= kCoarse; ++i) consider(low + (target - low) * i / kCoarse);
  if (best) {
    const double step = (target - low) / kCoarse, centre = (*best)[0];
    for (int i = -kFine; i <= kFine; ++i) consider(centre + step * i / kFine);
  }
  return best;
}

std::optional<GoalChoice> best_goal_of_width(const WindowModel& model, double target, double width,
                                             const FrontOptions& options) {
  const double smax = model.config().limits.speed_max;
  const double lo = std::max(0.0, target - width), hi = std::min(target, smax - width);
  if (lo > hi) return std::nullopt;
  SynthesisOptions so = options.synthesis;
  so.max_steps = options.max_steps;
  std::optional<GoalChoice> best;
  const int n = std::max(1, options.offsets);
  for (int i = 0; i < n; ++i) {
    const double a = n == 1 ? lo : lo + (hi - lo) * i / (n - 1);
    const Range goal{a, a + width};
    // A goal needing more steps than the best so far cannot replace it: its
    // levels need not be grown beyond those.
    if (best) so.max_steps = best->steps;
    const std::optional<int> steps = Synthesis(model, goal, so).levels().steps();
    if (!steps) continue;
    const auto off_centre = [&](const Range& g) { return std::abs(0.5 * (g[0] + g[1]) - target); };
    if (!best || *steps < best->steps || (*steps == best->steps && off_centre(goal) < off_centre(best->goal))) {
      best = GoalChoice{goal, *steps};
    }
  }
  return best;
}

std::optional<GoalChoice> best_goal_of_radius(const WindowModel& model, double target, double radius,
                                              const FrontOptions& options) {
  const double smax = model.config().limits.speed_max;
  if (!(radius >= 0.0)) return std::nullopt;
  const Range widest{std::max(0.0, target - radius), std::min(smax, target + radius)};
  SynthesisOptions so = options.synthesis;
  so.max_steps = options.max_steps;
  const auto steps_of = [&](const Range& goal) { return Synthesis(model, goal, so).levels().steps(); };
  if (const std::optional<int> steps = steps_of(widest)) return GoalChoice{widest, *steps};
  // The whole interval of that radius is not entered (or not invariant):
  // goals with one edge drawn in toward the target, a share at a time.
  std::optional<GoalChoice> best;
  constexpr int kShares = 4;
  for (int i = 1; i <= kShares; ++i) {
    const double in = 0.5 * radius * i / kShares;
    for (const Range& goal : {Range{std::min(target, widest[0] + in), widest[1]},
                              Range{widest[0], std::max(target, widest[1] - in)}}) {
      if (best) so.max_steps = best->steps;
      const std::optional<int> steps = steps_of(goal);
      if (steps && (!best || *steps < best->steps)) best = GoalChoice{goal, *steps};
    }
  }
  return best;
}

std::optional<GoalChoice> best_goal_of(const WindowModel& model, double target, double size, GoalMeasure measure,
                                       const FrontOptions& options) {
  return measure == GoalMeasure::width ? best_goal_of_width(model, target, size, options)
                                       : best_goal_of_radius(model, target, size, options);
}

std::vector<GoalChoice> goal_front(const WindowModel& model, double target, Range narrowest,
                                   const std::vector<double>& excesses, const FrontOptions& options,
                                   GoalMeasure measure) {
  std::vector<double> sizes;
  for (double r : excesses) sizes.push_back(measure_of(narrowest, target, measure) * (1.0 + r));
  std::sort(sizes.begin(), sizes.end());
  std::vector<GoalChoice> front;  // sizes increasing, steps strictly decreasing
  for (double size : sizes) {
    const std::optional<GoalChoice> g = best_goal_of(model, target, size, measure, options);
    if (g && (front.empty() || g->steps < front.back().steps)) front.push_back(*g);
  }
  std::reverse(front.begin(), front.end());
  return front;
}

}  // namespace ipwalk
