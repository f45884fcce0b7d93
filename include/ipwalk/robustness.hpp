// ipwalk robustness (issue 10): the interval Markov chain's answers against
// the scale S of the disturbance box for one or more tables, and per target
// the largest S at which `design` still certifies a controller (bisection).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/markov.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// "LO:HI:N": N evenly spaced scales from LO to HI (N >= 1, 0 < LO <= HI);
/// InputError naming `--scales` and the text otherwise.
std::vector<double> parse_scales(const std::string& text);

struct RobustnessOptions {
  std::vector<double> scales = {1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0,
                                2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0};
  MarkovOptions markov;            ///< every point's chain (its scale is overwritten)
  std::vector<double> targets;     ///< largest certified scale per target (empty: none)
  double scale_max = 4.0;          ///< bisection over [0, scale_max]
  int bisection_steps = 8;         ///< halvings of the bracket
  /// Seconds in all (0: none). Past it a chain not finished has unknown
  /// bounds and a target not yet bisected an unknown scale (NaN).
  double time_limit = 0.0;
  ProgressReport progress{};         ///< told the share of points and targets done (empty: none)
};

struct RobustnessPoint {
  double scale = 1.0;
  MarkovBounds mean_steps_to_fall, fall_within_1000_steps, fall_per_step_steady;
};

struct RobustnessCurve {
  std::string table;
  std::vector<RobustnessPoint> points;
};

/// The largest scale found at which design certifies a controller for the
/// target (any finite worst-case step count), and that controller; scale 0
/// and no table where none was certified; NaN where the time limit came first.
struct CertifiedScale {
  double target = 0.0;
  double scale = 0.0;
  std::optional<ControllerTable> table;
};

struct RobustnessReport {
  std::vector<RobustnessCurve> tables;
  std::vector<CertifiedScale> largest_certified_scale;
  double seconds = 0.0;
};

CertifiedScale largest_certified_scale(const Config& config, double target, double scale_max, int steps);

RobustnessReport robustness(const Config& config, const std::vector<std::pair<std::string, ControllerTable>>& tables,
                            const RobustnessOptions& options);

/// {"tables": [{"table", "points": [{"scale", "summary"}]}],
///  "largest_certified_scale": [{"target", "scale"}], "seconds"}.
nlohmann::json to_json(const RobustnessReport& report);

}  // namespace ipwalk
