#include "ipwalk/extract.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ipwalk {
namespace {

/// The commands of one run of pieces: a grid angle and the push-offs that
/// serve every piece of the run.
struct Run {
  int first = 0, end = 0;  ///< pieces [first, end)
  int angle = 0;
  PushOffRange push_off;
  double ramp = 0.0;       ///< measured-speed width of the change into this run
  Control<double> control(const WindowModel& m) const {
    return {0.5 * (push_off.lo + push_off.hi), m.angle(angle)};
  }
};

/// The command a share f of the way from a to b (the table's linear blend).
Control<double> blend_of(const Control<double>& a, const Control<double>& b, double f) {
  return {a.push_off + f * (b.push_off - a.push_off), a.step_angle + f * (b.step_angle - a.step_angle)};
}

class Extractor {
 public:
  Extractor(const Synthesis& s, const LevelSets& levels) : s_(s), levels_(levels), m_(s.model()) {
    const std::size_t n = s.pieces().size();
    targets_.resize(n);
    for (std::size_t j = 0; j < n; ++j) targets_[j] = s.targets(j, levels);
    ranges_.assign(n * static_cast<std::size_t>(m_.angles()), std::nullopt);
  }

  /// Push-offs at angle k serving piece j, narrowed by the design's slack.
  const PushOffRange& range(std::size_t j, int k) {
    auto& r = ranges_[j * static_cast<std::size_t>(m_.angles()) + static_cast<std::size_t>(k)];
    if (!r) {
      PushOffRange x = m_.push_off_range(k, targets_[j]);
      x.lo += m_.margins().push_off;
      x.hi -= m_.margins().push_off;
      r = x;
    }
    return *r;
  }

  /// The longest run from piece `first` at each angle, longest first; no
  /// run reaches past `stop`.
  std::vector<Run> runs_from(int first, int stop) {
    std::vector<Run> out;
    for (int k = 0; k < m_.angles(); ++k) {
      Run r{first, first, k, PushOffRange{-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()}};
      for (int j = first; j < stop; ++j) {
        const PushOffRange& x = range(static_cast<std::size_t>(j), k);
        const PushOffRange both{std::max(r.push_off.lo, x.lo), std::min(r.push_off.hi, x.hi)};
        if (both.empty()) break;
        r.push_off = both;
        r.end = j + 1;
      }
      if (r.end > first) out.push_back(r);
    }
    std::stable_sort(out.begin(), out.end(), [](const Run& a, const Run& b) {
      return a.end != b.end ? a.end > b.end : a.push_off.slack() > b.push_off.slack();
    });
    return out;
  }

  /// A single piece no command serves: the angle whose push-off window is
  /// the least empty, so the verifier sees the closest thing.
  Run fallback(int j) {
    Run best{j, j + 1, 0, {}};
    double width = -std::numeric_limits<double>::infinity();
    for (int k = 0; k < m_.angles(); ++k) {
      PushOffRange x = m_.push_off_range(k, targets_[static_cast<std::size_t>(j)]);
      if (x.empty()) continue;
      if (x.hi - x.lo > width) {
        width = x.hi - x.lo;
        best.angle = k;
        best.push_off = x;
      }
    }
    if (!(width > -std::numeric_limits<double>::infinity())) best.push_off = {0.0, 0.0};
    return best;
  }

  /// Whether every blend of two commands serves a measurement at y.
  bool blend_serves(double y_lo, double y_hi, const Control<double>& a, const Control<double>& b) const {
    const auto t = s_.targets(DesignPiece{y_lo, y_hi}, levels_);
    for (double f : {0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0}) {
      if (!(m_.slack(blend_of(a, b, f), t) >= 0.0)) return false;
    }
    return true;
  }

  /// Whether a ramp from a to b over measured speeds [y_lo, y_hi] (the
  /// interpolant between two nodes there) serves every measurement in it:
  /// cut into intervals no wider than half a piece, each checked with its
  /// commands at both ends and in the middle.
  bool ramp_serves(double y_lo, double y_hi, const Control<double>& a, const Control<double>& b) const {
    // A ramp wider than the speed range fits no table (and would be cut
    // into ever more parts: a slope limit of 1e-6).
    if (!(y_hi - y_lo <= m_.config().limits.speed_max)) return false;
    const double piece = s_.pieces().front().hi - s_.pieces().front().lo;
    const int parts = std::max(1, static_cast<int>(std::ceil(2.0 * (y_hi - y_lo) / piece)));
    for (int q = 0; q < parts; ++q) {
      const double f0 = static_cast<double>(q) / parts, f1 = static_cast<double>(q + 1) / parts;
      const auto t = s_.targets(DesignPiece{y_lo + f0 * (y_hi - y_lo), y_lo + f1 * (y_hi - y_lo)}, levels_);
      for (double f : {f0, 0.5 * (f0 + f1), f1}) {
        if (!(m_.slack(blend_of(a, b, f), t) >= 0.0)) return false;
      }
    }
    return true;
  }

