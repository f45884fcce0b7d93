// Robust set iteration over a discretised 1-D state space and a finite set of
// controls: the viable set, the smallest invariant interval around a target
// and the robust minimum-step value function. Written against a small model
// interface (a cell grid, a control count, a certified one-step enclosure),
// so that the verifier's closed loop (one control: the table) and the linear
// inverted pendulum of the tests run through the same code. The walker's own
// abstraction for design is in window.hpp and synthesis.hpp.
#pragma once

#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "ipwalk/interval.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// Cells [bounds[i], bounds[i+1]] of an interval of the state space.
class CellGrid {
 public:
  explicit CellGrid(std::vector<double> bounds);
  /// n equal cells over [lo, hi].
  static CellGrid uniform(double lo, double hi, int n);

  int size() const { return static_cast<int>(bounds_.size()) - 1; }
  double lo(int i) const { return bounds_[static_cast<std::size_t>(i)]; }
  double hi(int i) const { return bounds_[static_cast<std::size_t>(i) + 1]; }
  double domain_lo() const { return bounds_.front(); }
  double domain_hi() const { return bounds_.back(); }
  const std::vector<double>& bounds() const { return bounds_; }
  /// First and last cell that together cover [lo, hi]; nullopt if [lo, hi]
  /// is empty or leaves the grid's domain.
  std::optional<std::pair<int, int>> covering(double lo, double hi) const;
  /// The cell holding x (the lower one on a shared boundary); x must lie in the domain.
  int cell_of(double x) const;

 private:
  std::vector<double> bounds_;
};

/// Certified one-step behaviour of (cell, control).
struct CellTransition {
  bool fall_free = false;  ///< every step from the cell under this control is safe
  double next_lo = 0.0;    ///< enclosure of the next state (for fall-free steps)
  double next_hi = 0.0;
};

/// The model interface of the engine: a grid of state cells, a number of
/// controls, and for one cell the certified transition under every control
/// (a whole row at once, so that a model can share work across controls).
template <typename M>
concept SetModel = requires(const M& m, int cell, std::span<CellTransition> row) {
  { m.grid() } -> std::convertible_to<const CellGrid&>;
  { m.control_count() } -> std::convertible_to<int>;
  m.transitions(cell, row);
};

/// Transitions of every (cell, control), reduced to the cells they reach.
class TransitionTable {
 public:
  struct Entry {
    bool ok = false;   ///< fall-free and the next state stays inside the grid
    int first = 0;     ///< cells first..last cover the next-state enclosure
    int last = -1;
    float next_lo = 0.0f, next_hi = 0.0f;  ///< for tie-breaking only (rounded)
  };

  TransitionTable(CellGrid grid, int controls);
  const CellGrid& grid() const { return grid_; }
  int cells() const { return grid_.size(); }
  int controls() const { return controls_; }
  const Entry& at(int cell, int control) const { return entries_[index(cell, control)]; }
  void set(int cell, int control, const CellTransition& t);

 private:
  std::size_t index(int cell, int control) const {
    return static_cast<std::size_t>(cell) * static_cast<std::size_t>(controls_) + static_cast<std::size_t>(control);
  }
  CellGrid grid_;
  int controls_;
  std::vector<Entry> entries_;
};

/// Evaluates model.transition for every (cell, control), on `threads` threads.
template <SetModel M>
TransitionTable compute_transitions(const M& model, int threads = 0);

/// The largest set of cells from each of which some control keeps every next
/// state fall-free and inside the set (robust control-invariant).
std::vector<bool> viable_cells(const TransitionTable& table);

/// Cell interval [first, last].
using CellSpan = std::pair<int, int>;

/// The smallest interval of cells holding the target that some choice of
/// control per cell maps into itself; nullopt if none exists. "Smallest" is
/// the least radius max(target - lo, hi - target), then the least width: of
/// two equally narrow invariant sets, the one centred on the target is the
/// goal a controller should hold. (With one control per cell, as in the
/// verifier, the invariant interval containing the target that lies inside
/// all others is unique, and this is it.)
std::optional<CellSpan> smallest_invariant_span(const TransitionTable& table, double target);

/// Robust minimum step counts: steps[i] = 0 on goal cells, k where the best
/// control guarantees arrival in the goal within k steps, -1 where no control
/// ever does.
std::vector<int> min_step_value(const TransitionTable& table, const std::vector<bool>& goal);

/// True if `control` achieves cell `cell`'s value: for a goal cell, it keeps
/// the next state inside the goal; otherwise it lands only on cells of value
/// < steps[cell].
bool achieves_value(const TransitionTable& table, const std::vector<int>& steps, const std::vector<bool>& goal,
                    int cell, int control);

/// Maximal runs of cells with flag set, as state intervals.
std::vector<std::array<double, 2>> runs_of(const CellGrid& grid, const std::vector<bool>& flags);

}  // namespace ipwalk

#include "ipwalk/engine_impl.hpp"
