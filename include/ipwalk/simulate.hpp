// The closed loop "true speed w, measured w + dw, controls K(w + dw) plus
// actuation errors, leg length l + dl" and the paper's Monte Carlo test
// (docs/model.md, last paragraph).
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include <nlohmann/json.hpp>

#include "ipwalk/model.hpp"
#include "ipwalk/progress.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// One draw of the four errors of D.
template <typename T>
struct DisturbanceSample {
  T leg_length;  ///< dl, m
  T push_off;    ///< dp, kg m/s
  T step_angle;  ///< dphi, rad
  T speed;       ///< dw, rad/s
};

/// Applied inputs of one closed-loop step.
template <typename T>
struct AppliedStep {
  T speed_measured;
  T push_off;    ///< K(speed_measured).push_off + dp
  T step_angle;  ///< K(speed_measured).step_angle + dphi
  T leg_length;  ///< l + dl
};

/// The speed the controller reads (eq. 10).
template <typename T>
T measured_speed(const T& speed, const DisturbanceSample<T>& d) {
  return speed + d.speed;  // eq. 10
}

/// The applied inputs from the controls u the table gives at `measured`.
template <typename T>
AppliedStep<T> applied_inputs(const T& measured, const Control<T>& u, const Walker& walker,
                              const DisturbanceSample<T>& d) {
  return {measured, u.push_off + d.push_off, u.step_angle + d.step_angle,  // eqs. 8, 9
          walker.leg_length + d.leg_length};                               // eq. 7
}

template <typename T>
AppliedStep<T> applied_inputs(const ControllerTable& table, const Walker& walker, const T& speed,
                              const DisturbanceSample<T>& d) {
  const T measured = measured_speed(speed, d);
  return applied_inputs(measured, table.at(measured), walker, d);
}

/// One closed-loop step: the same templated step map, fed by the table.
template <typename T>
Step<T> closed_loop_step(const ControllerTable& table, const Walker& walker, const T& speed,
                         const DisturbanceSample<T>& d) {
  const AppliedStep<T> a = applied_inputs(table, walker, speed, d);
  return step(speed, a.push_off, a.step_angle, a.leg_length, walker);
}

struct SimulateOptions {
  static constexpr int kMaxRuns = 10000000;    ///< bound of runs (memory: one result per run)
  static constexpr int kMaxSteps = 100000000;  ///< bound of steps
  int runs = 1000;          ///< independent simulations
  int steps = 1000;         ///< steps per simulation
  std::uint64_t seed = 1;   ///< master seed; run r uses its own stream
  int threads = 0;          ///< 0 = all cores; the result does not depend on it
  /// Runs 8 at a time on the vector path where the CPU has AVX2 (the same
  /// closed loop and random numbers; cos and sin may differ from the C
  /// library's by an ulp); false: the scalar reference path.
  bool vectorise = true;
  /// Seconds (0: none). Runs not started by then are not run: the report
  /// covers the runs done (and says it timed out).
  double time_limit = 0.0;
  ProgressReport progress{};  ///< told the share of runs done (empty: none)
  /// Also measure the speed walked at (SteadySpeed) over the steps from
  /// this one on, when the runs are longer; nullopt: not.
  std::optional<int> steady_from = 100;
};

/// The speed a controller walks at: the distribution of the true mid-stance
/// speed over the steps from `from_step` on, in the paper's Monte Carlo
/// (the same runs and random numbers as simulate(), on its scalar path).
struct SteadySpeed {
  long long samples = 0;   ///< steps tallied (runs that fall stop adding)
  double mean = 0.0;       ///< rad/s
  double p05 = 0.0, p95 = 0.0;  ///< 5 % and 95 % quantiles, rad/s (to speed_max / 4096)
  int runs = 0, steps = 0, from_step = 0, falls = 0;
};

struct SimulationReport {
  int runs = 0;
  long long steps = 0;  ///< total simulated steps (a run stops at its fall)
  int falls = 0;
  std::array<int, kFailureModeCount> falls_by_mode{};
  std::optional<std::array<double, 2>> final_speed;  ///< [lo, hi] over surviving runs
  double seconds = 0.0;
  double steps_per_second = 0.0;
  bool timed_out = false;  ///< the time limit left runs undone: `runs` counts those done
  std::optional<SteadySpeed> steady;  ///< with options.steady_from, all runs done
};

/// The paper's protocol: start speed uniform over [0, speed_max], dl drawn
/// once per run, dp, dphi, dw drawn uniformly every step. Every random number
/// is a hash of (seed, run, step), so the result depends on the seed alone,
/// not on the thread count.
SimulationReport simulate(const Config& config, const ControllerTable& table, const SimulateOptions& options);

/// {"runs", "steps", "falls", "falls_by_mode": {mode: count}, "final_speed": [lo, hi] or null, "seconds",
/// "steps_per_second", "steady_speed": to_json(steady) if any}
nlohmann::json to_json(const SimulationReport& report);

/// Throws InputError if from_step is not in [0, options.steps).
SteadySpeed steady_speed(const Config& config, const ControllerTable& table, const SimulateOptions& options,
                         int from_step);

/// {"method": "Monte Carlo ...", "runs", "steps", "from_step", "samples", "mean", "p05", "p95", "falls"}
nlohmann::json to_json(const SteadySpeed& s);

}  // namespace ipwalk
