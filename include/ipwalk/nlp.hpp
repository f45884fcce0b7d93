// The paper's controller design (docs/model.md) as a faithful baseline: one
// nonlinear program per table speed, solved with Ipopt, with exact first and
// second derivatives from (nested) ceres::Jet through the same templated step
// map; and the paper's own (sampling) verification of a table.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/model.hpp"
#include "ipwalk/progress.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// The 17 simulated steps of one NLP: the nominal one and the 16 corners of
/// D_max, as signs (dl, dp, dphi, dw) in {-1, 0, +1}.
std::vector<std::array<int, 4>> nlp_steps();

/// The 7 constraints of one simulated step at its local variables
/// (phi, p, w_minus, w_plus, w_next): 3 dynamics equalities (= 0, squared
/// form) and the 4 no-fall margins (>= 0). `sign` picks the corner of D_max.
std::array<double, 7> step_constraint_values(const Config& config, double speed, const std::array<int, 4>& sign,
                                             const std::array<double, 5>& local);
/// Their Jacobian (7 x 5), exactly as handed to Ipopt (ceres::Jet).
std::array<std::array<double, 5>, 7> step_constraint_jacobian(const Config& config, double speed,
                                                              const std::array<int, 4>& sign,
                                                              const std::array<double, 5>& local);

/// The multiplier-weighted sum of their Hessians (5 x 5), as handed to Ipopt
/// (nested ceres::Jet: exact second derivatives of the same templates).
std::array<std::array<double, 5>, 5> step_constraint_hessian(const Config& config, double speed,
                                                             const std::array<int, 4>& sign,
                                                             const std::array<double, 5>& local,
                                                             const std::array<double, 7>& multipliers);

struct NlpOptions {
  double tolerance = 1e-6;      ///< Ipopt tol and constr_viol_tol (the paper's 1e-6)
  /// Worker processes for the grid points (0 = one per core). Processes, not
  /// threads: the MUMPS solver inside Debian's Ipopt is not thread-safe. The
  /// result does not depend on the count.
  int processes = 0;
  int max_iterations = 500;
  /// Regularisation targets of the start problem, as fractions of
  /// (step_angle_max, push_off_max): the first, then restarts.
  std::vector<std::array<double, 2>> starts = {{0.5, 0.5}, {0.25, 0.25}, {0.75, 0.75}, {0.75, 0.25}, {0.25, 0.75},
                                               {0.5, 0.1}, {0.5, 0.9}};
  /// Seconds for a table (0: none). Points not started by then are not
  /// solved (status "time limit").
  double time_limit = 0.0;
  ProgressReport progress{};  ///< told the share of a table's points solved (empty: none)
};

/// Result of one grid point.
struct NlpPoint {
  double speed = 0.0;     ///< table speed w0, rad/s
  Control<double> control{0.0, 0.0};
  bool solved = false;    ///< Ipopt reported success
  std::string status;     ///< Ipopt's return status of the final attempt
  double objective = 0.0; ///< eq. 16 at the solution
  int attempts = 0;       ///< 1 = first start, more = restarts
  int iterations = 0;     ///< Ipopt iterations, both stages of every attempt
  double seconds = 0.0;
};

/// Solves the paper's NLP at measured speed `speed` for `target`.
NlpPoint solve_point(const Config& config, double speed, double target, const NlpOptions& options = {});

/// One NLP table: `points` evenly spaced speeds over [0, speed_max].
struct NlpTable {
  std::string name;
  double target = 0.0;
  std::vector<NlpPoint> points;
  double seconds = 0.0;
  /// The solved points as a controller table (failed points left out, never
  /// filled in); nullopt if fewer than two solved.
  std::optional<ControllerTable> table() const;
};
NlpTable design_nlp(const Config& config, double target, int points, const NlpOptions& options = {});

nlohmann::json to_json(const NlpTable& table);
/// nlp's report.json: {"config": config_label, "controllers": [to_json of each], "seconds": their sum}.
nlohmann::json to_json(const std::vector<NlpTable>& tables, const std::string& config_label);

/// The paper's verification of a table at its grid points (§IV-E): for each
/// table speed, the extreme next speeds over D found by corners, random
/// samples and a local search (a sample of D, not a proof), and the goal set
/// as the hull of the points where the Lyapunov function may not decrease.
struct PaperCheckPoint {
  double speed = 0.0;
  double next_min = 0.0, next_max = 0.0;  ///< over the sampled disturbances
  bool falls = false;                     ///< some sampled disturbance falls
  bool lyapunov_decrease = false;         ///< (w_next - w*)^2 < (w - w*)^2 at every sample
};
struct PaperCheck {
  double target = 0.0;
  std::vector<PaperCheckPoint> points;
  std::optional<std::array<double, 2>> goal_set;  ///< what the paper would report
  bool falls = false;
};
PaperCheck paper_check(const Config& config, const ControllerTable& table, double target, int samples = 2000,
                       std::uint64_t seed = 1);
nlohmann::json to_json(const PaperCheck& check);

}  // namespace ipwalk
