// Internal: the interval Markov chain of markov.hpp, between its construction
// (src/markov_chain.cpp) and its solution (src/markov_solve.cpp).
#pragma once

#include <limits>
#include <optional>
#include <vector>

#include <Eigen/SparseCore>

#include "ipwalk/markov.hpp"

namespace ipwalk::detail {

/// A share of a row's probability mass (a lower bound on it) whose next state
/// is one of the states lo..hi: bins 0..N-1, exit N, fall N+1 (fall only
/// alone, lo = hi = N+1).
struct ChainItem {
  double mass;
  int lo, hi;
};

/// One bin's outgoing mass. `deficit` >= 0 is the mass the rounded-down item
/// masses leave over; it lies in one of the items' outcome sets (the solver
/// gives it to the worst item).
struct ChainRow {
  std::vector<ChainItem> items;
  double deficit = 0.0;
};

/// The chain of one distribution stratum (one leg-length stratum under
/// `paper`, everything under `uniform`). Pessimistic rows count undecided
/// sub-boxes as falls, optimistic rows as landing in their range: any value
/// function for which falling is the extreme (0 more steps, or certain fall)
/// is bounded by the worst case of one and the best case of the other.
struct IntervalChain {
  int bins = 0;
  std::vector<double> edges;  ///< bins + 1 bin edges, rad/s
  std::vector<ChainRow> pessimistic, optimistic;
  /// Midpoint chain: bins x (bins + 2) probabilities (columns: bins, exit, fall).
  Eigen::SparseMatrix<double, Eigen::RowMajor> estimate;
  bool complete = true;  ///< false: the deadline passed before every bin was built
  int exit_state() const { return bins; }
  int fall_state() const { return bins + 1; }
};

/// A bin the verifier proved fall-free, with the next speeds it encloses.
struct ProvedBin {
  bool fall_free = false;
  double next_lo = 0.0, next_hi = std::numeric_limits<double>::infinity();
};

/// Per bin of `options.bins`: fall_free where the verifier's closed-loop
/// enclosure (closed_loop.hpp) proves every step from the bin over all of D
/// fall-free, or with the leg-length errors of `stratum_leg` only (a
/// narrower box, so more bins proved). `config` is scaled. Past `deadline`
/// (if given) bins are left unproved.
std::vector<ProvedBin> proved_fall_free(const Config& config, const ControllerTable& table, const MarkovOptions& options,
                                        const Deadline* deadline = nullptr,
                                        const std::optional<Interval>& stratum_leg = std::nullopt);

/// The `pieces` leg-length strata of equal probability: dl's pieces (the
/// point 0 where dl is 0).
std::vector<Interval> leg_strata(const Disturbance& disturbance, int pieces);

/// The chain of the leg-length stratum `stratum_leg` (under `paper`; under
/// `uniform` it is ignored and dl is random in `leg_pieces` pieces).
/// `config` is scaled; `proved` from proved_fall_free (empty: computed
/// here, for the stratum's leg-length errors under `paper`). Past `deadline` (if given) bins are left out and the chain is not
/// `complete`; each bin done is told to `progress`.
IntervalChain build_chain(const Config& config, const ControllerTable& table, const MarkovOptions& options,
                          const Interval& stratum_leg, std::vector<ProvedBin> proved = {},
                          const Deadline* deadline = nullptr, StageProgress* progress = nullptr);

enum class Sense { min, max };

/// Values fixed at absorbing states: value[s] for s with absorbing[s].
struct Absorbing {
  std::vector<char> absorbing;  ///< size bins + 2
  std::vector<double> value;    ///< size bins + 2; +inf allowed (only for Sense::max)
};

/// `steps` rounds of V <- ext over the row's mixtures of V (absorbing states
/// keep their values), from V = the absorbing values and 0 elsewhere: for a
/// fall indicator, the extreme probability of falling within `steps` steps.
/// Rounded outward (down for min, up for max).
std::vector<double> iterate_horizon(const std::vector<ChainRow>& rows, const Absorbing& a, Sense sense, int steps);

/// Extreme expected number of steps to absorption (each step counts 1,
/// absorbing values added): a proved lower bound for min, upper for max
/// (+inf where infinite or not proved finite). Policy iteration with UMFPACK,
/// then checked as a sub- / super-solution with outward rounding.
std::vector<double> expected_steps(const std::vector<ChainRow>& rows, const Absorbing& a, Sense sense);

/// The same on the point chain: (I - Q) t = 1 restricted to the bins that are
/// not absorbing, with UMFPACK; +inf where absorption is not certain.
std::vector<double> expected_steps_point(const Eigen::SparseMatrix<double, Eigen::RowMajor>& p,
                                         const std::vector<char>& absorbing);
/// P(absorbed in `target` states within `steps` steps) on the point chain.
std::vector<double> horizon_point(const Eigen::SparseMatrix<double, Eigen::RowMajor>& p,
                                  const std::vector<double>& target_value, int steps);

}  // namespace ipwalk::detail
