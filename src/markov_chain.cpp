// Construction of the interval Markov chain (markov.hpp): sub-box
// enclosures of the closed-loop step and their classification.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <tuple>

#include "ipwalk/closed_loop.hpp"
#include "ipwalk/detail/markov_chain.hpp"
#include "ipwalk/detail/markov_linear.hpp"
#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

using R = OutwardRounding;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// The quantities whose extremes over a box's angle and leg-length errors a
/// frame locates: the squared next speed (eq. 3), the push-off thresholds of
/// fall_back, heel_strike, flight_late, and eq. 4's margin.
enum Quantity { kSquared = 0, kFallBack, kStrike, kLift, kEarly, kQuantityCount };

/// One sub-box without its push-off error. Where the applied angle lies in
/// (0, 45 deg), every quantity is monotone in the true speed (and the push-
/// off) with known signs; in the angle and the leg length the sign of each
/// quantity's slope over the whole box (SlopeInterval) picks the corner of
/// its minimum and maximum, or keeps the interval where it stays undecided.
/// Each extreme is then one evaluation on the geometry of that corner.
struct Frame {
  Interval command, angle, leg;
  bool monotone = false;
  double slow_speed = 0.0, fast_speed = 0.0;
  std::array<std::array<int, 2>, kQuantityCount> corner{};  ///< per quantity, min / max: angle end * 3 + leg end
  std::array<StepGeometry<Interval>, 9> geometry;
  std::array<Swing<Interval>, 9> slow, fast;
  std::array<bool, 9> ready{};
  const StepGeometry<Interval>& g(Quantity q, int extreme) const { return geometry[index(q, extreme)]; }
  const Swing<Interval>& slow_at(Quantity q, int extreme) const { return slow[index(q, extreme)]; }
  const Swing<Interval>& fast_at(Quantity q, int extreme) const { return fast[index(q, extreme)]; }
  std::size_t index(Quantity q, int extreme) const { return static_cast<std::size_t>(corner[q][static_cast<std::size_t>(extreme)]); }
};

/// End of an interval where a quantity with slope `d` is least (extreme 0)
/// or greatest (1): 0 low, 1 high, 2 undecided (the whole interval).
int end_of(const Interval& d, int extreme) {
  if (d.lower() >= 0.0) return extreme == 0 ? 0 : 1;
  if (d.upper() <= 0.0) return extreme == 0 ? 1 : 0;
  return 2;
}

Interval part(const Interval& x, int end) { return end == 0 ? Interval(x.lower()) : end == 1 ? Interval(x.upper()) : x; }

/// The geometry of an angle and leg-length box, memoised per thread (a pure
/// function of its inputs: the result does not depend on the thread count).
/// Neighbouring bins and boxes of a table's constant runs share corners.
const StepGeometry<Interval>& cached_geometry(const Interval& angle, const Interval& leg, const Walker& walker) {
  struct Entry {
    std::array<double, 6> key{};
    bool used = false;
    StepGeometry<Interval> geometry;
  };
  static thread_local std::vector<Entry> cache(4096);
  const std::array<double, 6> key = {angle.lower(), angle.upper(), leg.lower(), leg.upper(), walker.gravity, walker.mass};
  std::size_t h = 1469598103934665603ULL;
  for (double k : key) h = (h ^ std::hash<double>{}(k)) * 1099511628211ULL;
  Entry& e = cache[h % cache.size()];
  if (!e.used || e.key != key) e = {key, true, step_geometry(angle, leg, walker)};
  return e.geometry;
}

/// Interval slopes in the applied angle (slot 0) and the true leg length (1).
using Slope = ceres::Jet<Interval, 2>;

void decide_corners(Frame& f, const Config& config, const Interval& speed, const Interval& push) {
  const StepGeometry<Slope> g = step_geometry(Slope(f.angle, 0), Slope(f.leg, 1), config.walker);
  const Swing<Slope> s = swing_down(Slope(speed), g);  // eq. 1
  const std::array<Slope, kQuantityCount> q = {
      squared_speed_next(speed_after_strike(s, Slope(push), g), g),  // eqs. 2-3
      push_off_for(s, g.fall_back_limit, g), heel_strike_push_limit(s, g),   // eqs. 6 lower, 5
      push_off_for(s, g.flight_limit, g), flight_early_margin(s, g)};        // eqs. 6 upper, 4
  for (int k = 0; k < kQuantityCount; ++k)
    for (int e = 0; e < 2; ++e) f.corner[k][e] = end_of(q[k].v[0], e) * 3 + end_of(q[k].v[1], e);
  // The squared next speed's maximum on a corner needs w+ >= 0 everywhere,
  // which a negative applied push-off does not give.
  if (!(push.lower() >= 0.0)) f.corner[kSquared][1] = 2 * 3 + 2;
  for (const auto& c : f.corner)
    for (int idx : c) {
      const auto i = static_cast<std::size_t>(idx);
      if (f.ready[i]) continue;
      f.geometry[i] = cached_geometry(part(f.angle, idx / 3), part(f.leg, idx % 3), config.walker);
      f.slow[i] = swing_down(Interval(f.slow_speed), f.geometry[i]);
      f.fast[i] = swing_down(Interval(f.fast_speed), f.geometry[i]);
      f.ready[i] = true;
    }
}

