// `ipwalk design`: per target, the width-steps front of the design engine,
// the table of the chosen point and its certificate from the verifier. What
// leaves design() is certified, or says which target could not be and why.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/bounds.hpp"
#include "ipwalk/front.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/simulate.hpp"
#include "ipwalk/table.hpp"
#include "ipwalk/verify.hpp"

namespace ipwalk {

struct DesignOptions {
  /// What "smallest goal set" means: the radius about the target (the
  /// largest distance from the target to the goal's edges, so that the
  /// target sits near the middle; ties broken by width), or the width.
  GoalMeasure objective = GoalMeasure::radius;
  /// The exported point of the front: the smallest goal set that every
  /// speed enters within this many worst-case steps; nullopt: the smallest
  /// with any finite number.
  std::optional<int> max_steps = 3;
  std::optional<int> max_nodes;  ///< default: the config's engine.max_nodes
  /// Bounds on the table's slopes per rad/s of measured speed (none: free);
  /// a table that breaks them is never exported.
  SlopeLimits max_slope;
  /// Goal sizes of the front (in `objective`), relative to the smallest invariant goal: (1 + r) times it.
  std::vector<double> excesses = {0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5};
  int attempts = 5;   ///< widenings of the goal when the certificate falls short of the design
  bool certify_front = false;  ///< also build and certify a table for every point of the front
  /// The proved lower bound on the goal width reported beside each design
  /// (nullopt: none); coarser than `ipwalk limits` uses, to keep design fast.
  std::optional<BoundOptions> bound = BoundOptions{2e-3, 12, 1, 400000};
  /// Also prove, per certified controller, the width bound of goal sets
  /// entered within its certified worst-case steps (steps_width_lower_bound,
  /// with `bound`'s options; 1-11 s a target).
  bool steps_bound = false;
  /// Also prove, per certified controller, the radius bound of goal sets
  /// entered within its certified worst-case steps (steps_radius_bound,
  /// with `bound`'s options; 0.1-1.5 s a target).
  bool steps_radius_bound = true;
  /// The speed each certified controller walks at (DesignedController::
  /// steady): a Monte Carlo of this many runs of `steady_steps` steps, from
  /// step 100 on (0 runs: none).
  int steady_runs = 200, steady_steps = 1000;
  /// Also certify each certified table as a `float` robot evaluates it
  /// (ControllerTable::in_binary32: DesignedController::float_certificate).
  bool float_table = true;
  /// A margin beyond D: every command is chosen to keep [0, speed_max]
  /// invariant under S x D as well (DesignMargins::safe_scale), and the
  /// table is proved fall-free there; its goal set and worst-case steps are
  /// those proved under D. A number is that S (1: no margin); nullopt (the
  /// default, `--safe-scale auto`) takes per target the largest S of
  /// `safe_scales` whose certified goal set costs at most `safe_scale_cost`
  /// (relative, in `objective`) over the design without margin, in no more
  /// worst-case steps. Where no controller keeps a margin, the target is
  /// designed without it; where the proof at S x D falls short of S, the
  /// proved scale is reported (DesignedController::note says either).
  std::optional<double> safe_scale;
  std::vector<double> safe_scales = {1.5, 1.3, 1.2, 1.1};
  double safe_scale_cost = 0.10;
  /// Also find, per certified controller, the largest scale of D at which its
  /// table is still proved fall-free (fall_free_scale, up to this; 0: not).
  double fall_free_scale_max = 2.0;
  int threads = 0;    ///< 0 = all cores; the result does not depend on it
  VerifyOptions verify;  ///< cells default to config.verify_cells
  /// Seconds in all (0: none). Past it no certificate is finished: the
  /// controllers not yet certified are not (never a certificate by default).
  double time_limit = 0.0;
};

/// One point of the front: a goal interval and the worst-case steps into it,
/// as the design engine finds them; with DesignOptions::certify_front, also
/// what the verifier proves of the table built for it.
struct FrontPoint {
  int max_steps = 0;
  Range goal_set{};
  double width = 0.0;
  double radius = 0.0;  ///< the largest distance from the target to an edge of goal_set
  bool certified = false;                  ///< a table for this point was built and certified
  std::optional<Range> certified_goal_set;
  std::optional<int> certified_max_steps;  ///< none: some speed is not proved to arrive
};

/// One designed controller, with its certificate.
struct DesignedController {
  std::string name;  ///< "<config name>-w<target>" (3 digits, more if needed to tell targets apart), the file stem
  double target = 0.0;
  std::optional<int> max_steps;          ///< what was asked
  std::optional<ControllerTable> table;  ///< none if the engine found no goal set at all
  VerifyReport certificate;
  Range designed_goal{};                 ///< the goal the table was built for
  int designed_steps = 0;                ///< the design engine's steps into it
  std::optional<Range> narrowest;        ///< the design engine's narrowest invariant goal
  std::vector<FrontPoint> front;         ///< the design engine's front (steps ascending)
  std::optional<GoalBound> width_bound;  ///< proved: no goal set of any static feedback is narrower
  std::optional<GoalBound> radius_bound;  ///< proved: none has a smaller radius about the target
  /// Proved (DesignOptions::steps_bound): none is narrower that every speed
  /// enters within the certified worst-case steps.
  std::optional<StepsBound> steps_bound;
  /// Proved (DesignOptions::steps_radius_bound): none has a smaller radius
  /// that every speed enters within the certified worst-case steps.
  std::optional<StepsBound> steps_radius_bound;
  std::optional<SteadySpeed> steady;     ///< the speed it walks at (Monte Carlo), if certified
  /// With DesignOptions::float_table: the table rounded to float and its own
  /// certificate in binary32 (the float header's).
  std::optional<ControllerTable> float_table;
  std::optional<VerifyReport> float_certificate;
  /// The float table proved fall-free and viable under this many times D
  /// (safe_scale where it holds there; none if its certificate failed).
  std::optional<double> float_fall_free_scale;
  /// The safe scale the table was designed for (DesignOptions::safe_scale
  /// or the one auto chose; 1 where none could be kept).
  double safe_scale = 1.0;
  /// Proved fall-free and viable under this many times D (fall_free_scale,
  /// at least safe_scale when that is proved); none if not asked or not
  /// certified.
  std::optional<double> fall_free_scale;
  int attempts = 0;                      ///< tables built before this one was kept
  std::string note;                      ///< why it is not certified, or falls short of what was asked
  bool timed_out = false;                ///< the time limit stopped the design or its certificate: unknown
  double seconds = 0.0;

