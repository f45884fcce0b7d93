#include "ipwalk/engine.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace ipwalk {

// ---------------------------------------------------------------- CellGrid

CellGrid::CellGrid(std::vector<double> bounds) : bounds_(std::move(bounds)) {
  if (bounds_.size() < 2) throw std::invalid_argument("CellGrid: need at least one cell");
  for (std::size_t i = 1; i < bounds_.size(); ++i) {
    if (!(bounds_[i] > bounds_[i - 1])) throw std::invalid_argument("CellGrid: bounds must strictly increase");
  }
}

CellGrid CellGrid::uniform(double lo, double hi, int n) {
  if (n < 1) throw std::invalid_argument("CellGrid::uniform: need at least one cell");
  std::vector<double> b(static_cast<std::size_t>(n) + 1);
  for (int i = 0; i <= n; ++i) b[static_cast<std::size_t>(i)] = (i == n) ? hi : lo + (hi - lo) * i / n;
  return CellGrid(std::move(b));
}

int CellGrid::cell_of(double x) const {
  auto it = std::lower_bound(bounds_.begin() + 1, bounds_.end() - 1, x);
  return static_cast<int>(it - bounds_.begin()) - 1;
}

std::optional<std::pair<int, int>> CellGrid::covering(double lo, double hi) const {
  if (!(lo <= hi) || lo < domain_lo() || hi > domain_hi()) return std::nullopt;
  // lo lies in closed cell `first`; hi in closed cell `last`.
  const int first = cell_of(lo);
  auto it = std::lower_bound(bounds_.begin() + 1, bounds_.end(), hi);
  const int last = static_cast<int>(it - bounds_.begin()) - 1;
  return std::make_pair(first, std::max(first, last));
}

// --------------------------------------------------------- TransitionTable

TransitionTable::TransitionTable(CellGrid grid, int controls)
    : grid_(std::move(grid)), controls_(controls),
      entries_(static_cast<std::size_t>(grid_.size()) * static_cast<std::size_t>(std::max(controls, 0))) {}

void TransitionTable::set(int cell, int control, const CellTransition& t) {
  Entry& e = entries_[index(cell, control)];
  e = Entry{};
  if (!t.fall_free) return;
  const auto span = grid_.covering(t.next_lo, t.next_hi);
  if (!span) return;
  e.ok = true;
  e.first = span->first;
  e.last = span->second;
  e.next_lo = static_cast<float>(t.next_lo);
  e.next_hi = static_cast<float>(t.next_hi);
}

// ----------------------------------------------------------- set iteration

namespace {

/// prefix[i] = number of flagged cells among 0..i-1.
std::vector<int> prefix_count(const std::vector<bool>& flags) {
  std::vector<int> prefix(flags.size() + 1, 0);
  for (std::size_t i = 0; i < flags.size(); ++i) prefix[i + 1] = prefix[i] + (flags[i] ? 1 : 0);
  return prefix;
}

bool all_flagged(const std::vector<int>& prefix, int first, int last) {
  return prefix[static_cast<std::size_t>(last) + 1] - prefix[static_cast<std::size_t>(first)] == last - first + 1;
}

}  // namespace

std::vector<bool> viable_cells(const TransitionTable& t) {
  std::vector<bool> viable(static_cast<std::size_t>(t.cells()), true);
  for (bool changed = true; changed;) {
    changed = false;
    const std::vector<int> prefix = prefix_count(viable);
    for (int c = 0; c < t.cells(); ++c) {
      if (!viable[static_cast<std::size_t>(c)]) continue;
      bool keeps = false;
      for (int u = 0; u < t.controls() && !keeps; ++u) {
        const auto& e = t.at(c, u);
        keeps = e.ok && all_flagged(prefix, e.first, e.last);
      }
      if (!keeps) {
        viable[static_cast<std::size_t>(c)] = false;
        changed = true;
      }
    }
  }
  return viable;
}

namespace {

/// With one control per cell the smallest invariant interval holding the
/// target cell is unique: the hull of everything reachable from that cell.
std::optional<CellSpan> reachable_hull(const TransitionTable& t, int target_cell) {
  int first = target_cell, last = target_cell;
  for (int done_first = target_cell + 1, done_last = target_cell - 1; first < done_first || last > done_last;) {
    int grow_first = first, grow_last = last;
    for (int c = first; c <= last; ++c) {
      if (c >= done_first && c <= done_last) continue;  // seen in an earlier round
      const auto& e = t.at(c, 0);
      if (!e.ok) return std::nullopt;
      grow_first = std::min(grow_first, e.first);
      grow_last = std::max(grow_last, e.last);
    }
    done_first = first;
    done_last = last;
    first = grow_first;
    last = grow_last;
  }
  return CellSpan{first, last};
}

}  // namespace

