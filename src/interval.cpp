#include "ipwalk/interval.hpp"

#include "ipwalk/detail/parallel.hpp"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <optional>
#include <string>
#include <tuple>

namespace ipwalk {
namespace {

using boost::numeric::interval_lib::pi_half;
constexpr double kInf = std::numeric_limits<double>::infinity();

Interval point(double x) { return Interval(x, x); }
double mid(const Interval& x) { return boost::numeric::median(x); }

/// Low end, centre or high end of an interval (0, 1, 2), as a thin interval.
Interval at3(const Interval& x, int which) { return point(which == 0 ? x.lower() : which == 2 ? x.upper() : mid(x)); }

/// The quantities an enclosure bounds: the squared next speed (eq. 3 before
/// its root) and the four margins, in FailureMode order after it.
constexpr int kSquaredNext = 0, kQuantities = 5;
constexpr int quantity_of(FailureMode mode) { return 1 + static_cast<int>(mode); }

template <typename T, typename P>
std::array<T, kQuantities> quantities(const T& speed, const P& push_off, const StepGeometry<T>& g) {
  const Swing<T> swing = swing_down(speed, g);
  const T plus = speed_after_strike(swing, push_off, g);            // eq. 2
  const auto m = failure_margins(swing, plus, push_off, g);         // eqs. 4-6
  return {squared_speed_next(plus, g), m[0], m[1], m[2], m[3]};     // eq. 3
}

/// One of them, computing only what it needs.
template <typename T, typename P>
T quantity(int which, const T& speed, const P& push_off, const StepGeometry<T>& g) {
  const Swing<T> swing = swing_down(speed, g);
  if (which == quantity_of(FailureMode::flight_early)) return flight_early_margin(swing, g);         // eq. 4
  if (which == quantity_of(FailureMode::heel_strike)) return heel_strike_margin(swing, push_off, g);  // eq. 5
  const T plus = speed_after_strike(swing, push_off, g);                                              // eq. 2
  if (which == quantity_of(FailureMode::flight_late)) return flight_late_margin(plus, g);            // eq. 6
  if (which == quantity_of(FailureMode::fall_back)) return fall_back_margin(plus, g);
  return squared_speed_next(plus, g);                                                                 // eq. 3
}

/// The whole-box natural interval extension: always sound, loose where the
/// box is wide, used where monotonicity in speed and push-off does not hold.
StepEnclosure enclose_natural(const Interval& speed, const Interval& push_off, const StepGeometry<Interval>& geometry) {
  const Step<Interval> s = step(speed, push_off, geometry);
  StepEnclosure e;
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    e.margin_lo[m] = s.margins[m].lower();
    e.margin_hi[m] = s.margins[m].upper();
  }
  // Where the step is fall-free, speed_plus > sqrt(drop) >= 0 and the radicand
  // of eq. 3 is positive; boost's sqrt clips a partly negative radicand at 0.
  if (e.margin_hi[static_cast<int>(FailureMode::fall_back)] > 0.0 && !boost::numeric::empty(s.speed_next)) {
    e.next_lo = s.speed_next.lower();
    e.next_hi = s.speed_next.upper();
  }
  return e;
}

/// NaN-aware extremes: a NaN bound is unknown, so it widens.
double lower_of(double a, double b) { return std::isnan(a) || std::isnan(b) ? -kInf : std::min(a, b); }
double upper_of(double a, double b) { return std::isnan(a) || std::isnan(b) ? kInf : std::max(a, b); }

}  // namespace

void require_subnormals() {
  // Volatile, so that the compiler cannot fold the products: the smallest
  // normal number halved (a subnormal result, flushed under FTZ) and the
  // smallest subnormal times one (a subnormal operand, read as 0 under DAZ).
  volatile double smallest_normal = std::numeric_limits<double>::min(), half = 0.5;
  volatile double smallest_subnormal = std::numeric_limits<double>::denorm_min(), one = 1.0;
  const bool flushes_results = !(smallest_normal * half > 0.0);
  const bool flushes_operands = !(smallest_subnormal * one > 0.0);
  if (flushes_results || flushes_operands) {
    throw FloatingPointEnvironmentError(
        std::string("ipwalk: this thread flushes subnormal ") + (flushes_results ? "results" : "operands") +
        " to zero (FTZ/DAZ, e.g. a process linked with -ffast-math or -Ofast): outward rounding would not be "
        "sound, so nothing is certified; restore IEEE subnormals before calling ipwalk");
  }
}

