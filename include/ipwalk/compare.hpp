// `ipwalk compare`: the engine's design and the paper's NLP design (and any
// given table) measured on the same scale: the certified verifier and the
// paper's Monte Carlo test.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/markov.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/progress.hpp"
#include "ipwalk/simulate.hpp"
#include "ipwalk/table.hpp"
#include "ipwalk/verify.hpp"

namespace ipwalk {

/// One design method's figures for one target.
struct MethodMeasure {
  std::string method;  ///< "engine", "nlp", or the given table's file name
  bool available = false;  ///< false if the method produced no table
  std::string note;
  bool certified = false;
  double safe_fraction = 0.0, fails_fraction = 0.0, unknown_fraction = 0.0;
  std::optional<Range> goal_set;
  std::optional<int> max_steps_to_goal;
  int mc_falls = 0;
  long long mc_steps = 0;
  double design_seconds = 0.0;
  std::optional<Range> paper_goal_set;  ///< the paper's own (sampling) check of the table
  /// The interval Markov chain's proved bounds (and estimate), a start speed
  /// uniform on [0, speed_max]: expected steps to a fall, and to the goal set.
  std::optional<MarkovBounds> steps_to_fall, steps_to_goal;
};

struct TargetComparison {
  std::string name;
  double target = 0.0;
  std::vector<MethodMeasure> methods;  ///< engine, nlp, then the given table
};

struct CompareOptions {
  SimulateOptions simulate;  ///< the paper's protocol by default (10^3 x 10^3)
  int threads = 0;
  int points = 0;  ///< nodes of the NLP tables (0: the config's table_points)
  int markov_bins = 500;  ///< bins of the Markov chain's bounds (0: no chain)
  /// Seconds in all (0: none). Past it each part stops with "unknown": a
  /// verification not finished is not certified, NLP points not started are
  /// not solved, Monte Carlo runs not started are not run.
  double time_limit = 0.0;
  ProgressReport progress{};  ///< told each part's share done (empty: none)
};

/// Measures a table on the common scale.
MethodMeasure measure(const Config& config, const ControllerTable& table, double target, const std::string& method,
                      double design_seconds, const CompareOptions& options);

/// Compares, per target of the config, the engine, the NLP and optionally a
/// given table (`extra`, one per target in the config's order, e.g. the
/// columns of a .mat file; empty for none).
std::vector<TargetComparison> compare(const Config& config, const CompareOptions& options,
                                      const std::vector<ControllerTable>& extra = {},
                                      const std::string& extra_name = "table");

nlohmann::json to_json(const TargetComparison& c);
/// compare --json: {"config": config_label, "targets": [to_json of each]}.
nlohmann::json to_json(const std::vector<TargetComparison>& comparisons, const std::string& config_label);
/// The side-by-side Markdown table of one target.
std::string to_markdown(const TargetComparison& c);

}  // namespace ipwalk
