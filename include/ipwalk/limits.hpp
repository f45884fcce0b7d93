// `ipwalk limits`: how narrow a certified goal set can be, bracketed. Per
// target, the proved lower bounds of bounds.hpp on the width and on the
// radius of any goal set any static feedback can hold, and upper bounds from
// controllers ipwalk builds (with a finer design engine) and certifies.
#pragma once

#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/bounds.hpp"
#include "ipwalk/design.hpp"

namespace ipwalk {

struct LimitsOptions {
  BoundOptions bound;
  /// Widenings of the narrowest invariant goal tried for a certified
  /// controller, as shares of its width (or radius), smallest first.
  std::vector<double> excesses = {0.005, 0.01, 0.02, 0.04, 0.08};
  /// > 0: also prove, per target, the width and the radius bounds of goal
  /// sets every speed enters within this many worst-case steps
  /// (steps_width_lower_bound, steps_radius_lower_bound).
  int steps = 0;
  int threads = 0;       ///< 0 = all cores; the result does not depend on it
  VerifyOptions verify;  ///< cells default to config.verify_cells
  ProgressReport progress{};  ///< told the share of the proofs and controllers done (empty: none)
};

struct TargetLimits {
  double target = 0.0;
  std::optional<GoalBound> width_bound, radius_bound;  ///< proved lower bounds
  std::optional<StepsBound> steps_bound;               ///< proved width bound, if options.steps > 0
  std::optional<StepsBound> steps_radius_bound;        ///< proved radius bound, if options.steps > 0
  /// The certified controllers of the upper bounds: the narrowest goal set,
  /// and the one of least radius about the target.
  std::optional<DesignedController> narrowest, centred;
  double seconds = 0.0;

  std::optional<double> width_upper() const;
  std::optional<double> radius_upper() const;
  /// A proved lower bound was stopped early by the deadline (still proved, weaker).
  bool bounds_timed_out() const;
};

struct LimitsReport {
  std::vector<TargetLimits> targets;
  double seconds = 0.0;
  /// The deadline (options.verify.deadline) passed: bounds stopped early are
  /// proved but weaker, controllers not certified in time are missing.
  bool timed_out = false;
};

/// Per target (default: the config's).
LimitsReport limits(const Config& config, const std::vector<double>& targets, const LimitsOptions& options = {});

/// {"targets": [{"target", "width_lower_bound", "width_upper_bound", "radius_lower_bound",
/// "radius_upper_bound", "goal_set_upper_bound", "steps_width_lower_bound": {"steps", "bound",
/// "from_reach", "seconds"} or null, "steps_radius_lower_bound": the same, "bounds_timed_out", "seconds", ...}], "seconds",
/// "timed_out", "assumptions"}
nlohmann::json to_json(const LimitsReport& report);

}  // namespace ipwalk
