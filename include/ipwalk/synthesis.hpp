// The design engine: robust minimum-step level sets of true speeds for a
// chosen goal interval, and the measured-speed pieces' feasible controls.
//
// Formulation (docs/model.md, in true speeds): the goal G = S_0 = [a, b] and
// nested intervals S_0 c S_1 c ... c S_K = [0, speed_max], where every true
// speed of S_k \ S_{k-1} must step into S_{k-1} and every speed of G into G.
// A measured speed y is seen by every true speed of its window
// [y - dw, y + dw]; the command K(y) must serve all of them at once, each
// with its own requirement. Given the level sets, the choice of K(y) is
// independent per y, so feasibility is checked per measured piece with
// WindowModel, and the sets are grown outward level by level (bisection on
// each new edge, the largest ring that leaves every piece feasible).
//
// This is a design tool in double precision at the corners of D; every table
// built from it is certified (or not) by the verifier.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <vector>

#include "ipwalk/window.hpp"

namespace ipwalk {

struct SynthesisOptions {
  double piece_width = 0.0;  ///< measured-speed pieces (0: dw / 8)
  double goal_margin = 0.0;  ///< rad/s: goal speeds land this far inside the goal
  double ring_margin = 0.0;  ///< rad/s: other speeds land this far inside their target set
  /// How much farther inside the goal's bottom and top edges the first ring
  /// lands. A table's certified goal set can be narrower than the goal it
  /// was built for; entering that one keeps the step count the levels promise.
  std::array<double, 2> entry_inset{0.0, 0.0};
  double tolerance = 1e-3;   ///< rad/s: resolution of each level's edges
  int max_steps = 40;        ///< levels grown before giving up
};

/// Nested intervals of true speeds: sets[0] = the goal, sets[k] the speeds
/// the design engine brings into the goal within k worst-case steps.
struct LevelSets {
  std::vector<Range> sets;
  bool complete = false;  ///< the last set is all of [0, speed_max]
  /// The number of levels beyond the goal when complete, else nullopt.
  std::optional<int> steps() const;
};

/// A measured-speed interval of the design (pieces cover [0, speed_max]; the
/// table clamps beyond, where the windows only shrink).
struct DesignPiece {
  double lo, hi;
};

class Synthesis {
 public:
  Synthesis(const WindowModel& model, Range goal, const SynthesisOptions& options = {});

  const WindowModel& model() const { return model_; }
  const Range& goal() const { return goal_; }
  const SynthesisOptions& options() const { return options_; }
  const std::vector<DesignPiece>& pieces() const { return pieces_; }

  /// True when some command per measured piece keeps every goal speed in the goal.
  bool goal_invariant() const;
  /// The same, with `hints` (one grid angle per piece, -1 for none yet; updated) to start each
  /// piece's search from.
  bool goal_invariant(std::vector<int>& hints) const;
  /// The level sets grown outward from the goal (incomplete where a ring
  /// cannot be grown, or beyond options.max_steps).
  LevelSets levels() const;
  /// What the true speeds of piece j's window need, given the level sets
  /// (speeds outside every set need only a fall-free step inside [0, speed_max]).
  std::vector<SpeedTarget<double>> targets(std::size_t piece, const LevelSets& levels) const {
    return targets(pieces_[piece], levels);
  }
  /// The same for any measured-speed interval (a point window when lo == hi).
  std::vector<SpeedTarget<double>> targets(const DesignPiece& measured, const LevelSets& levels) const;

 private:
  /// What one search over level sets keeps between its checks (synthesis.cpp).
  struct Search;
  /// Index of a grid angle at which piece j is feasible, trying `hint` first; -1 if none.
  int feasible_angle(std::size_t piece, const LevelSets& levels, int hint, Search& search) const;
  /// A grid angle at which some commanded push-off serves the targets with
  /// the design's slack, searched outward from `hint`; -1 if none.
  int serving_angle(std::span<const SpeedTarget<double>> targets, int hint) const;
  bool pieces_feasible(double lo, double hi, const LevelSets& levels, Search& search) const;
  std::optional<double> grow_down(const LevelSets& levels, Search& search) const;
  std::optional<double> grow_up(const LevelSets& levels, Search& search) const;
  /// targets(), into `out`, with `cuts` as scratch.
  void targets_into(const DesignPiece& measured, const LevelSets& levels, std::vector<SpeedTarget<double>>& out,
                    std::vector<double>& cuts) const;

  const WindowModel& model_;
  Range goal_;
  SynthesisOptions options_;
  std::vector<DesignPiece> pieces_;
};

}  // namespace ipwalk