Frame frame_of(const Config& config, const ControllerTable& table, const Interval& speed, const DisturbanceBox& box) {
  const Interval measured = speed + box.speed;  // eq. 10
  const ControlHull hull = table.hull(measured.lower(), measured.upper());
  Frame f;
  f.command = hull.push_off;
  f.angle = hull.step_angle + box.step_angle;                              // eq. 9
  f.leg = Interval(config.walker.leg_length) + box.leg_length;             // eq. 7
  f.monotone = monotone_angle(f.angle);
  f.slow_speed = speed.lower();
  f.fast_speed = speed.upper();
  if (f.monotone) {
    decide_corners(f, config, speed, f.command + box.push_off);
  } else {
    f.corner = {};
    for (auto& c : f.corner) c = {8, 8};
    f.geometry[8] = cached_geometry(f.angle, f.leg, config.walker);
    f.slow[8] = swing_down(Interval(f.slow_speed), f.geometry[8]);
    f.fast[8] = swing_down(Interval(f.fast_speed), f.geometry[8]);
  }
  return f;
}

/// Least next speed of a fall-free step with applied push-off >= p (monotone
/// frames: w+ rises with the speed and the push-off, eq. 2; w_next with w+).
double next_lower(const Frame& f, double p) {
  const StepGeometry<Interval>& g = f.g(kSquared, 0);
  const Interval plus = speed_after_strike(f.slow_at(kSquared, 0), Interval(p), g);               // eq. 2
  const Interval squared = squared_speed_next(Interval(std::max(0.0, plus.lower())), g);           // eq. 3
  if (std::isnan(squared.lower())) return 0.0;
  return squared.lower() <= 0.0 ? 0.0 : sqrt(Interval(squared.lower())).lower();
}

/// Greatest next speed of a fall-free step with applied push-off <= p; -inf
/// when no step can be fall-free.
double next_upper(const Frame& f, double p) {
  const StepGeometry<Interval>& g = f.g(kSquared, 1);
  const Interval plus = speed_after_strike(f.fast_at(kSquared, 1), Interval(p), g);
  if (std::isnan(plus.upper())) return kInf;
  if (!(plus.upper() > 0.0)) return -kInf;
  const Interval squared = squared_speed_next(Interval(plus.upper()), g);
  if (std::isnan(squared.upper())) return kInf;
  return squared.upper() > 0.0 ? sqrt(Interval(squared.upper())).upper() : -kInf;
}

/// A threshold's range over the box: `decreasing` in the true speed or not.
Interval threshold(const Frame& f, Quantity q, bool decreasing,
                   Interval (*value)(const Swing<Interval>&, const StepGeometry<Interval>&)) {
  const Swing<Interval>& lo_swing = decreasing ? f.fast_at(q, 0) : f.slow_at(q, 0);
  const Swing<Interval>& hi_swing = decreasing ? f.slow_at(q, 1) : f.fast_at(q, 1);
  const double lo = value(lo_swing, f.g(q, 0)).lower(), hi = value(hi_swing, f.g(q, 1)).upper();
  return std::isnan(lo) || std::isnan(hi) ? Interval(-kInf, kInf) : Interval(lo, hi);
}

Interval fall_back_push(const Swing<Interval>& s, const StepGeometry<Interval>& g) { return push_off_for(s, g.fall_back_limit, g); }
Interval strike_push(const Swing<Interval>& s, const StepGeometry<Interval>& g) { return heel_strike_push_limit(s, g); }
Interval lift_push(const Swing<Interval>& s, const StepGeometry<Interval>& g) { return push_off_for(s, g.flight_limit, g); }
Interval early_margin(const Swing<Interval>& s, const StepGeometry<Interval>& g) { return flight_early_margin(s, g); }