bool StepEnclosure::enclosed(FailureMode mode) const {
  const auto m = static_cast<std::size_t>(mode);
  return margin_lo[m] <= margin_hi[m];  // false for NaN and for the empty identity
}

ModeStatus StepEnclosure::status(FailureMode mode) const {
  const auto m = static_cast<std::size_t>(mode);
  if (!enclosed(mode)) return ModeStatus::undecided;  // nothing enclosed, or NaN: unknown
  if (margin_lo[m] > 0.0) return ModeStatus::excluded;
  if (margin_hi[m] <= 0.0) return ModeStatus::certain;
  return ModeStatus::undecided;
}

bool StepEnclosure::fall_free() const {
  return std::all_of(kFailureModes.begin(), kFailureModes.end(),
                     [&](FailureMode m) { return status(m) == ModeStatus::excluded; });
}

bool StepEnclosure::falls() const {
  return std::any_of(kFailureModes.begin(), kFailureModes.end(),
                     [&](FailureMode m) { return status(m) == ModeStatus::certain; });
}

void StepEnclosure::merge(const StepEnclosure& other) {
  // A NaN next-speed bound of either side: every speed >= 0 is possible.
  const bool unknown_next = std::isnan(next_lo) || std::isnan(next_hi) || std::isnan(other.next_lo) ||
                            std::isnan(other.next_hi);
  next_lo = unknown_next ? 0.0 : std::min(next_lo, other.next_lo);
  next_hi = unknown_next ? kInf : std::max(next_hi, other.next_hi);
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    // A NaN bound of a mode on either side leaves the mode unknown both ways.
    const bool unknown = std::isnan(margin_lo[m]) || std::isnan(margin_hi[m]) || std::isnan(other.margin_lo[m]) ||
                         std::isnan(other.margin_hi[m]);
    margin_lo[m] = unknown ? -kInf : std::min(margin_lo[m], other.margin_lo[m]);
    margin_hi[m] = unknown ? kInf : std::max(margin_hi[m], other.margin_hi[m]);
  }
}

bool monotone_angle(const Interval& step_angle) {
  // pi/4 from below: cos(2 phi) > 0 and sin(2 phi) > 0 on the whole interval.
  const double quarter_pi_lower = pi_half<Interval>().lower() * 0.5;
  return step_angle.lower() > 0.0 && step_angle.upper() < quarter_pi_lower;
}

// ------------------------------------------------------- SegmentEnclosure

namespace {

/// The six bounds an enclosure needs: the squared next speed's bottom and
/// top, each margin's bottom. With the face each is attained on: the true
/// speed's end and the push-off error's end (-1 low, +1 high, 0 for eq. 4,
/// which ignores it).
struct BoundSpec {
  int quantity;
  bool minimise;
  bool fast;       ///< at the high end of the true speeds
  int push_error;  ///< -1, 0, +1
  /// The end of `speeds` the bound is attained at.
  double speed_at(const Interval& speeds) const { return fast ? speeds.upper() : speeds.lower(); }
};
constexpr int kNextBottom = 0, kNextTop = 1;
constexpr std::array<BoundSpec, 6> kBounds = {{
    {kSquaredNext, true, false, -1},                                 // rises with speed and push-off
    {kSquaredNext, false, true, +1},                                 // (at fall-free points, w+ > 0)
    {quantity_of(FailureMode::flight_early), true, true, 0},         // eq. 4 falls with speed
    {quantity_of(FailureMode::heel_strike), true, false, +1},        // eq. 5 rises with speed, falls with push-off
    {quantity_of(FailureMode::flight_late), true, true, +1},         // eq. 6 upper falls with both
    {quantity_of(FailureMode::fall_back), true, false, -1},          // eq. 6 lower rises with both
}};
constexpr int bound_of(FailureMode mode) { return 2 + static_cast<int>(mode); }

Interval push_face(const Interval& error, int end) {
  return end < 0 ? point(error.lower()) : end > 0 ? point(error.upper()) : error;
}

}  // namespace