  /// Whether the table's linear blend between nodes i and k serves every
  /// measurement in between (checked at points no farther apart than half a piece).
  bool segment_serves(const std::vector<double>& y, const std::vector<Control<double>>& u, std::size_t i,
                      std::size_t k) const {
    const double width = s_.pieces().front().hi - s_.pieces().front().lo;
    const double span = y[k] - y[i];
    const int samples = std::max(2, static_cast<int>(std::ceil(2.0 * span / width)) + 1);
    for (int q = 0; q < samples; ++q) {
      const double f = static_cast<double>(q) / (samples - 1);
      const double at = y[i] + f * span;
      if (!(m_.slack(blend_of(u[i], u[k], f), s_.targets(DesignPiece{at, at}, levels_)) >= 0.0)) return false;
    }
    return true;
  }

 private:
  const Synthesis& s_;
  const LevelSets& levels_;
  const WindowModel& m_;
  std::vector<std::vector<SpeedTarget<double>>> targets_;
  std::vector<std::optional<PushOffRange>> ranges_;
};

/// Pieces held at an end of their push-offs (-1 the low end, +1 the high
/// end, 0 free): with `attain_from`, those whose window starts or ends at the
/// target and those at the goal's floor and ceiling.
std::vector<int> held_pieces(const Synthesis& synthesis, const ExtractOptions& options) {
  const auto& pieces = synthesis.pieces();
  std::vector<int> held(pieces.size(), 0);
  if (!options.attain_from) return held;
  const double dw = synthesis.model().config().disturbance.speed, piece = pieces.front().hi - pieces.front().lo;
  const SynthesisOptions& so = synthesis.options();
  const Range& goal = synthesis.goal();
  const auto hold = [&](double measured, int end) {
    for (std::size_t j = 0; j < pieces.size(); ++j) {
      if (pieces[j].lo <= measured && measured < pieces[j].hi && held[j] == 0) held[j] = end;
    }
  };
  const double floor = goal[0] + so.ring_margin + so.entry_inset[0] + 2 * piece;
  const double ceiling = goal[1] - so.ring_margin - so.entry_inset[1] - 2 * piece;
  hold(*options.attain_from + dw, -1);  // its window starts at the target
  hold(*options.attain_from - dw, +1);  // ... ends at it
  if (floor + 2 * dw <= goal[1]) hold(floor + dw, -1);
  if (ceiling - 2 * dw >= goal[0]) hold(ceiling - dw, +1);
  return held;
}

/// The measured-speed width of a change of command from a to b: `blend`, or
/// wider where a slope limit asks (with a thousandth to spare for rounding).
double ramp_width(double blend, const SlopeLimits& slopes, const Control<double>& a, const Control<double>& b) {
  double w = blend;
  if (slopes.push_off) w = std::max(w, 1.001 * std::abs(b.push_off - a.push_off) / *slopes.push_off);
  if (slopes.step_angle) w = std::max(w, 1.001 * std::abs(b.step_angle - a.step_angle) / *slopes.step_angle);
  return w;
}

/// Greedy longest runs; at each change, the longest run whose blend with the
/// previous command serves the measurements around the change. Counts the
/// pieces no run serves and the blends not confirmed into `out`.
std::vector<Run> greedy_runs(const Synthesis& synthesis, Extractor& x, const std::vector<int>& held, double blend,
                             const SlopeLimits& slopes, ExtractedTable& out) {
  const WindowModel& model = synthesis.model();
  const auto& pieces = synthesis.pieces();
  const int n = static_cast<int>(pieces.size());
  const auto next_held = [&](int from) {
    int j = from;
    while (j < n && held[static_cast<std::size_t>(j)] == 0) ++j;
    return j;
  };
  std::vector<Run> runs;
  for (int first = 0; first < n;) {
    const int hold = held[static_cast<std::size_t>(first)];
    std::vector<Run> candidates = x.runs_from(first, hold != 0 ? first + 1 : next_held(first));
    if (hold != 0) {
      // One piece, its command at the end of its push-offs.
      for (Run& r : candidates) r.push_off.lo = r.push_off.hi = hold < 0 ? r.push_off.lo : r.push_off.hi;
    }
    Run chosen = candidates.empty() ? x.fallback(first) : candidates.front();
    if (candidates.empty()) ++out.unserved;
    if (!runs.empty() && !candidates.empty()) {
      const double at = pieces[static_cast<std::size_t>(first)].lo;
      const Control<double> previous = runs.back().control(model);
      const auto serves = std::find_if(candidates.begin(), candidates.end(), [&](const Run& r) {
        const double w = ramp_width(blend, slopes, previous, r.control(model));
        return w == blend ? x.blend_serves(at - 0.5 * blend, at + 0.5 * blend, previous, r.control(model))
                          : x.ramp_serves(at - 0.5 * w, at + 0.5 * w, previous, r.control(model));
      });
      if (serves != candidates.end()) chosen = *serves;
      else ++out.rough_blends;
    }
    chosen.ramp = runs.empty() ? blend : ramp_width(blend, slopes, runs.back().control(model), chosen.control(model));
    runs.push_back(chosen);
    first = chosen.end;
  }
  return runs;
}

/// A table's nodes: speeds, commands, and whether a node must stay.
struct Nodes {
  std::vector<double> y;
  std::vector<Control<double>> u;
  std::vector<char> kept;  ///< nodes of held pieces stay
  void push(double at, const Control<double>& c, char keep) {
    y.push_back(at);
    u.push_back(c);
    kept.push_back(keep);
  }
  void erase(std::size_t i) {
    const auto at = static_cast<std::ptrdiff_t>(i);
    y.erase(y.begin() + at);
    u.erase(u.begin() + at);
    kept.erase(kept.begin() + at);
  }
};

/// Each run's command at both of its ends, the change between runs over its
/// ramp around the pieces' common edge (a run shorter than its ramps gets
/// one node, in the middle); then the nodes whose neighbours' blend serves
/// every measurement between them removed. Nodes out of order (runs far
/// shorter than their ramps) are left for the caller to refuse.
Nodes run_nodes(const Synthesis& synthesis, Extractor& x, const std::vector<Run>& runs, const std::vector<int>& held) {
  const WindowModel& model = synthesis.model();
  const auto& pieces = synthesis.pieces();
  const double smax = model.config().limits.speed_max;
  Nodes nodes;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const Control<double> c = runs[r].control(model);
    double start = r == 0 ? 0.0 : pieces[static_cast<std::size_t>(runs[r].first)].lo + 0.5 * runs[r].ramp;
    double end = r + 1 == runs.size() ? smax : pieces[static_cast<std::size_t>(runs[r].end)].lo - 0.5 * runs[r + 1].ramp;
    if (end < start && r > 0 && r + 1 < runs.size()) start = end = 0.5 * (start + end);
    const char keep = held[static_cast<std::size_t>(runs[r].first)] != 0;
    nodes.push(start, c, keep);
    if (end > start) nodes.push(end, c, keep);
  }
  for (bool removed = true; removed;) {
    removed = false;
    for (std::size_t i = 1; i + 1 < nodes.y.size(); ++i) {
      if (!nodes.kept[i] && x.segment_serves(nodes.y, nodes.u, i - 1, i + 1)) {
        nodes.erase(i);
        removed = true;
      }
    }
  }
  return nodes;
}

}  // namespace

