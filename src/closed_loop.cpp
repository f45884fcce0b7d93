#include "ipwalk/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ipwalk/detail/parallel.hpp"

namespace ipwalk {
namespace {

using R = OutwardRounding;

constexpr double kInfinity = std::numeric_limits<double>::infinity();
/// Tables of at most this many pieces have them all prepared up front.
constexpr std::size_t kEagerPieces = 4096;
/// Windows of at most this many pieces take them one by one; so do tree
/// nodes of at most this many before their box is prepared, through their
/// outlines (cheap; a box costs as much to prepare as a piece).
constexpr std::size_t kFewPieces = 64;

/// The index just past the run of table segments from cuts[i] that can be
/// one piece: no wider than `width`, and with commands so nearly on one
/// straight line (slopes within `push_tol` / `angle_tol` per run width) that
/// the interpolant stays within those of the chord. segment() encloses the
/// true distance from the chord.
std::size_t straight_run(const ControllerTable& table, const std::vector<double>& cuts, std::size_t i, double width,
                         double push_tol, double angle_tol) {
  const auto& speeds = table.speeds();
  double push_min = kInfinity, push_max = -kInfinity, angle_min = kInfinity, angle_max = -kInfinity;
  std::size_t j = i + 1;
  for (; j < cuts.size(); ++j) {
    const double a = cuts[j - 1], b = cuts[j];
    if (b - cuts[i] > width && j > i + 1) break;
    // Slopes of the table's own segment under [a, b].
    const std::size_t k = table.segment(0.5 * (a + b));
    const double span = speeds[k + 1] - speeds[k];
    const bool inside = a >= speeds.front() && b <= speeds.back();
    const double push_slope = inside ? (table.push_off()[k + 1] - table.push_off()[k]) / span : 0.0;
    const double angle_slope = inside ? (table.step_angle()[k + 1] - table.step_angle()[k]) / span : 0.0;
    push_min = std::min(push_min, push_slope), push_max = std::max(push_max, push_slope);
    angle_min = std::min(angle_min, angle_slope), angle_max = std::max(angle_max, angle_slope);
    const double run = b - cuts[i];
    if (j > i + 1 && !((push_max - push_min) * run <= push_tol && (angle_max - angle_min) * run <= angle_tol)) break;
  }
  return j - 1 > i ? j - 1 : i + 1;
}

/// Measured-speed pieces of [lo, hi]: split at the table nodes inside (where
/// the commands bend: runs of nearly collinear segments no wider than `width`
/// are one), then each run into pieces no wider than `width` (four times that
/// where the command is constant) and across which the commands change by at
/// most `step` of the actuation errors. At most `max_pieces` per run.
std::vector<Range> measured_pieces(const ControllerTable& table, const Disturbance& d, double lo, double hi,
                                   double width, double step, int max_pieces) {
  std::vector<double> cuts = {lo};
  for (double node : table.speeds())
    if (node > lo && node < hi) cuts.push_back(node);
  cuts.push_back(hi);
  const double push_tol = step * d.push_off / 64.0, angle_tol = step * d.step_angle / 64.0;
  std::vector<Range> pieces;
  for (std::size_t s = 0, next = 0; s + 1 < cuts.size(); s = next) {
    next = std::isfinite(width) ? straight_run(table, cuts, s, width, push_tol, angle_tol) : s + 1;
    const double a = cuts[s];
    const double b = cuts[next];
    const ControlHull h = table.hull(a, b);
    // A constant command needs no splitting for its own sake: its pieces only
    // bound the true speeds their decisions cover (four widths).
    const bool constant = boost::numeric::width(h.push_off) <= 1e-12 * (1.0 + boost::numeric::norm(h.push_off)) &&
                          boost::numeric::width(h.step_angle) <= 1e-12 * (1.0 + boost::numeric::norm(h.step_angle));
    double n_command = 0.0;
    if (d.push_off > 0.0) n_command = std::max(n_command, boost::numeric::width(h.push_off) / (step * d.push_off));
    if (d.step_angle > 0.0) n_command = std::max(n_command, boost::numeric::width(h.step_angle) / (step * d.step_angle));
    const double n_real = std::max((b - a) / (constant ? 4.0 * width : width), n_command);
    const int n = std::clamp(static_cast<int>(std::ceil(std::isfinite(n_real) ? n_real : 1.0)), 1, max_pieces);
    for (int k = 0; k < n; ++k)
      pieces.push_back({k == 0 ? a : a + (b - a) * k / n, k == n - 1 ? b : a + (b - a) * (k + 1) / n});
  }
  return pieces;
}

/// One box of commands holding every applied input of two: the spread of the
/// commands moves into the errors (applied = lowest command + error), so the
/// box is a constant command, bounded on the faces of its errors.
CommandSegment box_of(const CommandSegment& a, const CommandSegment& b) {
  using boost::numeric::hull;
  const auto spread_into = [](const Interval& command, const Interval& error) {
    return Interval(error.lower(), R::up(error.upper() + R::up(command.upper() - command.lower())));
  };
  const Interval push = hull(hull(a.start.push_off, a.end.push_off), hull(b.start.push_off, b.end.push_off));
  const Interval angle = hull(hull(a.start.step_angle, a.end.step_angle), hull(b.start.step_angle, b.end.step_angle));
  CommandSegment box;
  box.start = box.end = Control<Interval>{Interval(push.lower()), Interval(angle.lower())};
  box.push_error = spread_into(push, hull(a.push_error, b.push_error));
  box.angle_error = spread_into(angle, hull(a.angle_error, b.angle_error));
  box.leg_length = hull(a.leg_length, b.leg_length);
  return box;
}

/// Merges `quick` into `all` where it proves its steps fall-free with next
/// speeds inside those `all` already holds (true), which changes no bound on
/// the next speeds and no status (its margins are positive, their tops
/// unbounded); else leaves `all` as it is (false).
bool merged_if_inside(const StepEnclosure& quick, StepEnclosure& all) {
  // (Written so that a NaN bound is never inside.)
  const bool inside = quick.next_empty() || (quick.next_lo >= all.next_lo && quick.next_hi <= all.next_hi);
  if (all.next_empty() || !quick.fall_free() || !inside) return false;
  all.merge(quick);
  return true;
}

/// Adds the steps from true speeds `speed` under positions `position` of a
/// piece to `all`: its outline where that adds nothing (most pieces of a
/// window, once the first has bounded the next speeds), else its enclosure.
void merge_steps(const SegmentEnclosure& piece, const Interval& speed, const Interval& position, StepEnclosure& all) {
  if (!merged_if_inside(piece.outline(speed), all)) all.merge(piece.enclose(speed, position));
}

}  // namespace

ClosedLoop::ClosedLoop(const Config& config, const ControllerTable& table, const ClosedLoopOptions& options)
    : config_(config), table_(table), options_(options) {
  const Disturbance& d = config.disturbance;
  const double width = options.measured_piece > 0.0 ? options.measured_piece
                       : d.speed > 0.0              ? d.speed / 4.0
                                                    : std::numeric_limits<double>::infinity();
  const double smax = config.limits.speed_max;
  std::vector<Piece> pieces;
  for (const auto& [lo, hi] : measured_pieces(table, d, R::down(-d.speed), R::up(smax + d.speed), width,
                                              options.control_step, options.max_pieces)) {
    pieces.push_back({lo, hi, segment(lo, hi), std::make_unique<Lazy>()});
  }
  levels_.push_back(std::move(pieces));
  // A few thousand pieces are each needed by some cell: prepared up front, in
  // parallel (cells asking for the same piece at once would wait for each
  // other). More, and boxes, are prepared when first asked for (many never
  // are); boxes wider than a cell's window (2 dw and the cell) are never used.
  if (eager()) {
    detail::parallel_for(levels_.front().size(), options.threads, [&](std::size_t k) { prepared(levels_.front()[k]); });
  }
  build_runs(3.0 * d.speed);
}

bool ClosedLoop::eager() const { return levels_.front().size() <= kEagerPieces; }

const SegmentEnclosure* ClosedLoop::prepared(const Piece& p) const {
  if (!p.lazy) return nullptr;
  evaluations_.fetch_add(1, std::memory_order_relaxed);
  std::call_once(p.lazy->once, [&] {
    if (std::chrono::steady_clock::now() > options_.deadline) return;  // left unprepared: unknown
    const Disturbance& d = config_.disturbance;
    const double smax = config_.limits.speed_max;
    // Every true speed a measurement in [lo, hi] can come from.
    const Interval speeds(std::max(0.0, R::down(p.lo - d.speed)), std::min(smax, R::up(p.hi + d.speed)));
    // Floors and outlines where every piece is prepared anyway (they save
    // enclosures of the pieces); a larger table's cells mostly take boxes whole.
    p.lazy->enclosure.emplace(p.command, config_.walker, speeds, 4, eager());
  });
  return p.lazy->enclosure ? &*p.lazy->enclosure : nullptr;
}

std::size_t ClosedLoop::enclosures_built() const {
  std::size_t built = 0;
  for (const std::vector<Piece>& level : levels_)
    for (const Piece& p : level) built += p.lazy && p.lazy->enclosure ? 1 : 0;
  return built;
}

void ClosedLoop::build_runs(double widest) {
  while (levels_.back().size() > 1) {
    const std::vector<Piece>& below = levels_.back();
    std::vector<Piece> level;
    bool usable = false;
    for (std::size_t i = 0; i < below.size(); i += 2) {
      const Piece& a = below[i];
      const bool pair = i + 1 < below.size();
      const Piece& b = pair ? below[i + 1] : a;
      // A box of one piece is that piece: never used whole.
      const bool whole = pair && b.hi - a.lo <= widest;
      level.push_back({a.lo, b.hi, pair ? box_of(a.command, b.command) : a.command,
                       whole ? std::make_unique<Lazy>() : nullptr});
      usable = usable || whole;
    }
    if (!usable) return;
    levels_.push_back(std::move(level));
  }
}

CommandSegment ClosedLoop::segment(double lo, double hi) const {
  const Disturbance& d = config_.disturbance;
  const auto& speeds = table_.speeds();
  CommandSegment s;
  s.start = table_.at(Interval(lo));
  s.end = table_.at(Interval(hi));
  // The robot interpolates in the table's arithmetic: a few roundings away
  // from the exact interpolant (none where the table clamps to a node's value). A
  // piece over several table segments also holds how far the interpolant
  // leaves the straight line between its ends (at the nodes inside).
  double push_rounding = 0.0, angle_rounding = 0.0;
  if (hi > speeds.front() && lo < speeds.back()) {
    const std::size_t first = table_.segment(std::max(lo, speeds.front()));
    const std::size_t last = table_.segment(std::min(hi, speeds.back()));
    // In the table's arithmetic (double, or float for the float header).
    push_rounding = table_.node_rounding(table_.push_off(), first, last + 1);
    angle_rounding = table_.node_rounding(table_.step_angle(), first, last + 1);
    const Interval span = Interval(hi) - Interval(lo);
    double push_chord = 0.0, angle_chord = 0.0;
    for (std::size_t k = first; k <= last + 1; ++k) {
      if (!(speeds[k] > lo && speeds[k] < hi)) continue;
      const Interval position = (Interval(speeds[k]) - Interval(lo)) / span;
      const Interval push = Interval(table_.push_off()[k]) - (s.start.push_off + position * (s.end.push_off - s.start.push_off));
      const Interval angle =
          Interval(table_.step_angle()[k]) - (s.start.step_angle + position * (s.end.step_angle - s.start.step_angle));
      push_chord = std::max(push_chord, boost::numeric::norm(push));
      angle_chord = std::max(angle_chord, boost::numeric::norm(angle));
    }
    push_rounding = R::up(push_rounding + push_chord);
    angle_rounding = R::up(angle_rounding + angle_chord);
  }
  const double dp = R::up(d.push_off + push_rounding), dphi = R::up(d.step_angle + angle_rounding);
  s.push_error = Interval(-dp, dp);
  s.angle_error = Interval(-dphi, dphi);
  s.leg_length = Interval(config_.walker.leg_length) + Interval(-d.leg_length, d.leg_length);
  return s;
}

std::optional<Interval> ClosedLoop::true_speeds(double lo, double hi, double y0, double y1) const {
  const double dw = config_.disturbance.speed;
  const double w0 = std::max({lo, 0.0, R::down(y0 - dw)});
  const double w1 = std::min(hi, R::up(y1 + dw));
  if (w0 > w1) return std::nullopt;
  return Interval(w0, w1);
}

bool ClosedLoop::gather(std::size_t level, std::size_t index, double lo, double hi, StepEnclosure& all) const {
  const Piece& p = levels_[level][index];
  const std::optional<Interval> speeds = true_speeds(lo, hi, p.lo, p.hi);
  if (!speeds) return true;
  const Interval& speed = *speeds;
  if (level == 0) {
    const SegmentEnclosure* enclosure = prepared(p);
    if (!enclosure) return false;  // not prepared (time limit): unknown
    merge_steps(*enclosure, speed, Interval(0.0, 1.0), all);
    return true;
  }
  if (all.next_empty()) return gather_below(level, index, lo, hi, all);
  // The outlines of a few pieces cost less than preparing their box, where
  // the pieces are prepared anyway (a table of at most kEagerPieces; larger
  // ones prepare only the pieces a cell cannot do without): where each adds
  // nothing, neither would the box.
  if (eager() && (std::size_t{1} << level) <= kFewPieces && outlines_inside(level, index, lo, hi, all)) return true;
  const SegmentEnclosure* box = prepared(p);
  if (box) {
    // The box whole, where it adds nothing but proved fall-free steps: its
    // outline, else its enclosure.
    if (merged_if_inside(box->outline(speed), all) || merged_if_inside(box->enclose(speed), all)) return true;
  }
  return gather_below(level, index, lo, hi, all);
}

bool ClosedLoop::gather_below(std::size_t level, std::size_t index, double lo, double hi, StepEnclosure& all) const {
  const std::vector<Piece>& below = levels_[level - 1];
  for (std::size_t c = 2 * index; c < std::min(2 * index + 2, below.size()); ++c) {
    if (!gather(level - 1, c, lo, hi, all)) return false;
  }
  return true;
}

bool ClosedLoop::outlines_inside(std::size_t level, std::size_t index, double lo, double hi, StepEnclosure& all) const {
  const std::vector<Piece>& pieces = levels_.front();
  const std::size_t end = std::min((index + 1) << level, pieces.size());
  for (std::size_t i = index << level; i < end; ++i) {
    const std::optional<Interval> speeds = true_speeds(lo, hi, pieces[i].lo, pieces[i].hi);
    if (!speeds) continue;
    const SegmentEnclosure* enclosure = prepared(pieces[i]);
    if (!enclosure || !merged_if_inside(enclosure->outline(*speeds), all)) return false;
  }
  return true;
}

CellEnclosure ClosedLoop::enclose_once(double lo, double hi) const {
  const double dw = config_.disturbance.speed;
  const double window_lo = R::down(lo - dw), window_hi = R::up(hi + dw);
  const std::vector<Piece>& pieces = levels_.front();
  // The pieces that reach into the window: [first, last).
  const auto by_hi = [](const Piece& p, double y) { return p.hi < y; };
  const auto by_lo = [](double y, const Piece& p) { return y < p.lo; };
  std::size_t first = std::lower_bound(pieces.begin(), pieces.end(), window_lo, by_hi) - pieces.begin();
  std::size_t last = std::upper_bound(pieces.begin() + first, pieces.end(), window_hi, by_lo) - pieces.begin();
  StepEnclosure all;
  // A piece that sticks out of the window: only the part of it (its position
  // s along the piece) that this cell's measurements reach.
  const auto clipped = [&](const Piece& p) {
    const double y0 = std::max(p.lo, window_lo), y1 = std::min(p.hi, window_hi);
    const std::optional<Interval> speeds = true_speeds(lo, hi, y0, y1);
    if (!speeds) return true;
    const SegmentEnclosure* enclosure = prepared(p);
    if (!enclosure) return false;
    const Interval span = Interval(p.hi) - Interval(p.lo);
    const Interval from = (Interval(y0) - Interval(p.lo)) / span, to = (Interval(y1) - Interval(p.lo)) / span;
    const Interval position(std::clamp(from.lower(), 0.0, 1.0), std::clamp(to.upper(), 0.0, 1.0));
    merge_steps(*enclosure, *speeds, position, all);
    return true;
  };
  // The ends first: they bound the next speeds the boxes between must stay within.
  // Once the steps are neither all fall-free nor all falling, no more of
  // them can change that: the cell is undecided (its next speeds unbounded).
  const auto decided = [&] { return all.fall_free() || all.falls(); };
  const CellEnclosure undecided{false, false, 0.0, kInfinity};
  const auto add = [&](std::size_t level, std::size_t i) { return gather(level, i, lo, hi, all) && decided(); };
  if (first < last && pieces[first].lo < window_lo && !(clipped(pieces[first++]) && decided())) return undecided;
  if (first < last && pieces[last - 1].hi > window_hi && !(clipped(pieces[--last]) && decided())) return undecided;
  // The pieces wholly inside, as the fewest nodes of the tree that cover
  // them (a few pieces one by one: their boxes would cost more than they save).
  const bool few = last - first <= kFewPieces;
  for (std::size_t level = 0, l = first, r = last; l < r; ++level, l /= 2, r /= 2) {
    if (few || level + 1 == levels_.size()) {
      for (std::size_t i = l; i < r; ++i)
        if (!add(level, i)) return undecided;
      break;
    }
    if (l % 2 == 1 && !add(level, l++)) return undecided;
    if (r % 2 == 1 && !add(level, --r)) return undecided;
  }
  return {all.fall_free(), all.falls(), all.next_lo, all.next_hi};
}

CellEnclosure ClosedLoop::enclose_bisecting(double lo, double hi, int depth_left) const {
  const CellEnclosure e = enclose_once(lo, hi);
  if (e.fall_free || e.falls_somewhere || depth_left <= 0) return e;
  const double mid = 0.5 * (lo + hi);
  const CellEnclosure a = enclose_bisecting(lo, mid, depth_left - 1);
  const CellEnclosure b = enclose_bisecting(mid, hi, depth_left - 1);
  const auto lower = [](double x, double y) { return std::isnan(x) || std::isnan(y) ? 0.0 : std::min(x, y); };
  const auto upper = [](double x, double y) {
    return std::isnan(x) || std::isnan(y) ? std::numeric_limits<double>::infinity() : std::max(x, y);
  };
  return {a.fall_free && b.fall_free, a.falls_somewhere || b.falls_somewhere, lower(a.next_lo, b.next_lo),
          upper(a.next_hi, b.next_hi)};
}

CellEnclosure ClosedLoop::enclose(double lo, double hi) const {
  return enclose_bisecting(lo, hi, options_.cell_bisections);
}

}  // namespace ipwalk