/// Preparing a segment evaluates the same boxes for several bounds, rounds
/// and halves of the speed range: each geometry and each set of slopes once.
struct SegmentEnclosure::Memo {
  using Key = std::array<double, 4>;
  static Key key(const Interval& a, const Interval& b) { return {a.lower(), a.upper(), b.lower(), b.upper()}; }
  /// The bit patterns of keys, hashed (a key holding NaN or -0 may be missed and computed again: harmless).
  struct Hash {
    std::size_t operator()(const std::array<double, 8>& k) const {
      std::uint64_t h = 0;
      for (double x : k) h = detail::splitmix64_mix<std::uint64_t>(h ^ std::bit_cast<std::uint64_t>(x));
      return static_cast<std::size_t>(h);
    }
  };
  std::vector<std::pair<Key, StepGeometry<SlopeInterval>>> slopes_geometry;
  std::vector<Key> corner_keys;  ///< of the enclosure's corners_, in order
  /// Slopes of every quantity, by (box, speeds and push): about 100 per
  /// enclosure, found through an open-addressing table of their indices
  /// (one allocation each instead of one per entry).
  using SlopeKey = std::array<double, 8>;
  std::vector<std::pair<SlopeKey, std::array<SlopeInterval, kQuantities>>> slopes;
  std::vector<std::int32_t> slot = std::vector<std::int32_t>(512, -1);

  /// The entry of `k`, made by `make` if new.
  template <typename F>
  const std::array<SlopeInterval, kQuantities>& slopes_of(const SlopeKey& k, F make) {
    if (2 * (slopes.size() + 1) > slot.size()) {  // keep the table at most half full
      slot.assign(2 * slot.size(), -1);
      for (std::size_t i = 0; i < slopes.size(); ++i) slot[free_slot(slopes[i].first)] = static_cast<std::int32_t>(i);
    }
    const std::size_t at = free_slot(k);
    if (slot[at] >= 0) return slopes[static_cast<std::size_t>(slot[at])].second;
    slot[at] = static_cast<std::int32_t>(slopes.size());
    slopes.emplace_back(k, make());
    return slopes.back().second;
  }
  /// The slot holding `k`, or the empty one where it belongs (linear probing).
  std::size_t free_slot(const SlopeKey& k) const {
    const std::size_t mask = slot.size() - 1;
    for (std::size_t at = Hash{}(k) & mask;; at = (at + 1) & mask) {
      if (slot[at] < 0 || slopes[static_cast<std::size_t>(slot[at])].first == k) return at;
    }
  }

  template <typename V, typename F>
  static const auto& find(V& cache, const Key& k, F make) {
    for (const auto& [key, value] : cache)
      if (key == k) return value;
    cache.emplace_back(k, make());
    return cache.back().second;
  }
};

