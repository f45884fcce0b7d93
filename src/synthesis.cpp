#include "ipwalk/synthesis.hpp"

#include <algorithm>
#include <cmath>

namespace ipwalk {

std::optional<int> LevelSets::steps() const {
  if (!complete) return std::nullopt;
  return static_cast<int>(sets.size()) - 1;
}

Synthesis::Synthesis(const WindowModel& model, Range goal, const SynthesisOptions& options)
    : model_(model), goal_(goal), options_(options) {
  const Config& c = model.config();
  const double smax = c.limits.speed_max;
  const double width = options.piece_width > 0.0        ? options.piece_width
                       : c.disturbance.speed > 0.0 ? c.disturbance.speed / 8.0
                                                   : smax / 512.0;
  const int n = std::max(1, static_cast<int>(std::ceil(smax / width)));
  for (int j = 0; j < n; ++j) pieces_.push_back({smax * j / n, j + 1 == n ? smax : smax * (j + 1) / n});
}

std::vector<SpeedTarget<double>> Synthesis::targets(const DesignPiece& measured, const LevelSets& levels) const {
  const Config& c = model_.config();
  const double dw = c.disturbance.speed, smax = c.limits.speed_max;
  const double lo = std::max(0.0, measured.lo - dw), hi = std::min(smax, measured.hi + dw);
  std::vector<double> cuts = {lo, hi};
  for (const Range& s : levels.sets)
    for (double edge : s)
      if (edge > lo && edge < hi) cuts.push_back(edge);
  std::sort(cuts.begin(), cuts.end());
  std::vector<SpeedTarget<double>> out;
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double mid = 0.5 * (cuts[i] + cuts[i + 1]);
    const auto level = std::find_if(levels.sets.begin(), levels.sets.end(),
                                    [&](const Range& s) { return mid >= s[0] && mid <= s[1]; });
    SpeedTarget<double> t{cuts[i], cuts[i + 1], 0.0, smax};  // outside every set: a fall-free step in range
    if (level == levels.sets.begin()) {
      t.next_lo = goal_[0] + options_.goal_margin;
      t.next_hi = goal_[1] - options_.goal_margin;
    } else if (level != levels.sets.end()) {
      const Range& into = *(level - 1);
      const bool first = level - 1 == levels.sets.begin();
      t.next_lo = into[0] + options_.ring_margin + (first ? options_.entry_inset[0] : 0.0);
      t.next_hi = into[1] - options_.ring_margin - (first ? options_.entry_inset[1] : 0.0);
    }
    if (!out.empty() && out.back().next_lo == t.next_lo && out.back().next_hi == t.next_hi) {
      out.back().speed_hi = t.speed_hi;
    } else {
      out.push_back(t);
    }
  }
  return out;
}

int Synthesis::feasible_angle(std::size_t piece, const LevelSets& levels, int hint) const {
  const std::vector<SpeedTarget<double>> t = targets(piece, levels);
  const int n = model_.angles();
  const double slack = model_.margins().push_off;
  hint = std::clamp(hint, 0, n - 1);
  // Outward from the hint: neighbouring pieces are usually served by
  // neighbouring angles.
  for (int step = 0; step < 2 * n; ++step) {
    const int k = hint + ((step % 2 == 0) ? step / 2 : -(step + 1) / 2);
    if (k < 0 || k >= n) continue;
    const PushOffRange r = model_.push_off_range(k, t);
    if (!r.empty() && r.slack() >= slack) return k;
  }
  return -1;
}

bool Synthesis::pieces_feasible(double lo, double hi, const LevelSets& levels, std::vector<int>& hints) const {
  const double dw = model_.config().disturbance.speed;
  int found = -1;  // the angle the last piece checked took
  for (std::size_t j = 0; j < pieces_.size(); ++j) {
    if (!(pieces_[j].hi + dw > lo && pieces_[j].lo - dw < hi)) continue;
    // A piece not checked before starts from its lower neighbour's angle,
    // or the last one found: neighbouring pieces are usually served by
    // neighbouring angles, and the middle of the grid is rarely one of them.
    const int start = hints[j] >= 0                ? hints[j]
                      : j > 0 && hints[j - 1] >= 0 ? hints[j - 1]
                      : found >= 0                 ? found
                                                   : model_.angles() / 2;
    const int k = feasible_angle(j, levels, start);
    if (k < 0) return false;
    hints[j] = found = k;
  }
  return true;
}

bool Synthesis::goal_invariant() const {
  std::vector<int> hints(pieces_.size(), -1);
  return goal_invariant(hints);
}

bool Synthesis::goal_invariant(std::vector<int>& hints) const {
  hints.resize(pieces_.size(), -1);
  return pieces_feasible(goal_[0], goal_[1], LevelSets{{goal_}, false}, hints);
}

std::optional<double> Synthesis::grow_down(const LevelSets& levels, std::vector<int>& hints) const {
  const double edge = levels.sets.back()[0], top = levels.sets.back()[1];
  if (edge <= 0.0) return 0.0;
  LevelSets trial = levels;
  trial.sets.push_back({0.0, top});
  const auto feasible = [&](double x) {
    trial.sets.back()[0] = x;
    return pieces_feasible(x, edge, trial, hints);
  };
  if (feasible(0.0)) return 0.0;
  double fails = 0.0, holds = edge - options_.tolerance;
  if (holds <= 0.0 || !feasible(holds)) return std::nullopt;
  while (holds - fails > options_.tolerance) {
    const double mid = 0.5 * (fails + holds);
    (feasible(mid) ? holds : fails) = mid;
  }
  return holds;
}

std::optional<double> Synthesis::grow_up(const LevelSets& levels, std::vector<int>& hints) const {
  const double smax = model_.config().limits.speed_max;
  const double bottom = levels.sets.back()[0], edge = levels.sets.back()[1];
  const Range previous = levels.sets.size() >= 2 ? levels.sets[levels.sets.size() - 2] : levels.sets.back();
  if (edge >= smax) return smax;
  // `levels` ends with the new set [bottom, previous top]; grow its top.
  LevelSets trial = levels;
  const auto feasible = [&](double x) {
    trial.sets.back() = {bottom, x};
    return pieces_feasible(previous[1], x, trial, hints);
  };
  if (feasible(smax)) return smax;
  double holds = edge + options_.tolerance, fails = smax;
  if (holds >= smax || !feasible(holds)) return std::nullopt;
  while (fails - holds > options_.tolerance) {
    const double mid = 0.5 * (fails + holds);
    (feasible(mid) ? holds : fails) = mid;
  }
  return holds;
}

LevelSets Synthesis::levels() const {
  LevelSets levels{{goal_}, false};
  std::vector<int> hints(pieces_.size(), -1);
  if (!pieces_feasible(goal_[0], goal_[1], levels, hints)) return levels;
  const double smax = model_.config().limits.speed_max;
  for (int n = 1; n <= options_.max_steps; ++n) {
    const std::optional<double> lo = grow_down(levels, hints);
    if (!lo) return levels;
    levels.sets.push_back({*lo, levels.sets.back()[1]});
    const std::optional<double> hi = grow_up(levels, hints);
    if (!hi) {
      levels.sets.pop_back();
      return levels;
    }
    levels.sets.back()[1] = *hi;
    if (*lo <= 0.0 && *hi >= smax) {
      levels.complete = true;
      return levels;
    }
  }
  return levels;
}

}  // namespace ipwalk