StepEnclosure enclose_monotone(const Frame& f, double p_lo, double p_hi) {
  StepEnclosure e;
  const auto set = [&](FailureMode m, double least, double most) {
    e.margin_lo[static_cast<std::size_t>(m)] = least;
    e.margin_hi[static_cast<std::size_t>(m)] = most;
  };
  // Each margin from its threshold on the applied push-off: the sign is all
  // that a classification uses, and it is exact (eqs. 4-6).
  const Interval fb = threshold(f, kFallBack, true, fall_back_push), hs = threshold(f, kStrike, false, strike_push);
  const Interval fl = threshold(f, kLift, true, lift_push), fe = threshold(f, kEarly, true, early_margin);
  set(FailureMode::flight_early, fe.lower(), fe.upper());
  set(FailureMode::heel_strike, R::down(hs.lower() - p_hi), R::up(hs.upper() - p_lo));
  set(FailureMode::flight_late, R::down(fl.lower() - p_hi), R::up(fl.upper() - p_lo));
  set(FailureMode::fall_back, R::down(p_lo - fb.upper()), R::up(p_hi - fb.lower()));
  const double a = next_lower(f, p_lo), b = next_upper(f, p_hi);
  if (e.margin_hi[static_cast<std::size_t>(FailureMode::fall_back)] > 0.0 && a <= b) {
    e.next_lo = a;
    e.next_hi = b;
  }
  return e;
}

/// Natural interval extension of the whole step (angles outside (0, 45 deg)).
StepEnclosure enclose_natural(const Frame& f, const Interval& speed, const Interval& push_error) {
  const Step<Interval> s = step(speed, f.command + push_error, f.geometry[8]);
  StepEnclosure e;
  bool nan = false;
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    e.margin_lo[m] = s.margins[m].lower();
    e.margin_hi[m] = s.margins[m].upper();
    nan = nan || std::isnan(e.margin_lo[m]) || std::isnan(e.margin_hi[m]);
  }
  if (nan) {
    e.margin_lo.fill(-kInf);
    e.margin_hi.fill(kInf);
    e.next_lo = 0.0;
    e.next_hi = kInf;
  } else if (e.margin_hi[static_cast<std::size_t>(FailureMode::fall_back)] > 0.0 && !boost::numeric::empty(s.speed_next)) {
    e.next_lo = std::max(0.0, s.speed_next.lower());
    e.next_hi = std::isnan(s.speed_next.upper()) ? kInf : s.speed_next.upper();
  }
  return e;
}

}  // namespace

StepEnclosure enclose_closed_loop(const Config& config, const ControllerTable& table, const Interval& speed,
                                  const DisturbanceBox& box) {
  const Frame f = frame_of(config, table, speed, box);
  if (!f.monotone) return enclose_natural(f, speed, box.push_off);
  const Interval p = f.command + box.push_off;  // eq. 8
  return enclose_monotone(f, p.lower(), p.upper());
}