SegmentEnclosure::SegmentEnclosure(const CommandSegment& segment, const Walker& walker, const Interval& speeds,
                                   int depth, bool reused)
    : segment_(segment), walker_(walker), speeds_(speeds) {
  using boost::numeric::hull;
  const CommandSegment& s = segment_;
  delta_push_ = s.end.push_off - s.start.push_off;
  delta_angle_ = s.end.step_angle - s.start.step_angle;
  push_box_ = hull(s.start.push_off, s.end.push_off) + s.push_error;
  angle_box_ = hull(s.start.step_angle, s.end.step_angle) + s.angle_error;
  natural_ = step_geometry(angle_box_, s.leg_length, walker_);
  monotone_ = monotone_angle(angle_box_) && finite(push_box_) && finite(s.leg_length) && s.leg_length.lower() > 0.0 &&
              finite(speeds_);
  if (!monotone_) return;
  // How much each quantity can bend along the segment: d^2/ds^2 =
  // (da, dp) H (da, dp) with H its second derivatives in the applied angle
  // and push-off, enclosed over the whole box (nested Jets).
  // The same interval at both ends holds the command at every position (the
  // exact command moves on a straight line between two of its points).
  const auto same = [](const Interval& a, const Interval& b) { return a.lower() == b.lower() && a.upper() == b.upper(); };
  constant_ = same(s.start.push_off, s.end.push_off) && same(s.start.step_angle, s.end.step_angle);
  if (!constant_) {
    using Second = ceres::Jet<ceres::Jet<Interval, 2>, 2>;
    const Second angle(ceres::Jet<Interval, 2>(angle_box_, 0), 0), push(ceres::Jet<Interval, 2>(push_box_, 1), 1);
    const Second leg{ceres::Jet<Interval, 2>(s.leg_length)}, speed{ceres::Jet<Interval, 2>(speeds_)};
    const auto q = quantities(speed, push, step_geometry(angle, leg, walker_));
    for (std::size_t k = 0; k < bend_.size(); ++k) {
      const auto& h = q[k].v;  // h[i].v[j]: d^2 / d(angle, push)_i d(angle, push)_j
      const Interval curve = delta_angle_ * delta_angle_ * h[0].v[0] + Interval(2.0) * delta_angle_ * delta_push_ * h[0].v[1] +
                             delta_push_ * delta_push_ * h[1].v[1];
      bend_[k] = finite(curve) ? boost::numeric::norm(curve) : kInf;
    }
  }
  Memo memo;
  memo.slopes.reserve(256);  // about 100 in all
  memo.slopes_geometry.reserve(64);
  memo.corner_keys.reserve(32);
  leaves_.reserve(64);
  for (int b = 0; b < 6; ++b) {
    first_leaf_[static_cast<std::size_t>(b)] = static_cast<std::uint32_t>(leaves_.size());
    Leaf whole;
    whole.speeds = speeds_;
    whole.angle_error = s.angle_error;
    whole.leg_length = s.leg_length;
    split(b, whole, depth, memo);
  }
  first_leaf_[6] = static_cast<std::uint32_t>(leaves_.size());
  // Worth it for a segment asked about many times (the verifier's pieces),
  // not for one enclosure.
  if (reused) {
    prepare_floors();
    prepare_outline();
  }
  // Kept as long as the enclosure: no spare capacity (a table of 10^5 nodes has as many).
  leaves_.shrink_to_fit();
  corners_.shrink_to_fit();
}

Control<Interval> SegmentEnclosure::command_at(const Interval& position) const {
  return {segment_.start.push_off + position * delta_push_, segment_.start.step_angle + position * delta_angle_};
}