  bool certified() const { return table && certificate.certified && certificate.max_steps_to_goal.has_value(); }
};

struct DesignReport {
  std::vector<DesignedController> controllers;
  double seconds = 0.0;
};

/// Progress messages for long runs (the CLI prints them on a terminal).
using Progress = std::function<void(const std::string&)>;

/// Designs one controller per target (default: the config's).
DesignReport design(const Config& config, const std::vector<double>& targets, const DesignOptions& options = {},
                    const Progress& progress = {});

/// How finely the design engine works and what it keeps in reserve.
struct EngineResolution {
  int measured_pieces;  ///< measured-speed pieces per dw
  double slack_share;   ///< push-off slack and heel-strike margin, as a share of dp
};
/// The config's own resolution (`ipwalk design`).
EngineResolution design_resolution(const Config& config);
/// Four times finer, a third of the slack (`ipwalk limits`).
EngineResolution fine_resolution(const Config& config);

/// The design engine for a config at a resolution (its margins and grid),
/// keeping [0, speed_max] invariant under safe_scale x D too.
WindowModel design_model(const Config& config, const EngineResolution& resolution, double safe_scale = 1.0);
FrontOptions design_front_options(const Config& config, const EngineResolution& resolution, const VerifyOptions& verify);

/// The table the design engine builds for one goal interval, and its
/// certificate. With `arrive`, the level sets must reach all of [0,
/// speed_max] (else no table); without, a first ring on each side of the goal
/// suffices, and speeds beyond the levels grown only need a fall-free step
/// inside [0, speed_max].
/// With `slopes`, a table that breaks them is not kept (no table, a note).
DesignedController certify_goal(const Config& config, const WindowModel& model, const FrontOptions& front,
                                double target, const Range& goal, bool arrive, int max_nodes,
                                const VerifyOptions& verify, const SlopeLimits& slopes = {});

/// The exported JSON of one controller: the table, the config values, the
/// disturbance bounds, its certificate (goal set, viable set, worst-case
/// steps per node) and the front.
nlohmann::json to_json(const DesignedController& controller, const Config& config);

/// The short per-controller entry of report.json.
nlohmann::json summary_json(const DesignedController& controller);

/// report.json: {"config": config_label, "controllers": [summary_json of each], "seconds"}.
nlohmann::json to_json(const DesignReport& report, const std::string& config_label);

/// The targets asked for (the config's when none), each checked to lie in
/// [0, speed_max]; InputError naming `command` otherwise.
std::vector<double> checked_targets(const Config& config, const std::vector<double>& targets, const std::string& command);

/// A file-name-safe symbol for a controller name (letters, digits, '_').
std::string c_symbol(const std::string& name);

}  // namespace ipwalk
