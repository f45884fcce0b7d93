// Proved fall-rate bounds from an interval Markov chain over true-speed bins
// (issue 10). The true speed w in [0, speed_max] is cut into N bins; for each
// bin the closed loop (the table's command at the measured speed w + dw, the
// actuation errors, the true leg length) is enclosed over sub-boxes of the
// bin and the disturbances, with the same templated step map as the verifier
// (model.hpp) on outward-rounded intervals. Each sub-box is classified as
// surely falling, fall-free with its next speeds in bins k..m (or above
// speed_max: the absorbing state "exit"), or undecided, and carries its exact
// probability mass (a product of box widths over the half-widths of D). The
// push-off error dp is not boxed blindly: every failure mode and every
// landing speed is a threshold on the applied push-off (model.hpp, "the step
// solved for the push-off"), so the dp axis of a box is cut at those
// thresholds and at an even grid. Undecided boxes are halved (measured-speed
// error, angle error, and under `uniform` the leg length) up to a depth; the
// measured-speed error also where the table's command moves across a box by
// more than half the actuation errors. A bin the verifier's ClosedLoop proves
// fall-free over all of D has no falling sub-box.
//
// What is proved: for every true speed in a bin, every distribution of the
// next state is a mixture of the sub-boxes' outcome sets with those masses;
// the bounds below hold for any choice nature makes inside them (interval
// iteration on this abstraction, as IMPaCT / IntervalMDP.jl do, but keeping
// each sub-box's range instead of per-entry intervals, which would let the
// adversary move mass across the whole next-speed support).
//
// Distributions. `uniform`: the four errors uniform on D (scaled by S), drawn
// every step. `paper`: ipwalk simulate's protocol: dl drawn once per run,
// the other three every step. The process is then a mixture over dl: the leg-
// length range is cut into `leg_pieces` strata of equal probability; within a
// stratum dl is treated as unknown and fixed-or-varying (the chain's boxes
// take the whole stratum, no mass is spread over it), which bounds every
// fixed dl in it; the answers are the average over the strata, each with
// its probability (1 / leg_pieces at first; a stratum split in two halves of
// its dl while refine_ratio asks, each half with half of it, enclosed as an
// interval). simulate draws dp, dphi, dw from a
// 2^21-level grid, not a continuum: a difference below 1e-6 in probability
// per step, stated, not bounded.
//
// The answers. T = number of steps up to and including the falling one.
//  - steps_to_fall: E[T] per start bin; lower bound by policy iteration on
//    the minimising adversary, checked as a sub-solution (L <= 1 + min P L,
//    outward rounding) before it is reported; upper bound likewise as a super-
//    solution; infinite (JSON null) where the chain proves it or where no
//    finite super-solution was found (then "unbounded" is only what is proved).
//    Exit counts as an immediate fall in the lower bound, as never falling in
//    the upper.
//  - fall_within_horizon: P(T <= horizon) per bin, by `horizon` steps of
//    interval iteration (each a sparse pass over the rows).
//  - steps_to_goal: expected steps until the speed is in the goal set or the
//    walker falls (a fall ends the count), goal set from `verify` at S = 1.
//  - fall_per_step_steady: falls per step in the long run of a walker that is
//    restarted after each fall at a uniform speed (and, under `paper`, a new
//    dl): 1 / E[T] by the renewal theorem, for the uniform start.
//  - the estimates: the same questions on the midpoint chain (each sub-box's
//    mass to the bin of its next-speed midpoint, undecided boxes evaluated at
//    their centre in double precision; exit counted as a fall), solved with
//    UMFPACK, then clamped into the proved bounds. Not a proof.
// Summaries are for a start speed uniform on [0, speed_max], as simulate.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/interval.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/progress.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

enum class MarkovDistribution { paper, uniform };
/// How a bin's transitions are bounded: `linear` (default) bounds the law of
/// the next speed and of each failure margin between two sums of uniform
/// variables from a mean-value linearisation over each sub-box
/// (detail/markov_linear.hpp); `boxes` gives each sub-box's whole mass to
/// its next-speed range (the method before, kept for comparison).
enum class MarkovTransitions { linear, boxes };
std::string_view to_string(MarkovTransitions t);
/// Throws InputError naming `--transitions` and the value for an unknown name.
MarkovTransitions markov_transitions_from_string(std::string_view name);
std::string_view to_string(MarkovDistribution d);
/// Throws InputError naming `--distribution` and the value for an unknown name.
MarkovDistribution markov_distribution_from_string(std::string_view name);

