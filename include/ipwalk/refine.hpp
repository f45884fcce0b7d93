// Refinement of a table node with Ceres: the paper's objective (eq. 16), the
// sum over the 16 corners of D_max of (w_next - w*)^2, minimised over the
// node's admissible control box, with derivatives by ceres::Jet through the
// same templated step map.
#pragma once

#include <array>

#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// Box of controls: [push_off_lo, push_off_hi] x [step_angle_lo, step_angle_hi].
struct ControlBox {
  double push_off_lo, push_off_hi;
  double step_angle_lo, step_angle_hi;
};

/// Eq. 16 at one measured speed: sum over the 16 corners of D_max of
/// (w_next - target)^2, the true speed being measured + dw (clipped at 0).
double corner_objective(const Config& config, double measured, double target, const Control<double>& control);

/// Minimises corner_objective over `box` from `start` (which must lie in it).
/// Returns the best control found (never worse than `start`).
Control<double> refine_node(const Config& config, double measured, double target, const Control<double>& start,
                            const ControlBox& box);

}  // namespace ipwalk