// decide, value_at and enclose_monotone are flattened: every call inside is
// inlined, the interval products of ceres::Jet's operations among them. An
// out-of-line instance of a Jet operation is the one copy the linker keeps of
// all translation units' (bounds.cpp's among them), so this file's inlining
// limit (CMakeLists.txt) did not reach it: a verification is 12 % faster so.
// (Flattening the proved bounds' thresholds the same way made them 10 %
// slower: measured, not kept.)
[[gnu::flatten]] void SegmentEnclosure::decide(int bound, Leaf& leaf, Memo& memo) {
  const BoundSpec& spec = kBounds[static_cast<std::size_t>(bound)];
  const Interval error = push_face(segment_.push_error, spec.push_error);
  const Control<Interval> along = command_at(Interval(0.0, 1.0));
  const Interval push = along.push_off + error;
  leaf.decided = {false, false};
  leaf.end = {0, 0};
  for (int round = 0; round < 2; ++round) {
    // The box (all positions) with every decided coordinate at its corner.
    const Interval angle = along.step_angle + (leaf.decided[0] ? at3(leaf.angle_error, 2 * leaf.end[0]) : leaf.angle_error);
    const Interval leg = leaf.decided[1] ? at3(leaf.leg_length, 2 * leaf.end[1]) : leaf.leg_length;
    const Memo::Key box = Memo::key(angle, leg), inputs = Memo::key(leaf.speeds, push);
    const std::array<double, 8> both = {box[0], box[1], box[2], box[3], inputs[0], inputs[1], inputs[2], inputs[3]};
    const std::array<SlopeInterval, kQuantities>* q = &memo.slopes_of(both, [&] {
      const StepGeometry<SlopeInterval>& g = Memo::find(memo.slopes_geometry, box, [&] {
        return step_geometry(SlopeInterval(angle, 0), SlopeInterval(leg, 1), walker_);
      });
      return quantities(SlopeInterval(leaf.speeds), push, g);
    });
    const SlopeInterval& j = (*q)[static_cast<std::size_t>(spec.quantity)];
    leaf.slope = {j.v[0], j.v[1]};
    bool progress = false;
    for (std::size_t i = 0; i < 2; ++i) {
      if (leaf.decided[i]) continue;
      const bool rises = leaf.slope[i].lower() > 0.0, falls = leaf.slope[i].upper() < 0.0;
      if (!(rises || falls)) continue;
      leaf.decided[i] = true;
      leaf.end[i] = (rises == spec.minimise) ? 0 : 1;
      progress = true;
    }
    if (!progress || (leaf.decided[0] && leaf.decided[1])) break;
  }
  for (int e = 0; e < 2; ++e) {
    const Control<Interval>& at = e ? segment_.end : segment_.start;
    const Interval angle = at.step_angle + at3(leaf.angle_error, 2 * leaf.end[0]);
    const Interval leg = at3(leaf.leg_length, 2 * leaf.end[1]);
    const Memo::Key key = Memo::key(angle, leg);
    const auto known = std::find(memo.corner_keys.begin(), memo.corner_keys.end(), key);
    leaf.corner[static_cast<std::size_t>(e)] = static_cast<std::uint32_t>(known - memo.corner_keys.begin());
    if (known == memo.corner_keys.end()) {
      memo.corner_keys.push_back(key);
      corners_.push_back(step_geometry(angle, leg, walker_));
    }
  }
}

void SegmentEnclosure::split(int bound, Leaf leaf, int depth, Memo& memo) {
  decide(bound, leaf, memo);
  // The undecided coordinate whose remainder is largest.
  const std::array<double, 2> width = {boost::numeric::width(leaf.angle_error), boost::numeric::width(leaf.leg_length)};
  int worst = -1;
  double largest = 0.0, total = 0.0;
  for (int i = 0; i < 2; ++i) {
    if (leaf.decided[static_cast<std::size_t>(i)]) continue;
    const double r = boost::numeric::norm(leaf.slope[static_cast<std::size_t>(i)]) * width[static_cast<std::size_t>(i)];
    total += r;
    if (!(r <= largest)) {  // also takes a NaN or infinite remainder
      largest = r;
      worst = i;
    }
  }
  // Worth halving for: the squared next speed to 5e-4 (rad/s)^2 (a few
  // 1e-4 rad/s in the next speed); a margin
  // that the remainder leaves unproved at the worst speed of the range.
  const BoundSpec& spec = kBounds[static_cast<std::size_t>(bound)];
  bool tight = !(worst >= 0);
  if (!tight && spec.quantity == kSquaredNext) tight = total <= 5e-4;
  if (!tight && spec.quantity != kSquaredNext) {
    tight = value(bound, spec.speed_at(leaf.speeds), leaf, Interval(0.0, 1.0), nullptr).lower() >
            0.0;
  }
  if (tight) {
    leaves_.push_back(leaf);
    return;
  }
  // The slopes move most with the true speed: halve its range first (to a
  // quarter of what the segment sees; a cell uses only the parts it meets),
  // then the box.
  Leaf a = leaf, b = leaf;
  // (Only while halving makes the range smaller: a range a few subnormals
  // wide has no inner midpoint.)
  const double middle = boost::numeric::median(leaf.speeds);
  const bool halvable = middle > leaf.speeds.lower() && middle < leaf.speeds.upper();
  if (halvable && boost::numeric::width(leaf.speeds) > boost::numeric::width(speeds_) / 4.0) {
    std::tie(a.speeds, b.speeds) = boost::numeric::bisect(leaf.speeds);
  } else if (depth > 0) {
    if (worst == 0) std::tie(a.angle_error, b.angle_error) = boost::numeric::bisect(leaf.angle_error);
    else std::tie(a.leg_length, b.leg_length) = boost::numeric::bisect(leaf.leg_length);
    --depth;
  } else {
    leaves_.push_back(leaf);
    return;
  }
  split(bound, a, depth, memo);
  split(bound, b, depth, memo);
}