std::optional<CellSpan> smallest_invariant_span(const TransitionTable& t, double target) {
  const int n = t.cells();
  if (!(target >= t.grid().domain_lo() && target <= t.grid().domain_hi())) return std::nullopt;
  const int target_cell = t.grid().cell_of(target);
  if (t.controls() == 1) return reachable_hull(t, target_cell);
  constexpr int kNone = std::numeric_limits<int>::max();
  // reach[c][i]: the least `last` over controls of cell c whose next cells start at >= i.
  std::vector<std::vector<int>> reach(static_cast<std::size_t>(n), std::vector<int>(static_cast<std::size_t>(n) + 1, kNone));
  for (int c = 0; c < n; ++c) {
    auto& r = reach[static_cast<std::size_t>(c)];
    for (int u = 0; u < t.controls(); ++u) {
      const auto& e = t.at(c, u);
      if (e.ok) r[static_cast<std::size_t>(e.first)] = std::min(r[static_cast<std::size_t>(e.first)], e.last);
    }
    for (int i = n - 1; i >= 0; --i) r[static_cast<std::size_t>(i)] = std::min(r[static_cast<std::size_t>(i)], r[static_cast<std::size_t>(i) + 1]);
  }
  std::optional<CellSpan> best;
  double best_radius = std::numeric_limits<double>::infinity(), best_width = best_radius;
  for (int first = target_cell; first >= 0; --first) {
    // Least `last` for this `first`: grow until every cell's best control fits.
    int last = target_cell;
    bool feasible = true;
    for (bool grew = true; grew && feasible;) {
      grew = false;
      for (int c = first; c <= last; ++c) {
        const int need = reach[static_cast<std::size_t>(c)][static_cast<std::size_t>(first)];
        if (need == kNone) {
          feasible = false;
          break;
        }
        if (need > last) {
          last = need;
          grew = true;
        }
      }
    }
    if (!feasible) continue;
    const double lo = t.grid().lo(first), hi = t.grid().hi(last);
    const double radius = std::max(target - lo, hi - target), width = hi - lo;
    if (radius < best_radius || (radius == best_radius && width < best_width)) {
      best_radius = radius;
      best_width = width;
      best = CellSpan{first, last};
    }
  }
  return best;
}

std::vector<int> min_step_value(const TransitionTable& t, const std::vector<bool>& goal) {
  const int n = t.cells();
  std::vector<int> steps(static_cast<std::size_t>(n), -1);
  std::vector<bool> reached(static_cast<std::size_t>(n), false);
  for (int c = 0; c < n; ++c) {
    if (goal[static_cast<std::size_t>(c)]) {
      steps[static_cast<std::size_t>(c)] = 0;
      reached[static_cast<std::size_t>(c)] = true;
    }
  }
  for (int k = 1;; ++k) {
    const std::vector<int> prefix = prefix_count(reached);
    std::vector<int> newly;
    for (int c = 0; c < n; ++c) {
      if (reached[static_cast<std::size_t>(c)]) continue;
      for (int u = 0; u < t.controls(); ++u) {
        const auto& e = t.at(c, u);
        if (e.ok && all_flagged(prefix, e.first, e.last)) {
          newly.push_back(c);
          break;
        }
      }
    }
    if (newly.empty()) break;
    for (int c : newly) {
      steps[static_cast<std::size_t>(c)] = k;
      reached[static_cast<std::size_t>(c)] = true;
    }
  }
  return steps;
}

bool achieves_value(const TransitionTable& t, const std::vector<int>& steps, const std::vector<bool>& goal, int cell,
                    int control) {
  const auto& e = t.at(cell, control);
  if (!e.ok) return false;
  const int value = steps[static_cast<std::size_t>(cell)];
  if (value < 0) return false;
  for (int c = e.first; c <= e.last; ++c) {
    if (goal[static_cast<std::size_t>(cell)]) {
      if (!goal[static_cast<std::size_t>(c)]) return false;
    } else {
      const int s = steps[static_cast<std::size_t>(c)];
      if (s < 0 || s >= value) return false;
    }
  }
  return true;
}

std::vector<std::array<double, 2>> runs_of(const CellGrid& grid, const std::vector<bool>& flags) {
  std::vector<std::array<double, 2>> runs;
  for (int c = 0; c < grid.size(); ++c) {
    if (!flags[static_cast<std::size_t>(c)]) continue;
    if (!runs.empty() && runs.back()[1] == grid.lo(c)) {
      runs.back()[1] = grid.hi(c);
    } else {
      runs.push_back({grid.lo(c), grid.hi(c)});
    }
  }
  return runs;
}

}  // namespace ipwalk
