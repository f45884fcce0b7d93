#include "ipwalk/refine.hpp"

#include <algorithm>

#include <ceres/ceres.h>

#include "ipwalk/detail/search.hpp"

namespace ipwalk {
namespace {

/// Residuals of eq. 16: one per corner of D_max.
struct CornerResiduals {
  Config config;
  double measured;
  double target;

  template <typename T>
  bool operator()(const T* control, T* residual) const {
    const Disturbance& d = config.disturbance;
    int k = 0;
    for (double sl : {-1.0, 1.0})
      for (double sp : {-1.0, 1.0})
        for (double sa : {-1.0, 1.0})
          for (double sw : {-1.0, 1.0}) {
            const double speed = std::max(0.0, measured + sw * d.speed);  // w0' = w0 + dw
            const T leg(config.walker.leg_length + sl * d.leg_length);
            const StepGeometry<T> g = step_geometry(T(control[1] + sa * d.step_angle), leg, config.walker);
            const T plus = speed_after_strike(swing_down(T(speed), g), control[0] + sp * d.push_off, g);
            residual[k++] = swing_up_or_stall(plus, g) - T(target);
          }
    return true;
  }
};

}  // namespace

double corner_objective(const Config& config, double measured, double target, const Control<double>& control) {
  const CornerResiduals f{config, measured, target};
  const double x[2] = {control.push_off, control.step_angle};
  double r[16];
  f(x, r);
  double sum = 0.0;
  for (double v : r) sum += v * v;
  return sum;
}

Control<double> refine_node(const Config& config, double measured, double target, const Control<double>& start,
                            const ControlBox& box) {
  double x[2] = {std::clamp(start.push_off, box.push_off_lo, box.push_off_hi),
                 std::clamp(start.step_angle, box.step_angle_lo, box.step_angle_hi)};
  if (box.push_off_hi <= box.push_off_lo && box.step_angle_hi <= box.step_angle_lo) return start;
  ceres::Problem problem;
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<CornerResiduals, 16, 2>(new CornerResiduals{config, measured, target}), nullptr, x);
  if (box.push_off_hi > box.push_off_lo) {
    problem.SetParameterLowerBound(x, 0, box.push_off_lo);
    problem.SetParameterUpperBound(x, 0, box.push_off_hi);
  }
  if (box.step_angle_hi > box.step_angle_lo) {
    problem.SetParameterLowerBound(x, 1, box.step_angle_lo);
    problem.SetParameterUpperBound(x, 1, box.step_angle_hi);
  }
  if (!(box.push_off_hi > box.push_off_lo) || !(box.step_angle_hi > box.step_angle_lo)) {
    // A degenerate side of the box: hold that coordinate.
    std::vector<int> held;
    if (!(box.push_off_hi > box.push_off_lo)) held.push_back(0);
    if (!(box.step_angle_hi > box.step_angle_lo)) held.push_back(1);
    problem.SetManifold(x, new ceres::SubsetManifold(2, held));
  }
  detail::solve_small(problem, 50, 1e-10);
  const Control<double> refined{std::clamp(x[0], box.push_off_lo, box.push_off_hi),
                                std::clamp(x[1], box.step_angle_lo, box.step_angle_hi)};
  return corner_objective(config, measured, target, refined) <= corner_objective(config, measured, target, start)
             ? refined
             : start;
}

}  // namespace ipwalk
