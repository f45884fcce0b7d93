// Internal: small Ceres solves. Local minimisation of a smooth function of
// (true speed, dl, dp, dphi, dw) over a box, with Ceres' gradient solver and
// derivatives by Jet (the verifier's counterexample search, the paper's
// check), and small bounded least-squares problems.
#pragma once

#include <array>
#include <cmath>

#include <ceres/ceres.h>

namespace ipwalk::detail {

/// The box as x = center + half * sin(z): every z maps inside, so an
/// unconstrained solver never leaves it.
struct SearchBox {
  std::array<double, 5> center;
  std::array<double, 5> half;

  template <typename T>
  std::array<T, 5> point(const T* z) const {
    using std::sin;
    std::array<T, 5> x;
    for (std::size_t i = 0; i < 5; ++i) x[i] = center[i] + half[i] * sin(z[i]);
    return x;
  }
};

/// f over the box in the unconstrained coordinates z, for Ceres.
template <typename F>
struct BoxCost {
  SearchBox box;
  F f;
  template <typename T>
  bool operator()(const T* z, T* cost) const {
    cost[0] = f(box.point(z));
    return true;
  }
};

/// Minimises f(box.point(z)) from z (in place). F is a functor with
/// `template <typename T> T operator()(const std::array<T, 5>& x) const`.
template <typename F>
void minimise_in_box(const SearchBox& box, const F& f, std::array<double, 5>& z, int iterations = 60) {
  ceres::GradientProblem problem(new ceres::AutoDiffFirstOrderFunction<BoxCost<F>, 5>(new BoxCost<F>{box, f}));
  ceres::GradientProblemSolver::Options options;
  options.max_num_iterations = iterations;
  options.logging_type = ceres::SILENT;
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(options, problem, z.data(), &summary);
}

/// Solves a small dense least-squares problem quietly (Ceres' trust region,
/// dense QR): the refinement and the NLP's start problem.
inline void solve_small(ceres::Problem& problem, int iterations, double function_tolerance) {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = iterations;
  options.function_tolerance = function_tolerance;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
}

}  // namespace ipwalk::detail
