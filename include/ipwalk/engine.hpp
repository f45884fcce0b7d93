// The synthesis engine: robust set iteration over a discretised 1-D state
// space and a finite set of controls. Written against a small model interface
// (a cell grid, a control count, a certified one-step enclosure), so that the
// walker, the linear inverted pendulum of the tests and the verifier's
// single-control closed loop all run through the same set iteration.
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

// ---------------------------------------------------------------------------
// The walker as a SetModel: measured-speed cells, a grid of controls.

/// The walker with sensing error, in measured-speed coordinates. For a
/// measured cell Y the true speed lies in (Y +- dw) and >= 0; the next true
/// speed is enclosed over that set, the control plus the actuation box and the
/// leg-length box; the next measured speed lies in that +- dw. The grid spans
/// [-dw, speed_max + dw] (every measured value a true speed in [0, speed_max]
/// can produce), with one cell below 0 and one above speed_max, where the
/// table's clamping makes the control constant.
class WalkerModel {
 public:
  WalkerModel(const Config& config, int speed_cells, int push_off_steps, int step_angle_steps);
  const CellGrid& grid() const { return grid_; }
  int control_count() const { return static_cast<int>(push_off_.size() * step_angle_.size()); }
  Control<double> control(int index) const;
  int push_off_steps() const { return static_cast<int>(push_off_.size()); }
  int step_angle_steps() const { return static_cast<int>(step_angle_.size()); }
  int control_index(int push_off_index, int step_angle_index) const {
    return push_off_index * step_angle_steps() + step_angle_index;
  }
  /// Row `cell`: out[u] for every control u = control_index(i, j).
  void transitions(int cell, std::span<CellTransition> out) const;
  const Config& config() const { return config_; }

 private:
  Config config_;
  CellGrid grid_;
  std::vector<double> push_off_;
  std::vector<double> step_angle_;
  /// Trigonometry of each step-angle grid point's actuation box, split in pieces.
  static constexpr int kAnglePieces = 2;
  std::vector<std::vector<AnglePiece>> geometry_;
};

/// The engine's controller for one target, before refinement.
struct EngineDesign {
  double target = 0.0;
  std::optional<CellSpan> goal;            ///< measured-speed cells
  std::vector<int> steps;                  ///< per measured cell, -1 = never
  std::vector<bool> viable;                ///< per measured cell
  std::vector<double> node_speeds;         ///< table nodes
  std::vector<Control<double>> node_controls;
  std::vector<int> node_steps;             ///< worst-case steps the engine guarantees per node (-1 none)
  /// Per node, the box of grid controls around node_controls[k] that all
  /// achieve the node's value: [push_off lo, hi], [step_angle lo, hi].
  std::vector<std::array<double, 4>> node_boxes;
};

/// Controller extraction (per table node, a control achieving the node's
/// value over the node's support [previous node, next node]; inside the goal
/// set, the one that keeps the next-speed enclosure tightest around the target).
EngineDesign extract_controller(const WalkerModel& model, const TransitionTable& transitions, double target,
                                const std::vector<double>& node_speeds, int threads = 0);

}  // namespace ipwalk

#include "ipwalk/engine_impl.hpp"
