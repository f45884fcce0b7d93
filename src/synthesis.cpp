#include "ipwalk/synthesis.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <span>
#include <utility>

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

/// A piece's targets already decided in this search, with the angle that
/// serves them (-1: none does); most recent last.
struct Synthesis::Search {
  struct Decided {
    std::vector<SpeedTarget<double>> targets;
    int angle;
  };
  explicit Search(std::vector<int> hints_in, std::size_t pieces)
      : hints(std::move(hints_in)), decided(pieces) { hints.resize(pieces, -1); }
  std::vector<int> hints;                     ///< per piece: the angle to start from (-1: none yet)
  std::vector<std::vector<Decided>> decided;  ///< per piece
  std::vector<SpeedTarget<double>> targets;   ///< scratch: the targets being checked
  std::vector<double> cuts;                   ///< scratch for targets_into
};

namespace {

bool same_targets(std::span<const SpeedTarget<double>> a, std::span<const SpeedTarget<double>> b) {
  return std::equal(a.begin(), a.end(), b.begin(), b.end(), [](const SpeedTarget<double>& x, const SpeedTarget<double>& y) {
    return x.speed_lo == y.speed_lo && x.speed_hi == y.speed_hi && x.next_lo == y.next_lo && x.next_hi == y.next_hi;
  });
}

}  // namespace

std::vector<SpeedTarget<double>> Synthesis::targets(const DesignPiece& measured, const LevelSets& levels) const {
  std::vector<SpeedTarget<double>> out;
  std::vector<double> cuts;
  targets_into(measured, levels, out, cuts);
  return out;
}

void Synthesis::targets_into(const DesignPiece& measured, const LevelSets& levels,
                             std::vector<SpeedTarget<double>>& out, std::vector<double>& cuts) const {
  const Config& c = model_.config();
  const double dw = c.disturbance.speed, smax = c.limits.speed_max;
  const double lo = std::max(0.0, measured.lo - dw), hi = std::min(smax, measured.hi + dw);
  cuts.assign({lo, hi});
  for (const Range& s : levels.sets)
    for (double edge : s)
      if (edge > lo && edge < hi) cuts.push_back(edge);
  std::sort(cuts.begin(), cuts.end());
  out.clear();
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
}

int Synthesis::feasible_angle(std::size_t piece, const LevelSets& levels, int hint, Search& search) const {
  std::vector<SpeedTarget<double>>& t = search.targets;
  targets_into(pieces_[piece], levels, t, search.cuts);
  // Bisecting a level's edge checks most pieces with the targets they had
  // before: their answer is known (the angle found then serves them still).
  std::vector<Search::Decided>& decided = search.decided[piece];
  for (auto it = decided.rbegin(); it != decided.rend(); ++it) {
    if (same_targets(it->targets, t)) return it->angle;
  }
  const int angle = serving_angle(t, hint);
  decided.push_back({t, angle});
  return angle;
}

int Synthesis::serving_angle(std::span<const SpeedTarget<double>> t, int hint) const {
  const int n = model_.angles();
  const double slack = model_.margins().push_off;
  const auto serves = [&](const PushOffRange& r) { return !r.empty() && r.slack() >= slack; };
  hint = std::clamp(hint, 0, n - 1);
  // Outward from the hint: neighbouring pieces are usually served by
  // neighbouring angles.
  if (n < 4) {
    for (int step = 0; step < 2 * n; ++step) {
      const int k = hint + ((step % 2 == 0) ? step / 2 : -(step + 1) / 2);
      if (k >= 0 && k < n && serves(model_.push_off_range(k, t))) return k;
    }
    return -1;
  }
  // Four neighbouring angles at a time (at once on the vector path): the
  // block around the hint, then the next above and the next below, and so
  // on; in a block, the serving angle nearest the hint. (Which one serves
  // only orders later searches: the level sets depend on whether one does.)
  const auto block = [&](int first) {
    first = std::clamp(first, 0, n - 4);
    const std::array<PushOffRange, 4> r = model_.push_off_ranges(first, t);
    int best = -1;
    for (int l = 0; l < 4; ++l) {
      const int k = first + l;
      if (serves(r[static_cast<std::size_t>(l)]) && (best < 0 || std::abs(k - hint) < std::abs(best - hint))) best = k;
    }
    return best;
  };
  int angle = block(hint - 2);
  for (int j = 0; angle < 0; ++j) {
    const int up = hint + 2 + 4 * j, down = hint - 6 - 4 * j;  // the blocks [up, up + 3] and [down, down + 3]
    if (up > n - 1 && down + 3 < 0) break;
    if (up <= n - 1) angle = block(up);
    if (angle < 0 && down + 3 >= 0) angle = block(down);
  }
  return angle;
}

bool Synthesis::pieces_feasible(double lo, double hi, const LevelSets& levels, Search& search) const {
  const double dw = model_.config().disturbance.speed;
  std::vector<int>& hints = search.hints;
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
    const int k = feasible_angle(j, levels, start, search);
    if (k < 0) return false;
    hints[j] = found = k;
  }
  return true;
}

bool Synthesis::goal_invariant() const {
  std::vector<int> hints;
  return goal_invariant(hints);
}

bool Synthesis::goal_invariant(std::vector<int>& hints) const {
  Search search(std::move(hints), pieces_.size());
  const bool invariant = pieces_feasible(goal_[0], goal_[1], LevelSets{{goal_}, false}, search);
  hints = std::move(search.hints);
  return invariant;
}

std::optional<double> Synthesis::grow_down(const LevelSets& levels, Search& search) const {
  const double edge = levels.sets.back()[0], top = levels.sets.back()[1];
  if (edge <= 0.0) return 0.0;
  LevelSets trial = levels;
  trial.sets.push_back({0.0, top});
  const auto feasible = [&](double x) {
    trial.sets.back()[0] = x;
    return pieces_feasible(x, edge, trial, search);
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

std::optional<double> Synthesis::grow_up(const LevelSets& levels, Search& search) const {
  const double smax = model_.config().limits.speed_max;
  const double bottom = levels.sets.back()[0], edge = levels.sets.back()[1];
  const Range previous = levels.sets.size() >= 2 ? levels.sets[levels.sets.size() - 2] : levels.sets.back();
  if (edge >= smax) return smax;
  // `levels` ends with the new set [bottom, previous top]; grow its top.
  LevelSets trial = levels;
  const auto feasible = [&](double x) {
    trial.sets.back() = {bottom, x};
    return pieces_feasible(previous[1], x, trial, search);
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
  Search search({}, pieces_.size());
  if (!pieces_feasible(goal_[0], goal_[1], levels, search)) return levels;
  const double smax = model_.config().limits.speed_max;
  for (int n = 1; n <= options_.max_steps; ++n) {
    const std::optional<double> lo = grow_down(levels, search);
    if (!lo) return levels;
    levels.sets.push_back({*lo, levels.sets.back()[1]});
    const std::optional<double> hi = grow_up(levels, search);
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