struct MarkovOptions {
  int bins = 2000;                 ///< true-speed bins over [0, speed_max], at most kMaxBins
  double scale = 1.0;              ///< every half-width of D multiplied by this (> 0)
  MarkovDistribution distribution = MarkovDistribution::paper;
  MarkovTransitions transitions = MarkovTransitions::linear;
  int linear_speed_pieces = 8;     ///< linear: pieces of dw per bin, each halved up to 3 times where the command moves (at most kMaxLinearPieces)
  int linear_angle_pieces = 6;     ///< linear: pieces of the angle error dphi
  int linear_push_pieces = 1;      ///< linear: pieces of the push-off error dp
  int speed_error_pieces = 8;      ///< pieces of the measurement error dw per bin (halved where the command moves)
  int angle_error_pieces = 6;      ///< pieces of the angle error dphi
  int leg_pieces = 6;              ///< dl: strata (paper) or per-step pieces (uniform)
  /// paper: while the bounds on the mean steps to a fall are finite and
  /// further apart than this factor, the stratum that widens them most is
  /// split in two (its dl halved), up to max_leg_pieces strata (0: never).
  double refine_ratio = 8.0;
  int max_leg_pieces = 24;
  int push_error_pieces = 12;      ///< grid of the push-off error dp (plus the fall thresholds)
  int refine_depth = 3;            ///< halvings of a sub-box whose fall status stays undecided
  int horizon = 1000;              ///< steps of fall_within_horizon
  std::optional<Range> goal_set;   ///< the goal set of steps_to_goal; if unset and `target` is set:
  std::optional<double> target;    ///< ... verify's goal set of the table at S = 1 for this target
  int threads = 0;                 ///< 0 = all cores; the result does not depend on it
  /// Seconds (0: none). Past it the chain is left unfinished and every bound
  /// is reported unknown: [0, inf] steps, [0, 1] probabilities; past it while
  /// strata are being split, the strata done so far are reported.
  double time_limit = 0.0;
  ProgressReport progress{};         ///< told each stage's share done (empty: none)
  static constexpr int kMaxBins = 100000;
  static constexpr int kMaxLinearPieces = 64;
};

/// Throws InputError naming the option and its value (bins <= 0 or > kMaxBins,
/// scale <= 0 or not finite, piece counts < 1, horizon < 1).
void check(const MarkovOptions& options);

/// A proved lower bound, an estimate and a proved upper bound; +infinity for
/// an infinite (or unbounded) expectation.
struct MarkovBounds {
  double lower = 0.0, estimate = 0.0, upper = 0.0;
};

struct MarkovReport {
  int bins = 0;
  double scale = 1.0;
  MarkovDistribution distribution = MarkovDistribution::paper;
  int horizon = 1000;
  std::vector<double> speeds;  ///< bin centres, rad/s
  std::vector<MarkovBounds> steps_to_fall, steps_to_goal, fall_within_horizon;  ///< per bin
  MarkovBounds mean_steps_to_fall, mean_steps_to_goal, fall_within_horizon_mean, fall_per_step_steady;
  std::optional<Range> goal_set;
  int leg_strata = 1;  ///< the leg-length strata the answers average (paper, after refine_ratio's splits)
  bool splitting_cut_short = false;  ///< the time limit stopped the splitting (the bounds hold, wider than asked)
  double chain_seconds = 0.0, solve_seconds = 0.0, seconds = 0.0;
  bool timed_out = false;  ///< the time limit left the chain unfinished: every bound unknown
};

MarkovReport markov(const Config& config, const ControllerTable& table, const MarkovOptions& options = {});

/// {"lower", "estimate", "upper"}, null for infinity.
nlohmann::json to_json(const MarkovBounds& bounds);
/// The "summary" object of the three uniform-start figures.
nlohmann::json summary_json(const MarkovBounds& mean_steps_to_fall, const MarkovBounds& fall_within_1000_steps,
                            const MarkovBounds& fall_per_step_steady);

/// The JSON: {"bins", "scale", "distribution", "speeds", "steps_to_fall",
/// "steps_to_goal", "summary", "seconds"}; null for infinity.
nlohmann::json to_json(const MarkovReport& report);

/// The disturbance errors of one step as a box: dl, dp, dphi, dw.
struct DisturbanceBox {
  Interval leg_length{0.0}, push_off{0.0}, step_angle{0.0}, speed{0.0};
};

/// Certified enclosure of every closed-loop step from true speeds `speed`
/// (lower >= 0) under every error of `box` (a sub-box of D or any box): the
/// table's command at every measured speed in speed + box.speed (its hull,
/// which holds the double-precision interpolation), the actuation errors, the
/// true leg length. Where the applied angle lies in (0, 45 deg): exact
/// corners in true speed and applied push-off (monotone there), and in the
/// angle and leg length the corner each quantity's interval slope picks; the
/// heel_strike, flight_late and fall_back margins are then given as the
/// applied push-off's distance to the mode's threshold (kg m/s, same sign as
/// the margin, which is all a classification uses). Elsewhere the natural
/// interval extension of the whole step.
StepEnclosure enclose_closed_loop(const Config& config, const ControllerTable& table, const Interval& speed,
                                  const DisturbanceBox& box);

}  // namespace ipwalk
