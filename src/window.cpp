#include "ipwalk/window.hpp"

#include <array>
#include <limits>
#include <stdexcept>

#include "ipwalk/detail/window_lanes.hpp"
#include "ipwalk/interval.hpp"

namespace ipwalk {

WindowModel::WindowModel(const Config& config, int step_angle_steps, const DesignMargins& margins)
    : config_(config), margins_(margins) {
  for (double phi : evenly_spaced(config.limits.step_angle_max, step_angle_steps)) {
    if (usable(phi)) angles_.push_back({phi, corners_at(phi)});
  }
  lanes_ = detail::window_lanes_available();
  for (std::size_t c = 0; c < 4; ++c) {
    for (const Angle& a : angles_) {
      const StepGeometry<double>& g = a.corners[c];
      const std::array<double, 7> fields = {g.drop,     g.cos_twice,       g.sin_twice, g.flight_limit,
                                            g.mass_leg, g.fall_back_limit, g.push_gain};
      for (std::size_t f = 0; f < 7; ++f) columns_[c][f].push_back(fields[f]);
    }
  }
}

bool WindowModel::usable(double step_angle) const {
  const double dphi = config_.disturbance.step_angle;
  return step_angle - dphi > 0.0 && step_angle + dphi < 0.25 * M_PI && step_angle <= config_.limits.step_angle_max;
}

std::array<StepGeometry<double>, 4> WindowModel::corners_at(double step_angle) const {
  const Disturbance& d = config_.disturbance;
  const double leg = config_.walker.leg_length;
  return {step_geometry(step_angle - d.step_angle, leg - d.leg_length, config_.walker),
          step_geometry(step_angle - d.step_angle, leg + d.leg_length, config_.walker),
          step_geometry(step_angle + d.step_angle, leg - d.leg_length, config_.walker),
          step_geometry(step_angle + d.step_angle, leg + d.leg_length, config_.walker)};
}

PushOffRange WindowModel::push_off_range(int k, std::span<const SpeedTarget<double>> targets) const {
  PushOffRange r{0.0, config_.limits.push_off_max};
  // The window is the same in any order of the corners; this one empties it
  // soonest where it is empty: the top push-off is mostly that of the short
  // leg at the smaller angle (corner 0), the least mostly that of the long
  // leg at the larger (corner 3).
  const std::array<StepGeometry<double>, 4>& corners = angles_[static_cast<std::size_t>(k)].corners;
  for (const std::size_t c : {0u, 3u, 1u, 2u}) {
    const StepGeometry<double>& g = corners[c];
    const PushOffWindow<double> w = push_off_window(targets, config_.disturbance.push_off, margins_.heel_strike, g);
    if (!(w.flight_early > 0.0)) return PushOffRange{};
    r.lo = std::max(r.lo, w.least);
    r.hi = std::min(r.hi, w.most);
    if (r.empty()) return PushOffRange{};
  }
  return r;
}

std::array<PushOffRange, 4> WindowModel::push_off_ranges(int first, std::span<const SpeedTarget<double>> targets) const {
  std::array<PushOffRange, 4> out;
  if (!lanes_ || targets.empty() || targets.size() > detail::kLaneTargets) {
    for (int l = 0; l < 4; ++l) out[static_cast<std::size_t>(l)] = push_off_range(first + l, targets);
    return out;
  }
  std::array<detail::CornerColumns, 4> corners;
  for (std::size_t c = 0; c < 4; ++c) {
    const auto& f = columns_[c];
    corners[c] = {f[0].data(), f[1].data(), f[2].data(), f[3].data(), f[4].data(), f[5].data(), f[6].data()};
  }
  const detail::FourRanges r =
      detail::push_off_ranges_lanes(corners.data(), static_cast<std::size_t>(first), targets.data(), targets.size(),
                                    config_.disturbance.push_off, margins_.heel_strike, config_.limits.push_off_max);
  for (std::size_t l = 0; l < 4; ++l) out[l] = {r.lo[l], r.hi[l]};
  return out;
}

double WindowModel::slack_at(const std::array<StepGeometry<double>, 4>& corners, double push_off,
                             std::span<const SpeedTarget<double>> targets) const {
  double slack = std::min(push_off, config_.limits.push_off_max - push_off);
  for (const StepGeometry<double>& g : corners) {
    const PushOffWindow<double> w = push_off_window(targets, config_.disturbance.push_off, margins_.heel_strike, g);
    if (!(w.flight_early > 0.0)) return -std::numeric_limits<double>::infinity();
    slack = std::min({slack, push_off - w.least, w.most - push_off});
  }
  return std::isnan(slack) ? -std::numeric_limits<double>::infinity() : slack;
}

double WindowModel::slack(const Control<double>& control, std::span<const SpeedTarget<double>> targets) const {
  if (!usable(control.step_angle)) return -std::numeric_limits<double>::infinity();
  return slack_at(corners_at(control.step_angle), control.push_off, targets);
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