/// The corner geometries one enclose() needs at positions other than the
/// segment's ends: the bounds' leaves share most corners, and each costs a
/// cosine and a sine.
struct SegmentEnclosure::CornerCache {
  std::vector<std::pair<Memo::Key, StepGeometry<Interval>>> geometries;
};

[[gnu::flatten]] Interval SegmentEnclosure::value_at(int bound, double speed, const Leaf& leaf, double s, bool whole,
                                    CornerCache* cache) const {
  const BoundSpec& spec = kBounds[static_cast<std::size_t>(bound)];
  const Control<Interval> at = s == 0.0 ? segment_.start : s == 1.0 ? segment_.end : command_at(point(s));
  const Interval angle = at.step_angle + at3(leaf.angle_error, 2 * leaf.end[0]);
  const Interval leg = at3(leaf.leg_length, 2 * leaf.end[1]);
  const StepGeometry<Interval> g = whole ? corners_[leaf.corner[s == 0.0 ? 0 : 1]]
                                   : cache ? Memo::find(cache->geometries, Memo::key(angle, leg),
                                                        [&] { return step_geometry(angle, leg, walker_); })
                                           : step_geometry(angle, leg, walker_);
  Interval v = quantity(spec.quantity, point(speed), at.push_off + push_face(segment_.push_error, spec.push_error), g);
  // Mean-value remainder, from the corner, in the undecided coordinates.
  const std::array<Interval, 2> offset = {leaf.angle_error - at3(leaf.angle_error, 2 * leaf.end[0]),
                                          leaf.leg_length - at3(leaf.leg_length, 2 * leaf.end[1])};
  for (std::size_t i = 0; i < 2; ++i) {
    if (!leaf.decided[i]) v += leaf.slope[i] * offset[i];
  }
  return v;
}

Interval SegmentEnclosure::value(int bound, double speed, const Leaf& leaf, const Interval& position,
                                 CornerCache* cache) const {
  const BoundSpec& spec = kBounds[static_cast<std::size_t>(bound)];
  const double s0 = position.lower(), s1 = position.upper();
  // A constant command is the start's at every position; else both ends,
  // with the geometry precomputed at the segment's own ends.
  if (constant_) return value_at(bound, speed, leaf, 0.0, true, cache);
  const Interval first = value_at(bound, speed, leaf, s0, s0 == 0.0, cache);
  const Interval last = value_at(bound, speed, leaf, s1, s1 == 1.0, cache);
  // Between the ends the quantity bends by at most bend (s1 - s0)^2 / 8.
  const Interval span = Interval(s1) - Interval(s0);
  const double sag = (Interval(bend_[static_cast<std::size_t>(spec.quantity)]) * span * span / Interval(8.0)).upper();
  if (!std::isfinite(sag)) return Interval(-kInf, kInf);
  return Interval(OutwardRounding::down(std::min(first.lower(), last.lower()) - sag),
                  OutwardRounding::up(std::max(first.upper(), last.upper()) + sag));
}

Interval SegmentEnclosure::extreme(int bound, double w, const Interval& position, CornerCache* cache) const {
  double lo = kInf, hi = -kInf;
  bool any = false;
  const auto b = static_cast<std::size_t>(bound);
  for (std::size_t i = first_leaf_[b]; i < first_leaf_[b + 1]; ++i) {
    const Leaf& leaf = leaves_[i];
    if (w < leaf.speeds.lower() || w > leaf.speeds.upper()) continue;  // decided for other speeds
    const Interval v = value(bound, w, leaf, position, cache);
    lo = lower_of(lo, v.lower());
    hi = upper_of(hi, v.upper());
    any = true;
  }
  // No leaf for this speed (cannot happen inside `speeds`): nothing proved.
  return any ? Interval(lo, hi) : Interval(-kInf, kInf);
}

