// One bin's chain rows from mean-value linearisations of the closed-loop step
// (detail/markov_linear.hpp).
#include "ipwalk/detail/markov_linear.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include <ceres/jet.h>

#include "ipwalk/detail/uniform_sum.hpp"

namespace ipwalk::detail {
namespace {

using R = OutwardRounding;
/// Derivatives in the true speed (slot 0), the applied push-off (1), the
/// applied step angle (2) and the true leg length (3).
using Jet4 = ceres::Jet<Interval, 4>;
/// ... in the applied step angle (0) and the true leg length (1), which alone
/// the geometry depends on.
using Jet2 = ceres::Jet<Interval, 2>;

/// Error bounds of a sum-of-uniforms CDF above this are not worth its terms:
/// the narrowest term is then taken as a shift.
constexpr double kMaxCdfError = 1e-10;

using ipwalk::finite;  // an interval's (interval.hpp), beside the Jet's below
bool finite(const Jet4& y) {
  if (!finite(y.a)) return false;
  for (int k = 0; k < 4; ++k)
    if (!finite(y.v[k])) return false;
  return true;
}

/// A random side of the box: the deviation x - c from its centre (outer: an
/// enclosure; inner: points of it, which contain 0).
struct Side {
  Interval outer, inner;
};
Side side(const Interval& x, double centre) {
  const Interval outer = x - Interval(centre);
  double lo = std::min(0.0, R::up(x.lower() - centre)), hi = std::max(0.0, R::down(x.upper() - centre));
  if (lo > hi) lo = hi = 0.0;
  return {outer, Interval(lo, hi)};
}

/// y between L = shift_lo + sum of U[0, a] (a in widths_lo) and U likewise
/// (in the stochastic order: P(U < t) <= P(y < t) <= P(L <= t)).
struct Widths {
  std::array<double, UniformSum::kMaxTerms> a{};
  int n = 0;
  void push_back(double x) { a[static_cast<std::size_t>(n++)] = x; }
};
struct Linearised {
  double shift_lo = 0.0, shift_hi = 0.0;
  Widths widths_lo, widths_hi;
};

/// Keeps the sum's error bound small: the narrowest widths become a shift
/// (all of it for the upper variable, none for the lower).
UniformSum sum_of(Widths& w, double& shift, bool upper) {
  std::sort(w.a.begin(), w.a.begin() + w.n);
  int first = 0;
  while (first < w.n) {
    if (w.a[static_cast<std::size_t>(first)] > 1e-7 * w.a[static_cast<std::size_t>(w.n - 1)]) {
      UniformSum s(w.a.data() + first, w.n - first);
      if (s.error() <= kMaxCdfError) return s;
    }
    if (upper) shift = R::up(shift + w.a[static_cast<std::size_t>(first)]);
    ++first;
  }
  return UniformSum();
}

/// The linearisation of y over a box from its centre value and its Jet.
/// `random` holds each random side's partial derivative and deviation;
/// `adversarial` the enclosed sum of the other terms.
/// The random sides of a box: each partial derivative and deviation.
struct RandomSides {
  std::array<std::pair<Interval, Side>, UniformSum::kMaxTerms> side;
  int n = 0;
  const std::pair<Interval, Side>* begin() const { return side.data(); }
  const std::pair<Interval, Side>* end() const { return side.data() + n; }
  void push_back(const Interval& j, const Side& s) { side[static_cast<std::size_t>(n++)] = {j, s}; }
};

Linearised linearise(const Interval& centre, const Interval& adversarial, const RandomSides& random) {
  Linearised l;
  l.shift_hi = R::up(centre.upper() + adversarial.upper());
  l.shift_lo = R::down(centre.lower() + adversarial.lower());
  for (const auto& [j, s] : random) {
    // max_J J x is convex in x and min_J J x concave; both 0 at x = 0.
    const auto upper = [&j](double x) { return R::up(std::max(j.lower() * x, j.upper() * x)); };
    const auto lower = [&j](double x) { return R::down(std::min(j.lower() * x, j.upper() * x)); };
    const double u_min = std::min({upper(s.inner.lower()), upper(s.inner.upper()), 0.0});
    const double u_max = std::max(upper(s.outer.lower()), upper(s.outer.upper()));
    const double l_max = std::max({lower(s.inner.lower()), lower(s.inner.upper()), 0.0});
    const double l_min = std::min(lower(s.outer.lower()), lower(s.outer.upper()));
    l.shift_hi = R::up(l.shift_hi + u_min);
    l.shift_lo = R::down(l.shift_lo + l_min);
    const double a_hi = R::up(u_max - u_min), a_lo = R::down(l_max - l_min);
    if (a_hi > 0.0) l.widths_hi.push_back(a_hi);
    if (a_lo > 0.0) l.widths_lo.push_back(a_lo);
  }
  return l;
}

/// The quantities of one step: the squared next speed (eq. 3) and the four
/// failure margins (eqs. 4-6), the one model evaluated on T.
template <typename T>
std::array<T, 1 + kFailureModeCount> quantities(const T& speed, const T& push, const StepGeometry<T>& g) {
  const Swing<T> s = swing_down(speed, g);                // eq. 1
  const T plus = speed_after_strike(s, push, g);          // eq. 2
  const std::array<T, kFailureModeCount> m = failure_margins(s, plus, push, g);
  return {squared_speed_next(plus, g), m[0], m[1], m[2], m[3]};  // eq. 3
}

/// The probability bounds of one linearised quantity: P(y < x) >= below(x),
/// P(y <= x) <= at_most(x), from the sums of uniforms.
struct Law {
  double shift_lo, shift_hi;
  UniformSum lo, hi;  ///< the sums of L and U
  static Law of(Linearised l) {
    UniformSum hi = sum_of(l.widths_hi, l.shift_hi, true);
    UniformSum lo = sum_of(l.widths_lo, l.shift_lo, false);
    return {l.shift_lo, l.shift_hi, lo, hi};
  }
  /// Argument of U's CDF below which P(U <= arg) <= P(y < t): strictly less than t - shift.
  double arg_below(double t_down) const { return R::down(t_down - shift_hi); }
  double arg_at_most(double t_up) const { return R::up(t_up - shift_lo); }
  double below(double t_down) const { return below_of(hi.cdf(arg_below(t_down))); }
  double at_most(double t_up) const { return at_most_of(lo.cdf(arg_at_most(t_up))); }
  /// ... from U's (L's) computed CDF at that argument.
  double below_of(double f) const { return std::max(0.0, f - hi.error()); }
  double at_most_of(double f) const { return f >= 1.0 ? 1.0 : std::min(1.0, R::up(f + lo.error())); }
};

}  // namespace

void LandingBounds::Sum::add_many(std::size_t from, const double* x, std::size_t count) {
  // A zero adds nothing to the sum and is not counted.
  double* d = direct.data() + from;
  int* c = direct_count.data() + from;
  for (std::size_t i = 0; i < count; ++i) {
    d[i] += x[i];
    c[i] += x[i] != 0.0 ? 1 : 0;
  }
}

void LandingBounds::Sum::add_run(std::size_t from, std::size_t to, double x) {
  if (x == 0.0 || from >= to) return;
  runs[from] += x;
  runs[to] -= x;
  ++run_count[from];
  --run_count[to];
}

std::vector<double> LandingBounds::Sum::finish(double margin) const {
  std::vector<double> out(direct.size());
  double run = 0.0;
  int count = 0;
  for (std::size_t j = 0; j < out.size(); ++j) {
    run += runs[j];
    count += run_count[j];
    out[j] = count + direct_count[j] == 0 ? 0.0 : std::min(1.0, R::up(std::max(0.0, run + direct[j]) + margin));
  }
  return out;
}

LandingBounds::LandingBounds(const std::vector<double>& edges)
    : edges_(edges),
      bins_(static_cast<int>(edges.size()) - 1),
      above_(edges.size()),
      below_(edges.size()),
      support_lo_(bins_) {
  square_down_.reserve(edges.size());
  square_up_.reserve(edges.size());
  for (double e : edges) {
    square_down_.push_back(R::down(e * e));
    square_up_.push_back(R::up(e * e));
  }
}

namespace {

/// The laws of one box: the next speed's, and bounds on its fall
/// probability. Empty where an enclosure or a derivative is not finite.
struct BoxLaw {
  Law next;
  double fall_lo = 0.0, fall_hi = 1.0;
};

std::optional<BoxLaw> box_law(const Config& config, const ControllerTable& table, const LinearBox& box,
                              bool proved_free) {
  const Walker& walker = config.walker;
  // The box: the table's command over every measured speed (eq. 10), plus
  // the actuation errors (eqs. 8, 9); the true leg (eq. 7).
  const Interval measured = box.speed + box.speed_error;
  const ControlHull hull = table.hull(measured.lower(), measured.upper());
  const ControlHull slope = table.slope_hull(measured.lower(), measured.upper());
  const Interval push = hull.push_off + box.push_off, angle = hull.step_angle + box.step_angle;
  const Interval leg = Interval(walker.leg_length) + box.leg;
  // The geometry depends on the angle and the leg only: its derivatives in
  // those two, moved to their slots of Jet4.
  const StepGeometry<Jet4> g = map_geometry<Jet4>(step_geometry(Jet2(angle, 0), Jet2(leg, 1), walker), [](const Jet2& x) {
    Jet4 y(x.a);
    y.v[2] = x.v[0];
    y.v[3] = x.v[1];
    return y;
  });
  const auto over = quantities(Jet4(box.speed, 0), Jet4(push, 1), g);
  // The centre: the real-valued interpolant at the centre's measured speed.
  using boost::numeric::median;
  const double w_c = median(box.speed), dl_c = median(box.leg), dp_c = median(box.push_off),
               da_c = median(box.step_angle), dw_c = median(box.speed_error);
  const Interval measured_c = Interval(w_c) + Interval(dw_c);
  const ControlHull u_c = table.hull(measured_c.lower(), measured_c.upper());
  const auto at_c = quantities(Interval(w_c), u_c.push_off + Interval(dp_c),
                               step_geometry(u_c.step_angle + Interval(da_c), Interval(walker.leg_length) + Interval(dl_c), walker));
  for (std::size_t q = 0; q < over.size(); ++q)
    if (!finite(over[q]) || !finite(at_c[q])) return std::nullopt;
  // The robot's double-precision interpolation differs from the real one by
  // the few ulps `hull` adds: an adversarial error of the applied controls.
  const auto ulps = [](const Interval& x) {
    const double r = R::up(8.0 * 0x1p-52 * std::max(std::abs(x.lower()), std::abs(x.upper())));
    return Interval(-r, r);
  };
  const Interval push_rounding = ulps(hull.push_off), angle_rounding = ulps(hull.step_angle);
  const Side s_w = side(box.speed, w_c), s_l = side(box.leg, dl_c), s_p = side(box.push_off, dp_c),
             s_a = side(box.step_angle, da_c), s_m = side(box.speed_error, dw_c);
  std::array<Law, 1 + kFailureModeCount> laws{};
  std::array<bool, 1 + kFailureModeCount> possible{};
  for (std::size_t q = 0; q < over.size(); ++q) {
    const Jet4& y = over[q];
    possible[q] = q == 0 || (!proved_free && !(y.a.lower() > 0.0));
    if (!possible[q]) continue;
    const Interval through_table = y.v[1] * slope.push_off + y.v[2] * slope.step_angle;  // d/d(measured)
    Interval adversarial = (y.v[0] + through_table) * s_w.outer + y.v[1] * push_rounding + y.v[2] * angle_rounding;
    RandomSides random;
    random.push_back(y.v[1], s_p);
    random.push_back(y.v[2], s_a);
    random.push_back(through_table, s_m);
    if (box.leg_random) random.push_back(y.v[3], s_l);
    else adversarial += y.v[3] * s_l.outer;
    laws[q] = Law::of(linearise(at_c[q], adversarial, random));
  }
  // Falls: a margin <= 0 (first_failure). Upper bound: the sum over modes;
  // lower: the likeliest mode.
  double fall_hi = 0.0, fall_lo = 0.0;
  for (std::size_t q = 1; q < over.size(); ++q) {
    if (!possible[q]) continue;
    fall_hi = R::up(fall_hi + laws[q].at_most(0.0));
    fall_lo = std::max(fall_lo, laws[q].below(0.0));
  }
  fall_hi = std::min({1.0, fall_hi, box.fall_at_most});
  fall_lo = std::min(fall_hi, std::max(fall_lo, box.fall_at_least));
  return BoxLaw{laws[0], fall_lo, fall_hi};
}

}  // namespace

bool LandingBounds::add_linear(const Config& config, const ControllerTable& table, const LinearBox& box,
                               bool proved_free) {
  const std::optional<BoxLaw> law = box_law(config, table, box, proved_free);
  if (!law) return false;
  const Law& next = law->next;
  const double fall_lo = law->fall_lo, fall_hi = law->fall_hi;
  const double mass_hi = box.share.upper();
  mass_ = R::up(mass_ + mass_hi);
  ++contributions_;
  // Landing: the state is <= j iff w_next < edges[j + 1] (<= for the last
  // bin), i.e. the squared next speed is below its square.
  const auto n = static_cast<std::size_t>(bins_);
  const auto t_down = [&](std::size_t j) { return square_down_[j + 1]; };
  const auto t_up = [&](std::size_t j) { return square_up_[j + 1]; };
  const auto first = [&](auto pred) {  // the first state j in [0, n) with pred(j), else n
    std::size_t lo = 0, hi = n;
    while (lo < hi) {
      const std::size_t m = (lo + hi) / 2;
      if (pred(m)) hi = m;
      else lo = m + 1;
    }
    return lo;
  };
  // A sum's CDF at the arguments of states [from, to), in one pass (scratch_).
  const auto cdfs = [&](const UniformSum& sum, std::size_t from, std::size_t to, auto arg) {
    scratch_.resize(2 * (to - from));
    double* args = scratch_.data() + (to - from);
    for (std::size_t j = from; j < to; ++j) args[j - from] = arg(j);
    sum.cdf(args, scratch_.data(), to - from);
    return scratch_.data();
  };
  // Landings lie in states landing_lo..landing_hi (the box enclosure): all
  // below the next edge from landing_hi on, none below landing_lo.
  const auto top = static_cast<std::size_t>(std::clamp(box.landing_hi, 0, bins_));
  const auto bottom = static_cast<std::size_t>(std::clamp(box.landing_lo, 0, bins_));
  const std::size_t a1 =
      std::min(top, first([&](std::size_t j) { return next.arg_below(t_down(j)) >= next.hi.total(); }));
  const std::size_t a0 = std::min(a1, first([&](std::size_t j) { return next.arg_below(t_down(j)) > 0.0; }));
  // Upper bound on P(fall or state > j): all of the mass below U's support,
  // only the falls above it.
  above_.add_run(0, a0, mass_hi);
  if (a1 > a0) {
    double* x = cdfs(next.hi, a0, a1, [&](std::size_t j) { return next.arg_below(t_down(j)); });
    for (std::size_t i = 0; i < a1 - a0; ++i)
      x[i] = R::up(mass_hi * std::min(1.0, R::up(R::up(1.0 - next.below_of(x[i])) + fall_hi)));
    above_.add_many(a0, x, a1 - a0);
  }
  above_.add_run(std::max(a0, a1), n + 1, fall_hi > 0.0 ? R::up(mass_hi * fall_hi) : 0.0);
  // Upper bound on P(no fall and state <= j): nothing below L's support.
  const double land_hi = R::up(1.0 - fall_lo);
  // (A sum of no terms is the point mass at 0: P(S <= 0) = 1.)
  const bool point = next.lo.terms() == 0;
  const std::size_t b0 = std::max(bottom, first([&](std::size_t j) {
    const double arg = next.arg_at_most(t_up(j));
    return arg > 0.0 || (point && arg >= 0.0);
  }));
  const std::size_t b1 = first([&](std::size_t j) { return next.arg_at_most(t_up(j)) >= next.lo.total(); });
  if (b1 > b0) {
    double* x = cdfs(next.lo, b0, b1, [&](std::size_t j) { return next.arg_at_most(t_up(j)); });
    for (std::size_t i = 0; i < b1 - b0; ++i) x[i] = R::up(mass_hi * std::min(next.at_most_of(x[i]), land_hi));
    below_.add_many(b0, x, b1 - b0);
  }
  below_.add_run(std::max(b0, b1), n + 1, R::up(mass_hi * std::min(1.0, land_hi)));
  // For the optimistic row: the proved falls, and the rest of the undecided
  // mass as landings in the box's support, states b0..a1.
  const double mass_lo = std::max(0.0, box.share.lower());
  if (fall_lo > 0.0) falls_ = R::down(falls_ + R::down(mass_lo * fall_lo));
  const int support_lo = static_cast<int>(std::min(b0, n)), support_hi = static_cast<int>(std::min(std::max(a1, b0), n));
  if (fall_hi > fall_lo) undecided_.push_back({R::down(mass_lo * R::down(fall_hi - fall_lo)), support_lo, support_hi});
  if (fall_lo < 1.0) {
    support_lo_ = std::min(support_lo_, support_lo);
    support_hi_ = std::max(support_hi_, support_hi);
  }
  return true;
}

void LandingBounds::add_piece(double mass_hi, bool may_fall, bool may_land, int lo, int hi, bool counted) {
  if (!(mass_hi > 0.0)) return;
  if (counted && may_fall && !may_land) falls_ = R::down(falls_ + mass_hi);
  if (counted && may_fall && may_land) undecided_.push_back({mass_hi, lo, hi});
  if (counted && may_land) {
    support_lo_ = std::min(support_lo_, lo);
    support_hi_ = std::max(support_hi_, hi);
  }
  const auto n = static_cast<std::size_t>(bins_);
  mass_ = R::up(mass_ + mass_hi);
  ++contributions_;
  // Above j: a fall anywhere; a landing in lo..hi for j < hi.
  if (may_fall) above_.add_run(0, n + 1, mass_hi);
  else if (may_land) above_.add_run(0, static_cast<std::size_t>(hi), mass_hi);
  if (may_land) below_.add_run(static_cast<std::size_t>(lo), n + 1, mass_hi);
}

std::pair<std::vector<double>, std::vector<double>> LandingBounds::bounds() const {
  std::vector<double> lower = above_.finish(margin()), upper = below_.finish(margin());
  for (double& x : lower) x = x == 0.0 ? 1.0 : std::max(0.0, R::down(1.0 - x));
  for (std::size_t j = 1; j < lower.size(); ++j) lower[j] = std::max(lower[j], lower[j - 1]);
  for (std::size_t j = upper.size() - 1; j-- > 0;) upper[j] = std::min(upper[j], upper[j + 1]);
  for (std::size_t j = 0; j < upper.size(); ++j) upper[j] = std::max(upper[j], lower[j]);
  return {lower, upper};
}

double LandingBounds::margin() const {
  // Each finished sum adds at most one rounding per contribution and per
  // prefix step, each at most u times a partial sum of magnitude <= 3 mass.
  return R::up((contributions_ * 2.0 + bins_ + 16.0) * 0x1p-52 * 3.0 * std::max(1.0, mass_));
}

/// Items of the random set of a law on ordered outcomes with CDF between
/// `upper` and `lower` (nondecreasing, last = 1): for each level alpha, the
/// outcomes from the first where upper reaches alpha to the first where
/// lower does. `outcome(k)` names index k; `fall_first` maps an item whose
/// low end is index 0 (the fall) but whose high end is not to the landings.
ChainRow LandingBounds::quantile_items(const std::vector<double>& lower, const std::vector<double>& upper,
                                       int offset) const {
  ChainRow r;
  const int fall = bins_ + 1;
  double a = 0.0;
  std::size_t j_lo = 0, j_hi = 0;  // the first index with upper >= alpha, with lower >= alpha
  while (a < 1.0) {
    while (j_lo + 1 < upper.size() && !(upper[j_lo] > a)) ++j_lo;
    while (j_hi + 1 < lower.size() && !(lower[j_hi] > a)) ++j_hi;
    const double next = std::min({upper[j_lo], lower[j_hi], 1.0});
    const double mass = std::max(0.0, R::down(next - a));
    // Index k is state k - offset; state -1 (offset 1) is the fall.
    const int hi = static_cast<int>(j_hi) - offset, lo = std::max(0, static_cast<int>(j_lo) - offset);
    const ChainItem item = hi < 0 ? ChainItem{mass, fall, fall} : ChainItem{mass, std::min(lo, hi), hi};
    if (mass > 0.0) {
      if (!r.items.empty() && r.items.back().lo == item.lo && r.items.back().hi == item.hi)
        r.items.back().mass = R::down(r.items.back().mass + mass);
      else
        r.items.push_back(item);
    }
    if (!(next > a)) break;
    a = next;
  }
  double sum = 0.0;
  for (const ChainItem& it : r.items) sum = R::down(sum + it.mass);
  r.deficit = std::max(0.0, R::up(1.0 - sum));
  return r;
}

ChainRow LandingBounds::pessimistic(std::vector<double> lower, std::vector<double> upper) const {
  // Every landing not proved is a fall: the proved landing law (CDF between
  // lower and upper, total m_lo), then the falls.
  const double m_lo = lower.back();
  for (double& x : upper) x = std::min(x, m_lo);
  lower.push_back(1.0);  // index N + 1: the fall, after every landing
  upper.push_back(1.0);
  ChainRow r = quantile_items(lower, upper, 0);
  for (ChainItem& it : r.items)
    if (it.hi == bins_ + 1) it = {it.mass, bins_ + 1, bins_ + 1};
  return r;
}

ChainRow LandingBounds::optimistic(const ChainRow& pessimistic) const {
  // The proved landing law as in the pessimistic row; then each undecided
  // share as a landing in its box's support, the proved falls, and what
  // rounding leaves as a landing anywhere a landing can be.
  ChainRow r = pessimistic;
  std::erase_if(r.items, [&](const ChainItem& it) { return it.lo == bins_ + 1; });
  r.items.insert(r.items.end(), undecided_.begin(), undecided_.end());
  if (falls_ > 0.0) r.items.push_back({falls_, bins_ + 1, bins_ + 1});
  double sum_hi = 0.0;
  for (const ChainItem& it : r.items) sum_hi = R::up(sum_hi + it.mass);
  const double rest = std::max(0.0, R::down(1.0 - sum_hi));
  if (rest > 0.0 && support_lo_ <= support_hi_) r.items.push_back({rest, support_lo_, support_hi_});
  double sum = 0.0;
  for (const ChainItem& it : r.items) sum = R::down(sum + it.mass);
  r.deficit = std::max(0.0, R::up(1.0 - sum));
  return r;
}

std::vector<std::pair<int, double>> LandingBounds::midpoint(const std::vector<double>& lower,
                                                            const std::vector<double>& upper) const {
  // The law whose CDF is midway between the bounds, lumped into kSlices
  // slices of equal probability, each at the state of its middle quantile
  // (an estimate: a sparse row keeps the point chain's solves cheap).
  constexpr int kSlices = 48;
  std::vector<double> cdf(lower.size());
  for (std::size_t j = 0; j < cdf.size(); ++j) cdf[j] = 0.5 * (lower[j] + upper[j]);
  for (std::size_t j = 1; j < cdf.size(); ++j) cdf[j] = std::max(cdf[j], cdf[j - 1]);
  const double landing = cdf.back();
  std::vector<std::pair<int, double>> out;
  std::size_t j = 0;
  for (int k = 0; k < kSlices && landing > 0.0; ++k) {
    const double level = landing * (k + 0.5) / kSlices;
    while (j + 1 < cdf.size() && cdf[j] < level) ++j;
    if (!out.empty() && out.back().first == static_cast<int>(j)) out.back().second += landing / kSlices;
    else out.push_back({static_cast<int>(j), landing / kSlices});
  }
  if (landing < 1.0) out.push_back({bins_ + 1, 1.0 - landing});
  return out;
}

LandingBounds::Rows LandingBounds::rows() const {
  const auto [lower, upper] = bounds();
  Rows r;
  r.pessimistic = pessimistic(lower, upper);
  r.optimistic = optimistic(r.pessimistic);
  r.midpoint = midpoint(lower, upper);
  return r;
}

}  // namespace ipwalk::detail
