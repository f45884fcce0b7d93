#include "ipwalk/window.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ipwalk/detail/window_lanes.hpp"
#include "ipwalk/interval.hpp"

namespace ipwalk {

WindowModel::WindowModel(const Config& config, int step_angle_steps, const DesignMargins& margins)
    : config_(config), margins_(margins), guard_disturbance_(scaled(config.disturbance, margins.safe_scale)) {
  if (!(margins.safe_scale >= 1.0)) throw std::invalid_argument("design: a safe scale must be at least 1");
  for (double phi : evenly_spaced(config.limits.step_angle_max, step_angle_steps)) {
    if (usable(phi)) angles_.push_back({phi, corners_at(config.disturbance, phi), corners_at(guard_disturbance_, phi)});
  }
  lanes_ = detail::window_lanes_available();
  for (std::size_t c = 0; c < 4; ++c) {
    for (const Angle& a : angles_) {
      for (auto [corners, columns] : {std::pair{&a.corners, &columns_}, std::pair{&a.guard, &guard_columns_}}) {
        const StepGeometry<double>& g = (*corners)[c];
        const std::array<double, 7> fields = {g.drop,     g.cos_twice,       g.sin_twice, g.flight_limit,
                                              g.mass_leg, g.fall_back_limit, g.push_gain};
        for (std::size_t f = 0; f < 7; ++f) (*columns)[c][f].push_back(fields[f]);
      }
    }
  }
}

bool WindowModel::usable(double step_angle) const {
  const double dphi = std::max(config_.disturbance.step_angle, guard_disturbance_.step_angle);
  return step_angle - dphi > 0.0 && step_angle + dphi < 0.25 * M_PI && step_angle <= config_.limits.step_angle_max;
}

WindowModel::Corners WindowModel::corners_at(const Disturbance& d, double step_angle) const {
  const double leg = config_.walker.leg_length;
  return {step_geometry(step_angle - d.step_angle, leg - d.leg_length, config_.walker),
          step_geometry(step_angle - d.step_angle, leg + d.leg_length, config_.walker),
          step_geometry(step_angle + d.step_angle, leg - d.leg_length, config_.walker),
          step_geometry(step_angle + d.step_angle, leg + d.leg_length, config_.walker)};
}

PushOffRange WindowModel::range_at(const Corners& corners, double push_error,
                                   std::span<const SpeedTarget<double>> targets) const {
  PushOffRange r{0.0, config_.limits.push_off_max};
  // The window is the same in any order of the corners; this one empties it
  // soonest where it is empty: the top push-off is mostly that of the short
  // leg at the smaller angle (corner 0), the least mostly that of the long
  // leg at the larger (corner 3).
  for (const std::size_t c : {0u, 3u, 1u, 2u}) {
    const PushOffWindow<double> w = push_off_window(targets, push_error, margins_.heel_strike, corners[c]);
    if (!(w.flight_early > 0.0)) return PushOffRange{};
    r.lo = std::max(r.lo, w.least);
    r.hi = std::min(r.hi, w.most);
    if (r.empty()) return PushOffRange{};
  }
  return r;
}

SpeedTarget<double> WindowModel::guard_target(std::span<const SpeedTarget<double>> targets) const {
  // The targets cover the measurement's D window in [0, speed_max], in order.
  const double smax = config_.limits.speed_max;
  const double widen = guard_disturbance_.speed - config_.disturbance.speed;
  return {std::max(0.0, targets.front().speed_lo - widen), std::min(smax, targets.back().speed_hi + widen), 0.0, smax};
}

PushOffRange WindowModel::guard_range(int k, std::span<const SpeedTarget<double>> targets) const {
  const SpeedTarget<double> guard = guard_target(targets);
  return range_at(angles_[static_cast<std::size_t>(k)].guard, guard_disturbance_.push_off, {&guard, 1});
}

namespace {

PushOffRange intersection(const PushOffRange& a, const PushOffRange& b) {
  const PushOffRange r{std::max(a.lo, b.lo), std::min(a.hi, b.hi)};
  return r.empty() ? PushOffRange{} : r;
}

}  // namespace

PushOffRange WindowModel::push_off_range(int k, std::span<const SpeedTarget<double>> targets) const {
  const PushOffRange r = range_at(angles_[static_cast<std::size_t>(k)].corners, config_.disturbance.push_off, targets);
  if (!guarded() || r.empty()) return r;
  return intersection(r, guard_range(k, targets));
}

std::array<PushOffRange, 4> WindowModel::push_off_ranges(int first, std::span<const SpeedTarget<double>> targets) const {
  std::array<PushOffRange, 4> out;
  if (!lanes_ || targets.empty() || targets.size() > detail::kLaneTargets) {
    for (int l = 0; l < 4; ++l) out[static_cast<std::size_t>(l)] = push_off_range(first + l, targets);
    return out;
  }
  const auto lanes = [&](const Columns& columns, const SpeedTarget<double>* t, std::size_t n, double push_error) {
    std::array<detail::CornerColumns, 4> corners;
    for (std::size_t c = 0; c < 4; ++c) {
      const auto& f = columns[c];
      corners[c] = {f[0].data(), f[1].data(), f[2].data(), f[3].data(), f[4].data(), f[5].data(), f[6].data()};
    }
    return detail::push_off_ranges_lanes(corners.data(), static_cast<std::size_t>(first), t, n, push_error,
                                         margins_.heel_strike, config_.limits.push_off_max);
  };
  const detail::FourRanges r = lanes(columns_, targets.data(), targets.size(), config_.disturbance.push_off);
  for (std::size_t l = 0; l < 4; ++l) out[l] = {r.lo[l], r.hi[l]};
  if (guarded()) {
    const SpeedTarget<double> guard = guard_target(targets);
    const detail::FourRanges g = lanes(guard_columns_, &guard, 1, guard_disturbance_.push_off);
    for (std::size_t l = 0; l < 4; ++l) out[l] = out[l].empty() ? PushOffRange{} : intersection(out[l], {g.lo[l], g.hi[l]});
  }
  return out;
}

double WindowModel::slack_at(const Corners& corners, double push_off, double push_error,
                             std::span<const SpeedTarget<double>> targets) const {
  double slack = std::min(push_off, config_.limits.push_off_max - push_off);
  for (const StepGeometry<double>& g : corners) {
    const PushOffWindow<double> w = push_off_window(targets, push_error, margins_.heel_strike, g);
    if (!(w.flight_early > 0.0)) return -std::numeric_limits<double>::infinity();
    slack = std::min({slack, push_off - w.least, w.most - push_off});
  }
  return std::isnan(slack) ? -std::numeric_limits<double>::infinity() : slack;
}

double WindowModel::slack(const Control<double>& control, std::span<const SpeedTarget<double>> targets) const {
  if (!usable(control.step_angle)) return -std::numeric_limits<double>::infinity();
  const double at_d = slack_at(corners_at(config_.disturbance, control.step_angle), control.push_off,
                               config_.disturbance.push_off, targets);
  if (!guarded()) return at_d;
  const SpeedTarget<double> guard = guard_target(targets);
  return std::min(at_d, slack_at(corners_at(guard_disturbance_, control.step_angle), control.push_off,
                                 guard_disturbance_.push_off, {&guard, 1}));
}

#if !defined(IPWALK_HAVE_VECTOR_PATH)
namespace detail {
bool window_lanes_available() { return false; }
FourRanges push_off_ranges_lanes(const CornerColumns*, std::size_t, const SpeedTarget<double>*, std::size_t, double,
                                 double, double) {
  throw std::logic_error("design: this build has no vector path (x86-64 with AVX2)");
}
}  // namespace detail
#endif

}  // namespace ipwalk
