// `ipwalk design`: the engine, Ceres refinement and the certified verifier,
// end to end. What leaves design() is certified, or says which target could
// not be and why.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/engine.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"
#include "ipwalk/verify.hpp"

namespace ipwalk {

struct DesignOptions {
  std::optional<int> points;  ///< even table nodes (default: config.table_points)
  bool refine = true;         ///< Ceres refinement of each node (eq. 16)
  int max_rounds = 4;         ///< node-insertion rounds before giving up on a target
  int max_points = 400;       ///< no more nodes than this per table
  int threads = 0;            ///< 0 = all cores; the result does not depend on it
  VerifyOptions verify;       ///< cells default to config.verify_cells
};

/// One designed controller, with its certificate.
struct DesignedController {
  std::string name;  ///< "<config name>-<target>", the file stem
  double target = 0.0;
  ControllerTable table;
  VerifyReport certificate;
  int even_points = 0;      ///< nodes asked for
  int inserted_points = 0;  ///< nodes added where the controller bends
  int refined_nodes = 0;    ///< nodes whose final control came from Ceres
  std::string note;         ///< why it is not certified (empty when certified)
  double seconds = 0.0;
};

struct DesignReport {
  std::vector<DesignedController> controllers;
  double transition_seconds = 0.0;  ///< the engine's shared transition table
  double seconds = 0.0;             ///< total
};

/// Progress messages for long runs (the CLI prints them on a terminal).
using Progress = std::function<void(const std::string&)>;

/// Designs one certified controller per target (default: the config's).
DesignReport design(const Config& config, const std::vector<double>& targets, const DesignOptions& options = {},
                    const Progress& progress = {});

/// The exported JSON of one controller: the table, the config values, the
/// disturbance bounds, and its certificate (goal set, viable set, worst-case
/// steps per node).
nlohmann::json to_json(const DesignedController& controller, const Config& config);

/// The short per-controller entry of report.json.
nlohmann::json summary_json(const DesignedController& controller);

/// A file-name-safe symbol for a controller name (letters, digits, '_').
std::string c_symbol(const std::string& name);

}  // namespace ipwalk
