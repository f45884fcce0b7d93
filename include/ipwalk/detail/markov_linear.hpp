// Internal: one bin's row of the interval Markov chain from mean-value
// linearisations of the closed-loop step (markov.hpp, transitions `linear`).
//
// For a sub-box X of (true speed w, dl, dp, dphi, dw) with centre c, every
// quantity y of the step (the squared next speed, eq. 3; the four failure
// margins, eqs. 4-6) satisfies y(x) - y(c) in sum_i J_i (x_i - c_i), J_i the
// interval partial derivatives over X (ceres::Jet over Boost intervals, the
// table's slopes by the chain rule through the measured speed, eq. 10). The
// speed w (unknown within its bin) and, under `paper`, dl (fixed per run,
// unknown within its stratum) are adversarial; the other errors are
// independent and uniform. Each random term max_J J (x_i - c_i) is convex in
// x_i, so a uniform variable over its range is stochastically larger than
// it (and the concave min J J (x_i - c_i) larger than that uniform): the
// step's y lies between two shifted sums of uniforms, whose CDFs
// (uniform_sum.hpp) bound P(y < t) from below and above. Unlike a box, whose
// whole mass the adversary may move across its next-speed range, the bounds
// are only as far apart as the derivatives vary across X (second order).
#pragma once

#include <limits>
#include <utility>
#include <vector>

#include "ipwalk/detail/markov_chain.hpp"
#include "ipwalk/interval.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk::detail {

/// One sub-box of a bin. The true speed lies somewhere in `speed`; `push_off`,
/// `step_angle`, `speed_error` are drawn uniformly on their intervals, and
/// `leg` too where `leg_random` (else it is fixed and unknown within it).
/// `share` encloses the box's probability (its random sides over D's).
struct LinearBox {
  Interval speed, leg, push_off, step_angle, speed_error;
  bool leg_random = false;
  Interval share{1.0};
  /// Bounds on the box's fall probability known from elsewhere (the push-off
  /// thresholds of markov_chain.cpp), combined with the linearisation's.
  double fall_at_least = 0.0, fall_at_most = 1.0;
  /// States every landing lies in, known from elsewhere (a box enclosure;
  /// by default all, exit included).
  int landing_lo = 0, landing_hi = std::numeric_limits<int>::max();
};

/// Bounds on one bin's landing law, built up box by box: for each state j
/// (bins 0..N-1 by the next true speed, exit N), a lower and an upper bound
/// on P(no fall and next state <= j). A bound that no box touches is exactly
/// 0 (or 1), so that proved facts (no fall possible, no landing below a
/// speed) survive exactly into the rows.
class LandingBounds {
 public:
  explicit LandingBounds(const std::vector<double>& edges);

  /// Adds a linearised box; false (nothing added) where an enclosure or a
  /// derivative is not finite there. `proved_free`: the verifier proved
  /// every step from the bin fall-free.
  bool add_linear(const Config& config, const ControllerTable& table, const LinearBox& box, bool proved_free);
  /// Adds a classified piece of mass `mass` (an upper bound on it where
  /// `counted` is false: a rounding leftover, in the sums only) that may fall
  /// and / or may land in states lo..hi.
  void add_piece(double mass, bool may_fall, bool may_land, int lo, int hi, bool counted = true);

  /// The rows of the chain: pessimistic (every unproved landing a fall) and
  /// optimistic (each box's undecided share a landing in the box's support),
  /// from the quantiles of the two bounds; and the midpoint row (state,
  /// probability) of the estimate, fall at N + 1.
  struct Rows {
    ChainRow pessimistic, optimistic;
    std::vector<std::pair<int, double>> midpoint;
  };
  Rows rows() const;

  /// The finished bounds (lower, upper) on P(no fall, state <= j), j = 0..N.
  std::pair<std::vector<double>, std::vector<double>> bounds() const;

 private:
  /// A bound accumulated as direct values plus constant runs (difference
  /// arrays), with a count of nonzero contributions per state.
  struct Sum {
    std::vector<double> direct, runs;
    std::vector<int> direct_count, run_count;
    explicit Sum(std::size_t n) : direct(n), runs(n + 1), direct_count(n), run_count(n + 1) {}
    void add_many(std::size_t from, const double* x, std::size_t count);  ///< x[i] to state from + i
    void add_run(std::size_t from, std::size_t to, double x);  ///< states [from, to)
    std::vector<double> finish(double margin) const;           ///< 0 exactly where nothing was added
  };
  double margin() const;
  ChainRow pessimistic(std::vector<double> lower, std::vector<double> upper) const;
  ChainRow optimistic(const ChainRow& pessimistic) const;
  std::vector<std::pair<int, double>> midpoint(const std::vector<double>& lower, const std::vector<double>& upper) const;
  ChainRow quantile_items(const std::vector<double>& lower, const std::vector<double>& upper, int offset) const;

  const std::vector<double>& edges_;
  int bins_;
  std::vector<double> square_down_, square_up_;  ///< edges_[j]^2 rounded down / up
  Sum above_;  ///< upper bound on P(fall or state > j)
  Sum below_;  ///< upper bound on P(no fall and state <= j)
  double mass_ = 0.0;  ///< sum of the boxes' upper masses
  double falls_ = 0.0;  ///< proved fall mass (rounded down)
  std::vector<ChainItem> undecided_;  ///< per box: mass that may fall or land, its landing states
  int support_lo_, support_hi_ = 0;  ///< the states any landing can reach
  int contributions_ = 0;
  std::vector<double> scratch_;  ///< add_linear's CDF arguments and values
};

}  // namespace ipwalk::detail