std::optional<ExtractedTable> extract_table(const Synthesis& synthesis, const LevelSets& levels,
                                            const ExtractOptions& options) {
  const WindowModel& model = synthesis.model();
  const auto& pieces = synthesis.pieces();
  const double blend = options.blend_width > 0.0 ? options.blend_width : 0.25 * (pieces.front().hi - pieces.front().lo);
  Extractor x(synthesis, levels);
  ExtractedTable out{ControllerTable({0.0, 1.0}, {0.0, 0.0}, {0.0, 0.0}), 0, 0, 0};
  const std::vector<int> held = options.slopes.any() ? std::vector<int>(pieces.size(), 0) : held_pieces(synthesis, options);
  std::vector<Run> runs = greedy_runs(synthesis, x, held, blend, options.slopes, out);
  const double smax = model.config().limits.speed_max;
  if (std::any_of(runs.begin(), runs.end(), [&](const Run& r) { return !(r.ramp <= smax); })) {
    // A ramp wider than the speed range (a tiny limit, or a change to an
    // unserved piece's fallback command): this extraction cannot keep the
    // slopes. The closest table, with the usual blends, is built and refused.
    out.slopes_kept = false;
    for (Run& r : runs) r.ramp = blend;
  }
  out.runs = static_cast<int>(runs.size());
  Nodes nodes = run_nodes(synthesis, x, runs, held);
  if (static_cast<int>(nodes.y.size()) > options.max_nodes) return std::nullopt;
  if (!std::is_sorted(nodes.y.begin(), nodes.y.end()) ||
      std::adjacent_find(nodes.y.begin(), nodes.y.end()) != nodes.y.end() || nodes.y.front() != 0.0 ||
      nodes.y.back() != smax) {
    // Ramps wider than the runs between them, or reaching past an end of
    // the speed range: this extraction does not keep the slopes; the nodes
    // in order, for the closest table.
    out.slopes_kept = false;
    std::vector<std::size_t> order;
    for (std::size_t i = 0; i < nodes.y.size(); ++i) {
      if (order.empty() || nodes.y[i] > nodes.y[order.back()]) order.push_back(i);
    }
    Nodes kept;
    for (std::size_t i : order) kept.push(nodes.y[i], nodes.u[i], nodes.kept[i]);
    nodes = kept;
  }
  std::vector<double> p, phi;
  for (const Control<double>& c : nodes.u) {
    p.push_back(std::clamp(c.push_off, 0.0, model.config().limits.push_off_max));
    phi.push_back(std::clamp(c.step_angle, 0.0, model.config().limits.step_angle_max));
  }
  out.table = ControllerTable(nodes.y, p, phi, "extracted table");
  out.slopes_kept = out.slopes_kept && options.slopes.kept_by(out.table);
  return out;
}

}  // namespace ipwalk
