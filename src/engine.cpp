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

std::optional<CellSpan> smallest_invariant_span(const TransitionTable& t, double target) {
  const int n = t.cells();
  if (!(target >= t.grid().domain_lo() && target <= t.grid().domain_hi())) return std::nullopt;
  const int target_cell = t.grid().cell_of(target);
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

// -------------------------------------------------------------- WalkerModel

namespace {

std::vector<double> walker_bounds(const Config& config, int speed_cells) {
  const double dw = config.disturbance.speed;
  std::vector<double> b;
  if (dw > 0.0) b.push_back(-dw);
  const CellGrid inner = CellGrid::uniform(0.0, config.limits.speed_max, speed_cells);
  b.insert(b.end(), inner.bounds().begin(), inner.bounds().end());
  if (dw > 0.0) b.push_back(config.limits.speed_max + dw);
  return b;
}

}  // namespace

WalkerModel::WalkerModel(const Config& config, int speed_cells, int push_off_steps, int step_angle_steps)
    : config_(config),
      grid_(walker_bounds(config, speed_cells)),
      push_off_(evenly_spaced(config.limits.push_off_max, push_off_steps)),
      step_angle_(evenly_spaced(config.limits.step_angle_max, step_angle_steps)) {
  const Disturbance& d = config.disturbance;
  const Interval leg = Interval(config.walker.leg_length) + Interval(-d.leg_length, d.leg_length);
  EnclosureOptions split;
  split.angle_pieces = kAnglePieces;
  split.leg_pieces = 1;
  for (double phi : step_angle_) {
    // The push-off of the prepared controls is not used: the engine sweeps it.
    geometry_.push_back(prepare_controls(Interval(0.0), Interval(phi) + Interval(-d.step_angle, d.step_angle), leg,
                                         config.walker, split)
                            .pieces);
  }
}

Control<double> WalkerModel::control(int index) const {
  const int i = index / step_angle_steps(), j = index % step_angle_steps();
  return {push_off_[static_cast<std::size_t>(i)], step_angle_[static_cast<std::size_t>(j)]};
}

void WalkerModel::transitions(int cell, std::span<CellTransition> out) const {
  const Disturbance& d = config_.disturbance;
  const double dw = d.speed;
  const double true_lo = std::max(0.0, OutwardRounding::down(grid_.lo(cell) - dw));
  const double true_hi = std::min(config_.limits.speed_max, OutwardRounding::up(grid_.hi(cell) + dw));
  std::vector<Interval> push(push_off_.size());
  for (std::size_t i = 0; i < push_off_.size(); ++i) push[i] = Interval(push_off_[i]) + Interval(-d.push_off, d.push_off);
  std::vector<StepEnclosure> row(push_off_.size());
  std::vector<bool> done(push_off_.size());
  constexpr auto fb = static_cast<std::size_t>(FailureMode::fall_back);
  constexpr auto hs = static_cast<std::size_t>(FailureMode::heel_strike);
  constexpr auto fl = static_cast<std::size_t>(FailureMode::flight_late);
  const int n = static_cast<int>(push_off_.size());
  for (std::size_t j = 0; j < step_angle_.size(); ++j) {
    std::fill(row.begin(), row.end(), StepEnclosure{});
    if (std::all_of(geometry_[j].begin(), geometry_[j].end(), [](const AnglePiece& p) { return p.monotone; })) {
      std::vector<PieceSwing> slow, fast;
      for (const auto& g : geometry_[j]) {
        slow.push_back(swing_down(true_lo, g));
        fast.push_back(swing_down(true_hi, g));
      }
      std::fill(done.begin(), done.end(), false);
      const auto eval = [&](int i) -> const StepEnclosure& {
        const auto k = static_cast<std::size_t>(i);
        if (!done[k]) {
          for (std::size_t piece = 0; piece < geometry_[j].size() && row[k].fall_free(); ++piece)
            row[k].merge(enclose_step_corners(slow[piece], fast[piece], push[k], geometry_[j][piece], true));
          done[k] = true;
        }
        return row[k];
      };
      // The margins are monotone in push-off (fall_back rises, heel_strike
      // and flight_late fall, flight_early does not depend on it), so the
      // provably fall-free push-offs form a run: find its ends by bisection
      // and evaluate only inside. (Rounding can make the computed bounds
      // slightly non-monotone at the ends; the engine may then miss a
      // borderline control, never admit an unproved one.)
      int lo = 0, hi = n;  // first i whose fall_back margin is proved
      while (lo < hi) {
        const int mid = (lo + hi) / 2;
        if (eval(mid).margin_lo[fb] > 0.0) hi = mid; else lo = mid + 1;
      }
      const int first = lo;
      lo = first - 1;
      hi = n - 1;  // last i whose heel_strike and flight_late margins are proved
      while (lo < hi) {
        const int mid = (lo + hi + 1) / 2;
        const StepEnclosure& e = eval(mid);
        if (e.margin_lo[hs] > 0.0 && e.margin_lo[fl] > 0.0) lo = mid; else hi = mid - 1;
      }
      const int last = lo;
      for (int i = 0; i < n; ++i) {
        if (i < first || i > last) {
          row[static_cast<std::size_t>(i)] = StepEnclosure{};
          row[static_cast<std::size_t>(i)].margin_lo.fill(0.0);  // not evaluated: not proved
        } else {
          eval(i);
        }
      }
    } else {
      // The applied angle can reach 0 (or 45 deg): the heel strike can then
      // pull, and no such control is offered (sound: it is only left out).
      for (StepEnclosure& e : row) e.margin_lo.fill(0.0);
    }
    for (std::size_t i = 0; i < push.size(); ++i) {
      const StepEnclosure& e = row[i];
      CellTransition& t = out[static_cast<std::size_t>(control_index(static_cast<int>(i), static_cast<int>(j)))];
      t = (!e.fall_free() || e.next_empty())
              ? CellTransition{}
              : CellTransition{true, OutwardRounding::down(e.next_lo - dw), OutwardRounding::up(e.next_hi + dw)};
    }
  }
}

// ------------------------------------------------------ controller extraction

namespace {

constexpr int kInfinite = std::numeric_limits<int>::max();

/// The worst-case steps a control guarantees from every cell of `support`,
/// or kInfinite.
/// Range-maximum queries over the step counts in O(1) (a sparse table);
/// unreachable cells (-1) count as infinite.
class StepMaximum {
 public:
  explicit StepMaximum(const std::vector<int>& steps) {
    std::vector<int> level(steps.size());
    for (std::size_t i = 0; i < steps.size(); ++i) level[i] = steps[i] < 0 ? kInfinite : steps[i];
    table_.push_back(std::move(level));
    for (std::size_t width = 1; 2 * width <= steps.size(); width *= 2) {
      const std::vector<int>& prev = table_.back();
      std::vector<int> next(steps.size() - 2 * width + 1);
      for (std::size_t i = 0; i < next.size(); ++i) next[i] = std::max(prev[i], prev[i + width]);
      table_.push_back(std::move(next));
    }
  }
  /// max over cells first..last.
  int operator()(int first, int last) const {
    const auto n = static_cast<unsigned>(last - first + 1);
    const int k = static_cast<int>(std::bit_width(n)) - 1;
    const auto& row = table_[static_cast<std::size_t>(k)];
    return std::max(row[static_cast<std::size_t>(first)], row[static_cast<std::size_t>(last - (1 << k) + 1)]);
  }

 private:
  std::vector<std::vector<int>> table_;
};

/// The worst-case steps a control guarantees from every cell of `support`,
/// or kInfinite.
int support_value(const TransitionTable& t, const StepMaximum& steps, const std::vector<bool>& goal,
                  std::optional<CellSpan> goal_span, CellSpan support, int u) {
  int worst = 0;
  for (int c = support.first; c <= support.second; ++c) {
    const auto& e = t.at(c, u);
    if (!e.ok) return kInfinite;
    if (goal[static_cast<std::size_t>(c)] && goal_span && e.first >= goal_span->first && e.last <= goal_span->second) {
      continue;  // stays in the goal: 0 steps
    }
    const int next = steps(e.first, e.last);
    if (next == kInfinite) return kInfinite;
    worst = std::max(worst, next + 1);
  }
  return worst;
}

/// How far the next-speed enclosures of `support` reach from the target.
double spread(const TransitionTable& t, CellSpan support, int u, double target) {
  double worst = 0.0;
  for (int c = support.first; c <= support.second; ++c) {
    const auto& e = t.at(c, u);
    worst = std::max({worst, std::abs(e.next_hi - target), std::abs(e.next_lo - target)});
  }
  return worst;
}

}  // namespace

EngineDesign extract_controller(const WalkerModel& model, const TransitionTable& t, double target,
                                const std::vector<double>& node_speeds, int threads) {
  EngineDesign design;
  design.target = target;
  design.node_speeds = node_speeds;
  design.viable = viable_cells(t);
  const CellGrid& grid = t.grid();
  design.goal = smallest_invariant_span(t, target);
  std::vector<bool> goal(static_cast<std::size_t>(t.cells()), false);
  if (design.goal) {
    for (int c = design.goal->first; c <= design.goal->second; ++c) goal[static_cast<std::size_t>(c)] = true;
  }
  design.steps = min_step_value(t, goal);
  const StepMaximum step_maximum(design.steps);

  // Per node: the controls achieving the node's best value over its support
  // (the cells between its neighbours, whose controls the table blends with
  // it), ranked by how tightly they hold the next speed around the target.
  struct Candidate {
    int control;
    double spread;
  };
  constexpr std::size_t kCandidates = 48;
  const int controls = t.controls();
  const std::size_t n = node_speeds.size();
  std::vector<std::vector<Candidate>> candidates(n);
  std::vector<std::vector<int>> values(n);
  design.node_steps.assign(n, -1);
  detail::parallel_for(n, threads, [&](std::size_t k) {
    const double lo = k == 0 ? grid.domain_lo() : node_speeds[k - 1];
    const double hi = k + 1 == n ? grid.domain_hi() : node_speeds[k + 1];
    const int own = grid.cell_of(std::clamp(node_speeds[k], grid.domain_lo(), grid.domain_hi()));
    const std::array<CellSpan, 2> supports = {
        CellSpan{grid.cell_of(std::max(lo, grid.domain_lo())), grid.cell_of(std::min(hi, grid.domain_hi()))},
        CellSpan{own, own}};
    std::vector<int>& value = values[k];
    value.assign(static_cast<std::size_t>(controls), kInfinite);
    for (const CellSpan& support : supports) {
      int best = kInfinite;
      for (int u = 0; u < controls; ++u) {
        value[static_cast<std::size_t>(u)] = support_value(t, step_maximum, goal, design.goal, support, u);
        best = std::min(best, value[static_cast<std::size_t>(u)]);
      }
      if (best == kInfinite) continue;
      for (int u = 0; u < controls; ++u) {
        if (value[static_cast<std::size_t>(u)] == best) candidates[k].push_back({u, spread(t, support, u, target)});
      }
      design.node_steps[k] = best;
      break;
    }
    if (candidates[k].empty()) {
      // Nothing guarantees arrival: offer the fall-free controls of the
      // node's own cell, tightest first (the node stays without a value).
      for (int u = 0; u < controls; ++u)
        if (t.at(own, u).ok) candidates[k].push_back({u, spread(t, CellSpan{own, own}, u, target)});
    }
    if (candidates[k].empty()) {
      candidates[k].push_back({model.control_index(model.push_off_steps() / 2, model.step_angle_steps() / 2), 0.0});
    }
    std::sort(candidates[k].begin(), candidates[k].end(),
              [](const Candidate& a, const Candidate& b) { return a.spread < b.spread || (a.spread == b.spread && a.control < b.control); });
    if (candidates[k].size() > kCandidates) candidates[k].resize(kCandidates);
  });

  // Choose one candidate per node by dynamic programming: tight next speeds,
  // and small control changes between neighbouring nodes (linear
  // interpolation between very different controls can fall, e.g. a large
  // push-off blended with a short step violates eq. 5).
  const Limits& limits = model.config().limits;
  const double speed_scale = limits.speed_max;
  constexpr double kSmoothness = 0.25;
  const auto jump = [&](int a, int b) {
    const Control<double> x = model.control(a), y = model.control(b);
    return std::abs(x.push_off - y.push_off) / limits.push_off_max +
           std::abs(x.step_angle - y.step_angle) / limits.step_angle_max;
  };
  // A blend of two node controls that comes near breaking eq. 5 at the worst
  // corner of D (slowest true speed, most push-off, least step angle,
  // shortest leg: the margin is monotone in each) is heavily penalised: the
  // verifier could not prove it, or it would fall. The required margin is a
  // quarter of the push-off error.
  const Disturbance& d = model.config().disturbance;
  const Walker& walker = model.config().walker;
  const double heel_margin = 0.25 * d.push_off;
  const auto blend_breaks_heel_strike = [&](std::size_t k, int a, int b) {
    const Control<double> x = model.control(a), y = model.control(b);
    for (double s : {0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875}) {
      const double measured = node_speeds[k - 1] + s * (node_speeds[k] - node_speeds[k - 1]);
      const double speed = std::max(0.0, measured - d.speed);
      const double push = x.push_off + s * (y.push_off - x.push_off) + d.push_off;
      const double angle = x.step_angle + s * (y.step_angle - x.step_angle) - d.step_angle;
      const StepGeometry<double> g = step_geometry(angle, walker.leg_length - d.leg_length, walker);
      if (!(heel_strike_margin(swing_down(speed, g), push, g) > heel_margin)) return true;
    }
    return false;
  };
  constexpr double kBlendPenalty = 10.0;
  std::vector<std::vector<double>> cost(n);
  std::vector<std::vector<std::size_t>> from(n);
  for (std::size_t k = 0; k < n; ++k) {
    cost[k].resize(candidates[k].size());
    from[k].resize(candidates[k].size());
    for (std::size_t a = 0; a < candidates[k].size(); ++a) {
      double best = k == 0 ? 0.0 : std::numeric_limits<double>::infinity();
      for (std::size_t b = 0; k > 0 && b < candidates[k - 1].size(); ++b) {
        const int prev = candidates[k - 1][b].control, here = candidates[k][a].control;
        const double c = cost[k - 1][b] + kSmoothness * jump(prev, here) +
                         (blend_breaks_heel_strike(k, prev, here) ? kBlendPenalty : 0.0);
        if (c < best) {
          best = c;
          from[k][a] = b;
        }
      }
      cost[k][a] = best + candidates[k][a].spread / speed_scale;
    }
  }
  std::vector<std::size_t> pick(n);
  pick[n - 1] = static_cast<std::size_t>(std::min_element(cost[n - 1].begin(), cost[n - 1].end()) - cost[n - 1].begin());
  for (std::size_t k = n - 1; k > 0; --k) pick[k - 1] = from[k][pick[k]];

  for (std::size_t k = 0; k < n; ++k) {
    const int best = candidates[k][pick[k]].control;
    design.node_controls.push_back(model.control(best));
    const int v = design.node_steps[k];
    const std::vector<int>& value = values[k];
    // Grow a rectangle of grid controls around `best` that all achieve v.
    const int bi = best / model.step_angle_steps(), bj = best % model.step_angle_steps();
    int i0 = bi, i1 = bi, j0 = bj, j1 = bj;
    const auto all_achieve = [&](int a0, int a1, int b0, int b1) {
      for (int i = a0; i <= a1; ++i)
        for (int j = b0; j <= b1; ++j)
          if (v < 0 || value[static_cast<std::size_t>(model.control_index(i, j))] > v) return false;
      return true;
    };
    for (bool grew = true; grew;) {
      grew = false;
      if (i0 > 0 && all_achieve(i0 - 1, i0 - 1, j0, j1)) { --i0; grew = true; }
      if (i1 + 1 < model.push_off_steps() && all_achieve(i1 + 1, i1 + 1, j0, j1)) { ++i1; grew = true; }
      if (j0 > 0 && all_achieve(i0, i1, j0 - 1, j0 - 1)) { --j0; grew = true; }
      if (j1 + 1 < model.step_angle_steps() && all_achieve(i0, i1, j1 + 1, j1 + 1)) { ++j1; grew = true; }
    }
    design.node_boxes.push_back({model.control(model.control_index(i0, bj)).push_off,
                                 model.control(model.control_index(i1, bj)).push_off,
                                 model.control(model.control_index(bi, j0)).step_angle,
                                 model.control(model.control_index(bi, j1)).step_angle});
  }
  return design;
}

}  // namespace ipwalk
