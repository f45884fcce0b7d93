// `ipwalk family`: certified controllers over a range of target speeds, one
// table on a common grid of measured speeds, and the proved switching matrix:
// steps[i][j] is the worst-case number of steps controller j needs from any
// speed of controller i's goal set into its own goal set, never falling.
//
// How the certificate carries over to the common grid. Member j is designed
// and certified by `design` under D widened by `widening` in push-off and
// step angle (D'): its own table K_j is what family.json holds and what
// `verify_family` re-proves. For the robot's 2-D table, K_j is sampled on the
// union U of every member's nodes; since U holds K_j's own nodes, the
// sampled table R_j has the same real interpolant up to the rounding of its
// node values. ipwalk bounds that rounding with interval arithmetic, adds a
// bound on the rounding of the robot's own double-precision interpolation,
// and requires the sum to be at most `widening`: then every control R_j
// applies under D is one that K_j applies under D', so everything proved of
// K_j under D' (fall-free, goal set, steps) holds for R_j under D.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/design.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {

/// `LO:HI:N`: N >= 2 evenly spaced targets from LO to HI (LO < HI, both in
/// [0, speed_max], N <= 256). InputError naming the text otherwise.
std::vector<double> parse_target_range(const std::string& text, const Config& config);

/// steps[i][j]: worst-case steps from member i's goal set under member j;
/// nullopt = never (some speed of i's goal set is not proved to arrive, or a
/// member has no certificate or goal set). 0 on the diagonal.
using SwitchingMatrix = std::vector<std::vector<std::optional<int>>>;

/// The largest of per-cell step counts `steps` (one per verifier cell) over
/// the cells that meet `from`; nullopt if one of them has none.
std::optional<int> worst_steps_from(const Range& from, const std::vector<CellResult>& cells,
                                    const std::vector<std::optional<int>>& steps);

/// The worst-case steps under the controller that `under` certifies, from
/// every true speed of `from` into its goal set: the largest steps-to-goal of
/// its cells that meet `from`; nullopt if one is not proved to arrive, or
/// `under` is not certified.
std::optional<int> switching_steps(const Range& from, const VerifyReport& under);

/// The matrix of every ordered pair, from the members' certificates.
SwitchingMatrix switching_matrix(const std::vector<VerifyReport>& certificates);

/// The fastest speed change from member `from` to member `to` through
/// intermediate members (run each member for its matrix entry, then switch).
struct SwitchPlan {
  int from = 0, to = 0;
  std::vector<int> route;     ///< from, intermediates..., to
  int steps = 0;              ///< worst-case steps of the whole route
  std::optional<int> direct;  ///< the matrix entry (nullopt = never)
};

/// Shortest routes over the matrix (Floyd-Warshall); only the pairs where a
/// route through intermediates beats switching directly.
std::vector<SwitchPlan> switch_plans(const SwitchingMatrix& steps);

/// A proved bound on |value - K(speed)| for K's real-valued interpolant.
double sampling_error(const ControllerTable& table, double speed, const Control<double>& value);
/// K sampled on `grid` in double, and the largest sampling_error.
std::pair<ControllerTable, double> resample(const ControllerTable& table, const std::vector<double>& grid,
                                            const std::string& source);
/// True if every node of `table` is a speed of `grid` (sorted): then the
/// sampled table and the original interpolate alike between grid speeds.
bool holds_nodes(const std::vector<double>& grid, const ControllerTable& table);

struct FamilyOptions {
  DesignOptions design;    ///< for every member (the proved width bound is off by default)
  double widening = 1e-9;  ///< added to D's push-off and step-angle errors while designing
  FamilyOptions() { design.bound.reset(); }
};

struct FamilyMember {
  DesignedController design;  ///< the member as designed and certified under D' (its own table K_j)
  ControllerTable sampled;    ///< K_j sampled on the family grid (R_j)
};

struct Family {
  Config config;                      ///< as given: the certificates hold under its D
  Disturbance designed_under;         ///< D': D widened
  std::vector<double> speeds;         ///< the common grid U of measured speeds
  std::vector<FamilyMember> members;  ///< ordered by target
  double resampling_error = 0.0;      ///< proved bound on |R_j - K_j| plus the robot's rounding (<= the widening)
  SwitchingMatrix steps;
  std::vector<SwitchPlan> plans;
  double seconds = 0.0;

  /// Every member certified and every entry of the matrix finite.
  bool complete() const;
};

/// Designs the family, one member per target (sorted, distinct).
Family design_family(const Config& config, std::vector<double> targets, const FamilyOptions& options = {});

/// family.json: the config, the grid, every member with its table and
/// certificate, the matrix, the plans and how they were proved.
nlohmann::json to_json(const Family& family);
/// family.csv: `omega,p_0,...,p_{N-1},phi_0,...,phi_{N-1}`, one row per grid speed.
std::string family_to_csv(const Family& family);
/// family-switching.csv: per member its target, goal set, steps into it and its row of the matrix.
std::string switching_to_csv(const Family& family);
/// A dependency-free C99 header: the 2-D tables, targets, goal sets, the
/// matrix (-1 = never) and `<symbol>_control(member, measured, &p, &phi)`.
std::string family_to_c_header(const Family& family, const std::string& symbol);
/// The authors' .mat layout: wMeasured = the grid, one column per target.
MatTables family_to_mat(const Family& family);

/// What an independent re-proof of a family file finds.
struct FamilyCheck {
  std::vector<VerifyReport> certificates;  ///< every column, verified directly under the config's D
  SwitchingMatrix steps;                   ///< recomputed from the claimed goal sets
  std::vector<std::string> problems;       ///< claims the re-proof does not confirm
  bool confirmed() const { return problems.empty(); }
};

/// Re-proves a family file (to_json's format): every member's own table is
/// verified under `config`'s D widened as the file says it was designed
/// (a proof over a larger box is one over D; the file's widening must be
/// non-negative and below 1e-6), its claimed goal set must be proved
/// invariant and its claimed steps no fewer than proved; every matrix entry
/// is recomputed from the claimed goal sets and must be no fewer than proved
/// (a claimed "never" needs no proof); the 2-D table must lie within the
/// claimed resampling error of the members' tables, which must not exceed the
/// widening. InputError (naming `source`) if the file is not a family.
FamilyCheck verify_family(const Config& config, const nlohmann::json& family, const std::string& source,
                          const VerifyOptions& options = {});

}  // namespace ipwalk
