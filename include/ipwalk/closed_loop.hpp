// The closed loop of a controller table, enclosed over true-speed cells: the
// verifier's one-step abstraction. A true speed w is measured anywhere in
// [w - dw, w + dw]; the table's command there (linear interpolation, clamped
// at the ends, as the robot evaluates it in double precision) is applied with
// the actuation errors, on the true leg length. The measured speeds are split
// once per table into pieces (at every node; no wider than a share of dw; and
// so that the commands change by at most a share of the actuation errors),
// each prepared as a SegmentEnclosure; a cell uses the pieces its
// measurements reach, clipped to them. A piece whose outline (margins proved
// positive over all its speeds, next speeds from a chord between anchors:
// SegmentEnclosure::outline) lies within the next speeds the cell already
// holds adds nothing and is not evaluated further: most of a window's pieces
// once its ends are in. Where a window holds many pieces, runs of
// neighbouring pieces are also prepared as one box of commands (a binary tree
// over the pieces, no wider than a measurement window): a cell takes such a
// box whole where it proves the run fall-free within the next speeds already
// found, and looks at the run's pieces only where it does not, so that a cell
// costs about the log of the pieces its window holds, not their number.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "ipwalk/interval.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

struct ClosedLoopOptions {
  double measured_piece = 0.0;  ///< widest measured-speed piece (0: dw / 4)
  double control_step = 0.25;   ///< most change of the commands across a piece, as a share of the actuation errors
  int max_pieces = 64;          ///< most pieces per table segment
  int cell_bisections = 4;      ///< halvings of a cell whose failure modes stay undecided
  int threads = 0;              ///< the pieces are prepared on this many threads (0 = all cores); the result does not depend on it
  /// Pieces not started by then are left unprepared: every cell that needs
  /// one is unknown (never proved).
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
};

/// Certified analysis of one true-speed cell.
struct CellEnclosure {
  bool fall_free = false;
  bool falls_somewhere = false;  ///< some sub-box falls for all its points
  /// Every next speed of a fall-free step (lo > hi: none). An undecided cell
  /// (neither fall-free nor surely falling) is left at [0, inf]: once a part
  /// of it is undecided, no further part can decide it.
  double next_lo = 0.0, next_hi = 0.0;
};

class ClosedLoop {
 public:
  ClosedLoop(const Config& config, const ControllerTable& table, const ClosedLoopOptions& options = {});
  /// Every step from true speeds [lo, hi] (0 <= lo <= hi), over all of D.
  CellEnclosure enclose(double lo, double hi) const;
  std::size_t pieces() const { return levels_.front().size(); }
  /// Enclosures built so far (pieces and boxes), and evaluated (a piece or
  /// box for a cell): what the cells have cost.
  std::size_t enclosures_built() const;
  std::size_t evaluations() const { return evaluations_.load(); }

 private:
  /// A piece's enclosure, built when a cell first needs it.
  struct Lazy {
    std::once_flag once;
    std::optional<SegmentEnclosure> enclosure;  ///< unset: the deadline had passed
  };
  struct Piece {
    double lo, hi;            ///< measured speeds
    CommandSegment command;   ///< the table's segment, or (above the pieces) a box of commands
    std::unique_ptr<Lazy> lazy;  ///< null for a box never used whole (one piece, or wider than a window)
  };
  /// The applied inputs over measured speeds [lo, hi]: the chord of the
  /// interpolant, with its distance from it and the robot's rounding in the errors.
  CommandSegment segment(double lo, double hi) const;
  /// True speeds of the cell [lo, hi] that a measurement in [y0, y1] can
  /// come from (none: the measurements are out of the cell's reach).
  std::optional<Interval> true_speeds(double lo, double hi, double y0, double y1) const;
  /// Every piece is prepared up front (a table of a few thousand): then the
  /// pieces also carry outlines, and cells try them before boxes.
  bool eager() const;
  /// The piece's enclosure (built on first use), or null: unknown.
  const SegmentEnclosure* prepared(const Piece& piece) const;
  void build_runs(double widest);
  /// Adds the steps from true speeds [lo, hi] under node `index` of level
  /// `level` (wholly inside the cell's window) to `all`; false: unknown.
  bool gather(std::size_t level, std::size_t index, double lo, double hi, StepEnclosure& all) const;
  /// gather() of the node's two children.
  bool gather_below(std::size_t level, std::size_t index, double lo, double hi, StepEnclosure& all) const;
  /// True where the outline of every piece under the node adds nothing to
  /// `all` (merged); false at the first that may (the ones before it merged).
  bool outlines_inside(std::size_t level, std::size_t index, double lo, double hi, StepEnclosure& all) const;
  CellEnclosure enclose_once(double lo, double hi) const;
  CellEnclosure enclose_bisecting(double lo, double hi, int depth_left) const;

  Config config_;
  ControllerTable table_;
  ClosedLoopOptions options_;
  /// levels_[0]: the pieces; levels_[k][i]: pieces 2^k i ... 2^k (i + 1) - 1 as one box.
  std::vector<std::vector<Piece>> levels_;
  mutable std::atomic<std::size_t> evaluations_{0};
};

}  // namespace ipwalk