namespace detail {
namespace {

enum class Outcome { fall, free, undecided };

/// One classified piece of a bin's mass before the rows are assembled.
struct RawItem {
  double mass;
  Outcome outcome;
  int lo, hi;  ///< next bins (exit = bins) where not a fall
};

/// Everything one bin's sub-boxes need.
struct BinContext {
  const Config& config;  ///< scaled
  const ControllerTable& table;
  const MarkovOptions& options;
  const std::vector<double>& edges;
  Interval speed;
  bool leg_random;  ///< dl drawn every step (uniform) rather than per run
  bool proved_free;  ///< the verifier's enclosure proves every step from the bin over all of D fall-free
  std::vector<RawItem>* items;
  std::vector<std::pair<int, double>>* estimate;  ///< (state, mass) of the midpoint chain
  /// Where the verifier proved the bin fall-free: the states its enclosure
  /// of the next speeds covers (the linear boxes' landings need no frame).
  int landing_lo = 0, landing_hi = std::numeric_limits<int>::max();
};

/// The last bin whose low edge is <= x; `bins` (exit) above speed_max.
int bin_of(const std::vector<double>& edges, double x) {
  const int bins = static_cast<int>(edges.size()) - 1;
  if (x > edges.back()) return bins;
  if (!(x > edges.front())) return 0;
  // The bin i with edges[i] <= x < edges[i + 1] (std::upper_bound's answer,
  // less one): guessed from the even spacing the chain's edges have, then
  // stepped to (any sorted edges give the same answer, only slower).
  const double guess = (x - edges.front()) / (edges.back() - edges.front()) * bins;
  int i = std::clamp(static_cast<int>(guess), 0, bins);
  while (i > 0 && edges[static_cast<std::size_t>(i)] > x) --i;
  while (i < bins && edges[static_cast<std::size_t>(i) + 1] <= x) ++i;
  return std::min(bins - 1, i);
}

/// Probability of a box of errors, enclosed: the product of each width over
/// the width of D's side; dims of zero half-width count 1.
Interval box_share(const DisturbanceBox& b, const Disturbance& d, bool leg_random) {
  Interval m(1.0);
  const auto factor = [&](const Interval& x, double half) {
    if (half > 0.0) m = m * ((Interval(x.upper()) - Interval(x.lower())) / (Interval(2.0) * Interval(half)));
  };
  factor(b.push_off, d.push_off);
  factor(b.step_angle, d.step_angle);
  factor(b.speed, d.speed);
  if (leg_random) factor(b.leg_length, d.leg_length);
  return m;
}

/// The same rounded down.
double box_mass(const DisturbanceBox& b, const Disturbance& d, bool leg_random) {
  return std::max(0.0, box_share(b, d, leg_random).lower());
}

double mid(const Interval& x) { return 0.5 * (x.lower() + x.upper()); }

/// The midpoint chain's outcome of a piece: a free piece goes to the bin of
/// its range's midpoint; an undecided one is evaluated at the box centre.
void add_estimate(const BinContext& c, const DisturbanceBox& b, double mass, Outcome o, double lo, double hi) {
  const int bins = static_cast<int>(c.edges.size()) - 1;
  int state = bins + 1;
  if (o == Outcome::free) {
    state = bin_of(c.edges, 0.5 * (lo + hi));
  } else if (o == Outcome::undecided) {
    const DisturbanceSample<double> d{mid(b.leg_length), mid(b.push_off), mid(b.step_angle), mid(b.speed)};
    const Step<double> s = closed_loop_step(c.table, c.config.walker, mid(c.speed), d);
    if (!first_failure(s)) state = bin_of(c.edges, s.speed_next);
  }
  c.estimate->push_back({state, mass});
}

/// A monotone frame's sure falls and sure non-falls on the dp axis (the
/// thresholds push_cells cuts at): every dp below `low.lower()` or above
/// `high.upper()` falls, and none in [low.upper(), high.lower()] if the early
/// margin is positive. Not `known` where a threshold is NaN (or the frame
/// is not monotone).
struct FallThresholds {
  bool known = false;
  Interval low, high, early;
};

FallThresholds fall_thresholds(const Frame& f) {
  if (!f.monotone) return {};
  const Interval fb = threshold(f, kFallBack, true, fall_back_push);
  const Interval strike = threshold(f, kStrike, false, strike_push), lift = threshold(f, kLift, true, lift_push);
  FallThresholds t{true, fb - f.command, min(strike, lift) - f.command, threshold(f, kEarly, true, early_margin)};
  for (const Interval& x : {t.low, t.high, t.early})
    if (std::isnan(x.lower()) || std::isnan(x.upper())) t.known = false;  // the values kept: push_cells cuts at them
  return t;
}

/// The push-off-error cells of a monotone frame: cut at an even grid and at
/// the fall thresholds (each a threshold on the applied push-off), each
/// classified. Returns false (and adds nothing) if some cell is undecided
/// and `dry` is set.
bool push_cells(const BinContext& c, const Frame& f, const DisturbanceBox& b, double mass, bool allow_undecided) {
  const FallThresholds t = fall_thresholds(f);
  const Interval low = t.low, high = t.high, early = t.early;  // on the dp axis
  const double early_lo = early.lower(), early_hi = early.upper();
  const double d0 = b.push_off.lower(), d1 = b.push_off.upper();
  static thread_local std::vector<double> cuts;  // reused: no allocation per box
  cuts.clear();
  const int n = c.options.push_error_pieces;
  for (int k = 0; k <= n; ++k) cuts.push_back(k == n ? d1 : d0 + (d1 - d0) * k / n);
  for (double x : {low.lower(), low.upper(), high.lower(), high.upper()})
    if (x > d0 && x < d1) cuts.push_back(x);
  std::sort(cuts.begin(), cuts.end());
  const bool nan = !t.known;  // push_cells serves monotone frames only
  const double width = d1 - d0;
  struct Cell {
    double a, z, lo, hi;
    Outcome o;
  };
  static thread_local std::vector<Cell> cells;
  cells.clear();
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double a = cuts[k], z = cuts[k + 1];
    if (!(z > a)) continue;
    Outcome o = Outcome::undecided;
    if (!nan && (early_hi <= 0.0 || z <= low.lower() || a >= high.upper())) o = Outcome::fall;
    else if (c.proved_free || (!nan && early_lo > 0.0 && a >= low.upper() && z <= high.lower())) o = Outcome::free;
    double lo = 0.0, hi = kInf;
    if (!nan) {
      lo = next_lower(f, R::down(f.command.lower() + a));
      hi = next_upper(f, R::up(f.command.upper() + z));
      if (hi < lo) o = Outcome::fall;  // no fall-free step at all
    }
    if (o == Outcome::undecided && !allow_undecided) return false;
    cells.push_back({a, z, lo, hi, o});
    if (width == 0.0) break;
  }
  for (const auto& [a, z, lo, hi, o] : cells) {
    const double share = width > 0.0 ? R::down(R::down(z - a) / R::up(width)) : 1.0;
    const double m = R::down(mass * share);
    const int bins = static_cast<int>(c.edges.size()) - 1;
    c.items->push_back({m, o, o == Outcome::fall ? bins + 1 : bin_of(c.edges, lo), o == Outcome::fall ? bins + 1 : bin_of(c.edges, hi)});
    DisturbanceBox cell = b;
    cell.push_off = Interval(a, z);
    add_estimate(c, cell, m, o, lo, hi);
  }
  return true;
}

/// True where the table's command moves across the measured speeds of the
/// bin plus `speed_error` by more than `fraction` of the actuation errors (a
/// steep table): the measured-speed error is then halved, as the verifier
/// cuts its pieces (process_box: a half; the linear boxes: a quarter).
bool command_moves(const BinContext& c, const Interval& speed_error, double fraction) {
  const Disturbance& d = c.config.disturbance;
  if (!(width(speed_error) > 0.0)) return false;
  const Interval measured = c.speed + speed_error;
  const ControlHull h = c.table.hull(measured.lower(), measured.upper());
  return width(h.push_off) > fraction * d.push_off || width(h.step_angle) > fraction * d.step_angle;
}

/// One sub-box: classified into items, or halved where undecided.
void process_box(const BinContext& c, const DisturbanceBox& b, int depth, int speed_splits = 0) {
  const Disturbance& d = c.config.disturbance;
  if (speed_splits < 5 && command_moves(c, b.speed, 0.5)) {
    DisturbanceBox x = b, y = b;
    x.speed = Interval(b.speed.lower(), mid(b.speed));
    y.speed = Interval(mid(b.speed), b.speed.upper());
    process_box(c, x, depth, speed_splits + 1);
    process_box(c, y, depth, speed_splits + 1);
    return;
  }
  const Frame f = frame_of(c.config, c.table, c.speed, b);
  const double mass = box_mass(b, d, c.leg_random);
  // Halve the widest side relative to D (dl only where it is random per step).
  const double rw = d.speed > 0 ? width(b.speed) / d.speed : 0.0;
  const double ra = d.step_angle > 0 ? width(b.step_angle) / d.step_angle : 0.0;
  const double rl = c.leg_random && d.leg_length > 0 ? width(b.leg_length) / d.leg_length : 0.0;
  const bool last = depth >= c.options.refine_depth || !(std::max({rw, ra, rl}) > 0.0);
  if (f.monotone) {
    if (push_cells(c, f, b, mass, last)) return;
  } else {
    const StepEnclosure e = enclose_natural(f, c.speed, b.push_off);
    const Outcome o = e.falls() || e.next_empty()         ? Outcome::fall
                      : e.fall_free() || c.proved_free ? Outcome::free
                                                       : Outcome::undecided;
    if (o != Outcome::undecided || last) {
      const int bins = static_cast<int>(c.edges.size()) - 1;
      c.items->push_back({mass, o, o == Outcome::fall ? bins + 1 : bin_of(c.edges, e.next_lo),
                          o == Outcome::fall ? bins + 1 : bin_of(c.edges, e.next_hi)});
      add_estimate(c, b, mass, o, e.next_lo, e.next_hi);
      return;
    }
  }
  DisturbanceBox x = b, y = b;
  if (rw >= ra && rw >= rl) {
    x.speed = Interval(b.speed.lower(), mid(b.speed));
    y.speed = Interval(mid(b.speed), b.speed.upper());
  } else if (ra >= rl) {
    x.step_angle = Interval(b.step_angle.lower(), mid(b.step_angle));
    y.step_angle = Interval(mid(b.step_angle), b.step_angle.upper());
  } else {
    x.leg_length = Interval(b.leg_length.lower(), mid(b.leg_length));
    y.leg_length = Interval(mid(b.leg_length), b.leg_length.upper());
  }
  process_box(c, x, depth + 1, speed_splits);
  process_box(c, y, depth + 1, speed_splits);
}

/// Even pieces of [-half, half] (one degenerate piece when half is 0).
std::vector<Interval> pieces(double half, int n) {
  if (!(half > 0.0)) return {Interval(0.0)};
  std::vector<Interval> out;
  for (int k = 0; k < n; ++k)
    out.emplace_back(k == 0 ? -half : -half + 2.0 * half * k / n, k == n - 1 ? half : -half + 2.0 * half * (k + 1) / n);
  return out;
}

/// Items merged: the same outcome set, and neighbours whose union range is
/// at most a quarter (and one bin) wider than the wider of the two (a
/// relaxation: the adversary only gains choices). Falls stay alone. Masses
/// summed rounding down.
ChainRow assemble(std::vector<ChainItem> items, int fall) {
  std::sort(items.begin(), items.end(), [](const ChainItem& a, const ChainItem& b) {
    return a.lo != b.lo ? a.lo < b.lo : a.hi < b.hi;
  });
  ChainRow row;
  double total = 0.0;
  int widest = 0;  // the widest original item of the last group
  for (const ChainItem& it : items) {
    if (!(it.mass > 0.0)) continue;
    total = R::down(total + it.mass);
    if (!row.items.empty()) {
      ChainItem& last = row.items.back();
      const bool falls = last.lo == fall || it.lo == fall;
      const int lo = std::min(last.lo, it.lo), hi = std::max(last.hi, it.hi);
      const int wider = std::max(widest, it.hi - it.lo);
      if ((falls && last.lo == it.lo) || (!falls && hi - lo <= wider + wider / 4 + 1)) {
        last = {R::down(last.mass + it.mass), lo, hi};
        widest = wider;
        continue;
      }
    }
    row.items.push_back(it);
    widest = it.hi - it.lo;
  }
  row.deficit = std::max(0.0, R::up(1.0 - total));
  return row;
}

/// Quantile items merged in their order (lo and hi nondecreasing): an item
/// joins the group before it while their union is at most a quarter (and two
/// states) wider than the narrower of the two, so that a wide item of tiny
/// mass absorbs nothing. Falls stay alone. A relaxation (the adversary only
/// gains choices); masses summed rounding down, the deficit kept.
ChainRow merge_quantiles(const ChainRow& row, int fall) {
  ChainRow out;
  out.deficit = row.deficit;
  int narrow = 0;  // the narrowest item of the current group
  for (const ChainItem& it : row.items) {
    if (!out.items.empty()) {
      ChainItem& last = out.items.back();
      const int lo = std::min(last.lo, it.lo), hi = std::max(last.hi, it.hi);
      const int narrower = std::min(narrow, it.hi - it.lo);
      if (last.lo != fall && it.lo != fall && hi - lo <= narrower + narrower / 4 + 2) {
        last = {R::down(last.mass + it.mass), lo, hi};
        narrow = narrower;
        continue;
      }
    }
    out.items.push_back(it);
    narrow = it.hi - it.lo;
  }
  return out;
}

/// Bounds on P(fall) for dp uniform on `dp`, from the thresholds.
std::pair<double, double> fall_share(const FallThresholds& t, const Interval& dp) {
  if (!t.known) return {0.0, 1.0};
  const double d0 = dp.lower(), d1 = dp.upper(), width = R::up(d1 - d0);
  if (!(width > 0.0)) return {0.0, 1.0};
  if (t.early.upper() <= 0.0) return {1.0, 1.0};
  const auto length = [&](double a, double z) { return z > a ? std::min(d1 - d0, R::down(z - a)) : 0.0; };
  const double falls = std::min(d1 - d0, length(d0, std::min(d1, t.low.lower())) + length(std::max(d0, t.high.upper()), d1));
  const double free = t.early.lower() > 0.0 ? length(std::max(d0, t.low.upper()), std::min(d1, t.high.lower())) : 0.0;
  return {std::max(0.0, R::down(R::down(falls) / width)), std::min(1.0, R::up(1.0 - R::down(free / width)))};
}

/// The pieces of dp and dphi every linear box of a bin is cut into.
struct LinearPieces {
  std::vector<Interval> pushes, angles;
};

/// The linearised boxes of one leg piece and one piece of dw: halved (up to
/// three times) where the table's command moves across the measured speeds
/// by more than a quarter of the actuation errors, as the derivatives
/// through a steep table then vary most.
void linear_speed_piece(const BinContext& c, const LinearPieces& cuts, LandingBounds& bounds, const Interval& leg,
                        const Interval& dw, int splits) {
  const Disturbance& d = c.config.disturbance;
  if (splits < 3 && command_moves(c, dw, 0.25)) {
    linear_speed_piece(c, cuts, bounds, leg, Interval(dw.lower(), mid(dw)), splits + 1);
    linear_speed_piece(c, cuts, bounds, leg, Interval(mid(dw), dw.upper()), splits + 1);
    return;
  }
  const std::vector<Interval>& pushes = cuts.pushes;
  const std::vector<Interval>& angles = cuts.angles;
  const int exit = static_cast<int>(c.edges.size()) - 1;
  for (const Interval& da : angles) {
    // A proved bin needs no frame: no falls, landings where the verifier's
    // enclosure puts them.
    const Frame f = c.proved_free ? Frame{} : frame_of(c.config, c.table, c.speed, {leg, Interval(-d.push_off, d.push_off), da, dw});
    const FallThresholds t = c.proved_free ? FallThresholds{} : fall_thresholds(f);
    for (const Interval& dp : pushes) {
      const DisturbanceBox b{leg, dp, da, dw};
      LinearBox box{c.speed, leg, dp, da, dw, c.leg_random, box_share(b, d, c.leg_random)};
      std::tie(box.fall_at_least, box.fall_at_most) = fall_share(t, dp);
      box.landing_lo = c.landing_lo;
      box.landing_hi = c.landing_hi;
      if (!c.proved_free) {
        // The box enclosure's next speeds (exact corners where monotone)
        // bound the landing states.
        const Interval p = f.command + dp;  // eq. 8
        const StepEnclosure e = f.monotone ? enclose_monotone(f, p.lower(), p.upper()) : enclose_natural(f, c.speed, dp);
        if (!std::isnan(e.next_lo) && !std::isnan(e.next_hi) && e.next_lo <= e.next_hi) {
          box.landing_lo = bin_of(c.edges, e.next_lo);
          box.landing_hi = bin_of(c.edges, e.next_hi);
        }
      }
      if (bounds.add_linear(c.config, c.table, box, c.proved_free)) continue;
      c.items->clear();
      process_box(c, b, 0);
      double sum = 0.0;
      for (const RawItem& r : *c.items) {
        bounds.add_piece(r.mass, r.outcome != Outcome::free, r.outcome != Outcome::fall, r.lo, r.hi);
        sum = R::down(sum + r.mass);
      }
      // (In a bin proved fall-free, none of it falls.)
      bounds.add_piece(std::max(0.0, R::up(box.share.upper() - sum)), !c.proved_free, true, 0, exit, false);
    }
  }
}

/// One bin's rows from linearised boxes (markov_linear.hpp): dw, dphi, dp in
/// `linear_*_pieces` pieces (and, under `uniform`, each leg piece random
/// within it). A box whose enclosures are not finite (where a step cannot be
/// evaluated) is classified by process_box instead; the mass its rounded-down
/// pieces leave over is in the sums only (the rows' deficit holds it).
void linear_bin(const BinContext& c, const std::vector<Interval>& legs, ChainRow& pessimistic, ChainRow& optimistic) {
  const Disturbance& d = c.config.disturbance;
  const LinearPieces cuts{pieces(d.push_off, c.options.linear_push_pieces), pieces(d.step_angle, c.options.linear_angle_pieces)};
  LandingBounds bounds(c.edges);
  for (const Interval& leg : legs)
    for (const Interval& dw : pieces(d.speed, c.options.linear_speed_pieces)) linear_speed_piece(c, cuts, bounds, leg, dw, 0);
  const int fall = static_cast<int>(c.edges.size());
  LandingBounds::Rows rows = bounds.rows();
  pessimistic = merge_quantiles(rows.pessimistic, fall);
  optimistic = merge_quantiles(rows.optimistic, fall);
  *c.estimate = std::move(rows.midpoint);
}

/// `config` with the leg-length errors of `leg` (dl in [a, b]) as its box:
/// the walker's leg moved to the centre of the stratum, the half-width
/// widened to cover both ends and the rounding of the moved leg (the closed
/// loop takes leg + [-half, half], outward rounded).
Config with_leg_errors(Config config, const Interval& leg) {
  const double centre = mid(leg);
  const double moved = config.walker.leg_length + centre;
  const double half = std::max(R::up(leg.upper() - centre), R::up(centre - leg.lower()));
  config.walker.leg_length = moved;
  config.disturbance.leg_length = R::up(half + std::abs(moved) * 0x1p-52);  // |moved - (leg + centre)| <= |moved| 2^-53
  return config;
}

}  // namespace