void SegmentEnclosure::prepare_floors() {
  // Each margin's least value over every true speed and position the segment
  // will be asked about: the least over its leaves, each at its worst speed
  // (monotone there) and over all positions. Only over speeds >= 0: w- is
  // even in the speed, so below 0 the margins no longer rise with it.
  if (!(speeds_.lower() >= 0.0)) return;
  for (FailureMode mode : kFailureModes) {
    const int bound = bound_of(mode);
    const BoundSpec& spec = kBounds[static_cast<std::size_t>(bound)];
    double least = kInf;
    for (std::size_t i = first_leaf_[static_cast<std::size_t>(bound)]; i < first_leaf_[static_cast<std::size_t>(bound) + 1]; ++i) {
      const Leaf& leaf = leaves_[i];
      least = lower_of(least, value(bound, spec.speed_at(leaf.speeds), leaf, Interval(0.0, 1.0), nullptr).lower());
    }
    margin_floor_[static_cast<std::size_t>(mode)] = least;
  }
}

void SegmentEnclosure::prepare_outline() {
  if (!std::all_of(margin_floor_.begin(), margin_floor_.end(), [](double floor) { return floor > 0.0; })) return;
  if (!(speeds_.upper() > speeds_.lower())) return;
  // Every point of the box is fall-free, so w+ > 0 on all of it: the squared
  // next speed is smooth there. Its second derivative in the true speed, over
  // the whole box (nested Jets), bounds how far it leaves the chord between
  // two anchors.
  using Second = ceres::Jet<ceres::Jet<Interval, 1>, 1>;
  const Second speed(ceres::Jet<Interval, 1>(speeds_, 0), 0);
  const Second push{ceres::Jet<Interval, 1>(push_box_)}, angle{ceres::Jet<Interval, 1>(angle_box_)},
      leg{ceres::Jet<Interval, 1>(segment_.leg_length)};
  const Interval curve = quantities(speed, push, step_geometry(angle, leg, walker_))[kSquaredNext].v[0].v[0];
  if (!finite(curve)) return;
  // Halved once here, rounded up: the chord's bound takes bend / 2.
  half_bend_down_ = OutwardRounding::up(0.5 * std::max(0.0, -curve.lower()));
  half_bend_up_ = OutwardRounding::up(0.5 * std::max(0.0, curve.upper()));
  for (std::size_t k = 0; k < anchor_speed_.size(); ++k) {
    const double w = k + 1 == anchor_speed_.size()
                         ? speeds_.upper()
                         : speeds_.lower() + (speeds_.upper() - speeds_.lower()) * static_cast<double>(k) / kAnchors;
    anchor_speed_[k] = w;
    anchor_top_[k] = extreme(kNextTop, w, Interval(0.0, 1.0), nullptr).upper();
    anchor_bottom_[k] = extreme(kNextBottom, w, Interval(0.0, 1.0), nullptr).lower();
  }
  outlined_ = true;
}

double SegmentEnclosure::chord_bound(double w, const std::array<double, kAnchors + 1>& values, double half_bend,
                                     bool above) const {
  // The anchors a <= w <= b around w (w is inside the prepared speeds).
  std::size_t k = 0;
  while (k + 2 < anchor_speed_.size() && w > anchor_speed_[k + 1]) ++k;
  const Interval a(anchor_speed_[k]), b(anchor_speed_[k + 1]), at(w);
  const Interval from_a = at - a;
  const Interval share = boost::numeric::intersect(from_a / (b - a), Interval(0.0, 1.0));
  // Every point's f(w) lies within bend / 2 (w - a)(b - w) of its chord, and
  // the chord between the bounds at the anchors bounds every point's chord.
  const Interval chord = Interval(values[k]) + share * (Interval(values[k + 1]) - Interval(values[k]));
  const Interval bulge = Interval(half_bend) * from_a * (b - at);
  return above ? (chord + bulge).upper() : (chord - bulge).lower();
}

