// The certified closed-loop verifier (docs/model.md): proves, with outward-
// rounded interval arithmetic, that a controller table is fall-free for every
// true speed of [0, speed_max] and every disturbance of the closed box D,
// including interpolation between table points and clamping at its ends; or
// refutes it with a concrete counterexample that fails in double precision.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/closed_loop.hpp"
#include "ipwalk/interval.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/progress.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

struct VerifyOptions {
  int cells = 1000;               ///< true-speed cells of [0, speed_max]
  int edge_parts = 4;             ///< cells at the goal set's edges are split into this many (1: none) ...
  int edge_rounds = 2;            ///< ... this many times, each around the refined edges
  ClosedLoopOptions closed_loop;  ///< how the table's closed loop is enclosed
  bool search = true;             ///< search unproved cells for counterexamples (else they stay "unknown")
  int samples = 256;              ///< random samples per unproved cell in the counterexample search
  std::uint64_t seed = 1;         ///< counterexample search; cell i uses stream i
  int threads = 0;                ///< 0 = all cores; the result does not depend on it
  /// Seconds (0: none). Past it, the cells not yet enclosed are left unknown
  /// and no more counterexamples are searched: never a wrong answer.
  double time_limit = 0.0;
  /// A deadline shared with a larger job (design's): whichever comes first.
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  ProgressReport progress{};  ///< told each stage's share done (empty: none)
};

enum class CellStatus { safe, fails, unknown };
std::string_view to_string(CellStatus status);

/// A concrete falling step, replayable in double precision:
/// step(speed, push_off, step_angle, leg_length) fails in `mode`, and the
/// applied values are those of the table at `speed_measured` plus errors
/// inside D.
struct Counterexample {
  double speed;           ///< true speed, rad/s
  double speed_measured;  ///< speed + dw
  double push_off;        ///< applied: K(speed_measured).push_off + dp
  double step_angle;      ///< applied: K(speed_measured).step_angle + dphi
  double leg_length;      ///< true: l + dl
  FailureMode mode;
  double margin;          ///< the failing margin, <= 0
};

struct CellResult {
  double lo = 0.0, hi = 0.0;  ///< true-speed cell [lo, hi] (cells at the goal set's edges are finer)
  CellStatus status = CellStatus::unknown;
  /// Enclosure of every next speed of a fall-free step from the cell
  /// (lo > hi: no fall-free step; [0, inf] where an undecided cell was not
  /// enclosed further once undecided; JSON null for both).
  double next_lo = 0.0, next_hi = 0.0;
  /// Paper's eq. 17 proved here: (w_next - w*)^2 < (w - w*)^2 for all steps.
  bool lyapunov_decrease = false;
  std::optional<int> steps_to_goal;  ///< worst-case steps into the goal set
  bool viable = false;
};

struct VerifyReport {
  /// True only if every cell is proved fall-free and the whole range is viable.
  bool certified = false;
  double target = 0.0;
  /// The box D proved over (the speed error widened by the float input's
  /// rounding for a binary32 table: with_input_rounding).
  Disturbance disturbance;
  Arithmetic arithmetic = Arithmetic::binary64;  ///< the table's arithmetic the proof covers
  std::vector<CellResult> cells;
  std::vector<Range> viable_set;       ///< maximal intervals of viable cells
  std::optional<Range> goal_set;       ///< smallest invariant cell interval around the target
  std::optional<int> max_steps_to_goal;  ///< over all cells, if every cell reaches the goal
  std::vector<Counterexample> counterexamples;  ///< one per refuted cell
  /// The paper's notion: hull of the cells where eq. 17 is not proved.
  std::optional<Range> lyapunov_goal_set;
  double safe_fraction = 0.0, fails_fraction = 0.0, unknown_fraction = 0.0;
  double seconds = 0.0;
  bool timed_out = false;  ///< the time limit left some cells unknown
};

/// Certified analysis of one true-speed cell [lo, hi] (no search for
/// counterexamples): ClosedLoop(config, table, options.closed_loop).enclose(lo, hi).
CellEnclosure enclose_cell(const Config& config, const ControllerTable& table, double lo, double hi,
                           const VerifyOptions& options = {});

/// Searches the cell for a failing step: random samples of (speed, D), then a
/// local minimisation (Ceres) of each failure margin. Only returns steps that
/// fail when replayed in double precision.
std::optional<Counterexample> find_counterexample(const Config& config, const ControllerTable& table, double lo,
                                                  double hi, std::uint64_t seed, int samples);

/// Replays a counterexample in double precision: true if the step really
/// fails in its mode and its applied values lie within D of the table.
bool replay_fails(const Config& config, const ControllerTable& table, const Counterexample& c);

/// The config the closed loop of `table` is proved under: `config`, and for
/// a binary32 table (ControllerTable::in_binary32) the speed error dw
/// widened by the rounding of the measured speed to float (2^-24 of
/// speed_max + dw), since the float header's input is that float.
Config with_input_rounding(const Config& config, const ControllerTable& table);

/// The certificate of `table` (interpolated and clamped as the robot does, in
/// the table's arithmetic: double, or float for a binary32 table) over D.
VerifyReport verify(const Config& config, const ControllerTable& table, double target,
                    const VerifyOptions& options = {});

/// Whether every true speed of [0, speed_max] is proved to step fall-free
/// into [0, speed_max] under the config's D (so that [0, speed_max] is
/// viable): the verifier's uniform cells (options.cells, default the
/// config's) and closed loop, one thread, stopping at the first cell not
/// proved. A true answer is what VerifyReport::certified says of the
/// viable set; false may also mean "not proved" (its refined cells at the
/// goal's edges are not tried).
bool proved_fall_free(const Config& config, const ControllerTable& table, const VerifyOptions& options = {});

/// A margin beyond D: the largest scale S in [1, scale_max] found by
/// bisection (`halvings` of the bracket) at which `table` is still
/// proved_fall_free under S x D. The scale `first` is tried first (the
/// design's safe scale: when it holds, the answer is at least it). The
/// table is proved so at the scale returned; 0 if not even at S = 1.
double fall_free_scale(const Config& config, const ControllerTable& table, const VerifyOptions& options = {},
                       double scale_max = 2.0, int halvings = 5, double first = 1.0);

nlohmann::json to_json(const VerifyReport& report);

}  // namespace ipwalk