std::vector<ProvedBin> proved_fall_free(const Config& config, const ControllerTable& table, const MarkovOptions& options,
                                        const Deadline* deadline, const std::optional<Interval>& stratum_leg) {
  ClosedLoopOptions loop_options;
  loop_options.threads = options.threads;
  if (deadline) loop_options.deadline = deadline->when();
  const ClosedLoop loop(stratum_leg ? with_leg_errors(config, *stratum_leg) : config, table, loop_options);
  const double smax = config.limits.speed_max;
  const int n = options.bins;
  std::vector<ProvedBin> proved(static_cast<std::size_t>(n));
  parallel_for(proved.size(), options.threads, [&](std::size_t i) {
    const auto k = static_cast<int>(i);
    const CellEnclosure e = loop.enclose(smax * k / n, k + 1 == n ? smax : smax * (k + 1) / n);
    proved[i] = {e.fall_free, e.next_lo, e.next_hi};
  });
  return proved;
}

std::vector<Interval> leg_strata(const Disturbance& disturbance, int pieces_count) {
  return pieces(disturbance.leg_length, pieces_count);
}

IntervalChain build_chain(const Config& config, const ControllerTable& table, const MarkovOptions& options,
                          const Interval& stratum_leg, std::vector<ProvedBin> proved, const Deadline* deadline,
                          StageProgress* progress) {
  const int n = options.bins;
  const double smax = config.limits.speed_max;
  const Disturbance& d = config.disturbance;
  IntervalChain chain;
  chain.bins = n;
  for (int k = 0; k <= n; ++k) chain.edges.push_back(k == n ? smax : smax * k / n);
  chain.pessimistic.resize(static_cast<std::size_t>(n));
  chain.optimistic.resize(static_cast<std::size_t>(n));
  const bool leg_random = options.distribution == MarkovDistribution::uniform;
  const std::vector<Interval> legs = leg_random ? pieces(d.leg_length, options.leg_pieces) : std::vector{stratum_leg};
  const std::vector<Interval> speeds = pieces(d.speed, options.speed_error_pieces);
  const std::vector<Interval> angles = pieces(d.step_angle, options.angle_error_pieces);
  std::vector<std::vector<std::pair<int, double>>> estimate(static_cast<std::size_t>(n));
  // The verifier's tight enclosure over all of D (under paper: over the
  // stratum's dl) first: a bin it proves fall-free has no falling sub-box
  // (and needs no halving).
  if (proved.empty())
    proved = proved_fall_free(config, table, options, deadline, leg_random ? std::nullopt : std::optional{stratum_leg});
  std::atomic<bool> complete{true};
  parallel_for(static_cast<std::size_t>(n), options.threads, [&](std::size_t i) {
    if (deadline && deadline->passed()) {
      complete = false;
      return;
    }
    std::vector<RawItem> items;
    items.reserve(2048);
    BinContext c{config, table, options, chain.edges, Interval(chain.edges[i], chain.edges[i + 1]),
                 leg_random, proved[i].fall_free, &items, &estimate[i]};
    if (proved[i].fall_free && proved[i].next_lo <= proved[i].next_hi) {
      c.landing_lo = bin_of(chain.edges, proved[i].next_lo);
      c.landing_hi = bin_of(chain.edges, proved[i].next_hi);
    }
    if (options.transitions == MarkovTransitions::linear) {
      linear_bin(c, legs, chain.pessimistic[i], chain.optimistic[i]);
      if (progress) progress->done();
      return;
    }
    for (const Interval& leg : legs)
      for (const Interval& dw : speeds)
        for (const Interval& da : angles) process_box(c, DisturbanceBox{leg, Interval(-d.push_off, d.push_off), da, dw}, 0);
    std::vector<ChainItem> pess, opt;
    for (const RawItem& r : items) {
      const int fall = n + 1;
      pess.push_back(r.outcome == Outcome::free ? ChainItem{r.mass, r.lo, r.hi} : ChainItem{r.mass, fall, fall});
      opt.push_back(r.outcome == Outcome::fall ? ChainItem{r.mass, fall, fall} : ChainItem{r.mass, r.lo, r.hi});
    }
    chain.pessimistic[i] = assemble(std::move(pess), n + 1);
    chain.optimistic[i] = assemble(std::move(opt), n + 1);
    if (progress) progress->done();
  });
  chain.complete = complete;
  if (!chain.complete) return chain;
  std::vector<Eigen::Triplet<double>> triplets;
  for (int i = 0; i < n; ++i) {
    double total = 0.0;
    for (const auto& [s, m] : estimate[static_cast<std::size_t>(i)]) total += m;
    for (const auto& [s, m] : estimate[static_cast<std::size_t>(i)])
      if (total > 0) triplets.emplace_back(i, s, m / total);
  }
  chain.estimate.resize(n, n + 2);
  chain.estimate.setFromTriplets(triplets.begin(), triplets.end());  // duplicates summed
  return chain;
}

}  // namespace detail
}  // namespace ipwalk