StepEnclosure SegmentEnclosure::outline(const Interval& speed) const {
  StepEnclosure out;
  const bool inside = speed.lower() >= speeds_.lower() && speed.upper() <= speeds_.upper() && speed.lower() >= 0.0;
  if (!outlined_ || !monotone_ || !inside) return out;  // proves nothing
  out.margin_lo = margin_floor_;
  out.margin_hi.fill(kInf);
  // Rising with the true speed (w+ > 0 everywhere): the top at the fastest, the bottom at the slowest.
  const double top = chord_bound(speed.upper(), anchor_top_, half_bend_down_, true);
  const double bottom = chord_bound(speed.lower(), anchor_bottom_, half_bend_up_, false);
  out.next_hi = std::isnan(top) ? kInf : OutwardRounding::up(std::sqrt(std::max(0.0, top)));
  out.next_lo = std::isnan(bottom) ? 0.0 : std::max(0.0, OutwardRounding::down(std::sqrt(std::max(0.0, bottom))));
  return out;
}

[[gnu::flatten]] StepEnclosure SegmentEnclosure::enclose_monotone(const Interval& speed, const Interval& position) const {
  // Only clipped positions need geometries between the segment's ends.
  std::optional<CornerCache> cache;
  if (!constant_ && (position.lower() > 0.0 || position.upper() < 1.0)) cache.emplace();
  CornerCache* const corners = cache ? &*cache : nullptr;
  const auto bounded = [&](int bound) {
    const BoundSpec& spec = kBounds[static_cast<std::size_t>(bound)];
    return extreme(bound, spec.speed_at(speed), position, corners);
  };
  StepEnclosure out;
  for (FailureMode mode : kFailureModes) {
    const double floor = margin_floor_[static_cast<std::size_t>(mode)];
    out.margin_lo[static_cast<std::size_t>(mode)] = floor > 0.0 ? floor : bounded(bound_of(mode)).lower();
  }
  // Upper bounds only serve to recognise boxes that surely fall (the natural
  // extension suffices), and only where some mode is not excluded.
  constexpr auto fb = static_cast<std::size_t>(FailureMode::fall_back);
  if (std::all_of(out.margin_lo.begin(), out.margin_lo.end(), [](double lo) { return lo > 0.0; })) {
    out.margin_hi.fill(kInf);
  } else {
    const Step<Interval> natural = step(speed, push_box_, natural_);
    for (std::size_t m = 0; m < kFailureModeCount; ++m) out.margin_hi[m] = natural.margins[m].upper();
  }
  if (out.margin_hi[fb] > 0.0) {
    // The squared next speed: its top bounds every fall-free point's (w+ > 0
    // there, where it rises with speed and push-off); its bottom only where
    // every point reaches mid-stance: below that, fall-free points come as
    // close to w_next = 0 as they like.
    const double top = bounded(kNextTop).upper();
    out.next_hi = std::isnan(top) ? kInf : OutwardRounding::up(std::sqrt(std::max(0.0, top)));
    out.next_lo = 0.0;
    if (out.margin_lo[fb] > 0.0) {
      out.next_lo = std::max(0.0, OutwardRounding::down(std::sqrt(std::max(0.0, bounded(kNextBottom).lower()))));
    }
  }
  return out;
}

StepEnclosure SegmentEnclosure::enclose(const Interval& speed, const Interval& position_in) const {
  const bool inside = speed.lower() >= speeds_.lower() && speed.upper() <= speeds_.upper();
  // Positions outside the segment are not the segment's: clip.
  const Interval position(std::clamp(position_in.lower(), 0.0, 1.0), std::clamp(position_in.upper(), 0.0, 1.0));
  if (!monotone_ || !finite(speed) || speed.lower() < 0.0 || !inside) return enclose_natural(speed, push_box_, natural_);
  return enclose_monotone(speed, position);
}

StepEnclosure enclose_step(const StepBox& box, const Walker& walker) {
  CommandSegment s;
  s.push_error = box.push_off;
  s.angle_error = box.step_angle;
  s.leg_length = box.leg_length;
  return SegmentEnclosure(s, walker, box.speed, 4, false).enclose(box.speed);
}

}  // namespace ipwalk
