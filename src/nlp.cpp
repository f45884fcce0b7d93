#include "ipwalk/nlp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <random>

#include <sys/wait.h>
#include <unistd.h>

#include <ceres/ceres.h>
#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>
#include <coin/IpUtils.hpp>
#include <coin/IpoptConfig.h>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/detail/search.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/simulate.hpp"

#if IPOPT_VERSION_MAJOR == 3 && IPOPT_VERSION_MINOR < 14
// Ipopt before 3.14 times every task of every iteration with getrusage
// (CpuTime and SysTime, IpUtils.hpp; about 5,000 calls a solve, half of a
// solve's time on a virtual machine, and no option turns them off; 3.14's
// `timing_statistics` does). These definitions replace Ipopt's for the whole
// program (libipopt calls them through its PLT): the CPU clock reads the
// monotonic clock instead (no system call), so Ipopt's timing statistics
// report wall time and its max_cpu_time, which ipwalk never sets, would
// count wall time. The solver's iterates do not depend on them.
namespace Ipopt {
Number CpuTime() {
  return std::chrono::duration<Number>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
Number SysTime() { return 0.0; }
}  // namespace Ipopt
#endif

#ifdef IPWALK_MUMPS_SAVE_SIZE_HOOK
// MUMPS 5.3 to 5.x (Ipopt's linear solver) ends every call, and starts every
// solve, by computing the size a save file (JOB=7) of its whole structure
// would take: a walk over its 200-odd components by name, each a Fortran string
// comparison; a fifth of an NLP point here. Ipopt never saves, and the sizes
// only fill informational outputs (KEEP8(55-58), RINFO(7-8), RINFOG(17-18))
// that nothing reads, so this definition, which libdmumps calls through its
// PLT, reports them as 0. Factorisations and solutions do not depend on it
// (the NLP tables are the same byte for byte); CMake defines the macro only
// for a MUMPS version that has this routine (CMakeLists.txt, from dmumps_c.h).
extern "C" void __dmumps_save_restore_MOD_dmumps_compute_memory_save(void* /*id*/, std::int64_t* file_size,
                                                                     std::int64_t* structure_size) {
  *file_size = 0;
  *structure_size = 0;
}
#endif

namespace ipwalk {

std::vector<std::array<int, 4>> nlp_steps() {
  std::vector<std::array<int, 4>> steps = {{0, 0, 0, 0}};
  for (int sl : {-1, 1})
    for (int sp : {-1, 1})
      for (int sa : {-1, 1})
        for (int sw : {-1, 1}) steps.push_back({sl, sp, sa, sw});
  return steps;
}

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kPerStep = 7;   // 3 dynamics equalities + 4 no-fall inequalities
constexpr int kLocal = 5;     // phi, p, w_minus, w_plus, w_next of one step

/// The constraints of one simulated step in the squared form of docs/model.md,
/// on the model's own templated pieces: disturbed controls and leg, then
/// w_minus^2 = w0'^2 + drop', w_plus = ..., w_next^2 = w_plus^2 - drop', and
/// the four margins (>= 0).
template <typename T>
void step_constraints(const Config& c, double speed, const std::array<int, 4>& sign, const T* local, T* out) {
  const Disturbance& d = c.disturbance;
  const T& phi = local[0];
  const T& p = local[1];
  const T& w_minus = local[2];
  const T& w_plus = local[3];
  const T& w_next = local[4];
  const T leg = constant<T>(c.walker.leg_length + sign[0] * d.leg_length);
  const T push = p + constant<T>(sign[1] * d.push_off);
  const T angle = phi + constant<T>(sign[2] * d.step_angle);
  // w0' = w0 + dw, the true speed of that corner (a speed cannot be negative).
  const double start = std::max(0.0, speed + sign[3] * d.speed);
  const StepGeometry<T> g = step_geometry(angle, leg, c.walker);
  const Swing<T> swing = swing_at(w_minus, g);
  out[0] = w_minus * w_minus - (constant<T>(start * start) + g.drop);  // eq. 1, squared
  out[1] = w_plus - speed_after_strike(swing, push, g);             // eq. 2
  out[2] = w_next * w_next - (w_plus * w_plus - g.drop);            // eq. 3, squared
  const std::array<T, kFailureModeCount> m = failure_margins(swing, w_plus, push, g);  // eqs. 4-6
  for (std::size_t k = 0; k < kFailureModeCount; ++k) out[3 + k] = m[k];
}

/// The Jacobian of one step's constraints by forward-mode Jets.
void step_jacobian(const Config& c, double speed, const std::array<int, 4>& sign, const double* x, double* rows) {
  using J = ceres::Jet<double, kLocal>;
  J local[kLocal], out[kPerStep];
  for (int v = 0; v < kLocal; ++v) local[v] = J(x[v], v);
  step_constraints(c, speed, sign, local, out);
  for (int r = 0; r < kPerStep; ++r)
    for (int v = 0; v < kLocal; ++v) rows[r * kLocal + v] = out[r].v[v];
}

/// Second derivatives of one step's constraints, weighted by their
/// multipliers: sum_r lambda_r d2 g_r / dx dx (5 x 5), by nested Jets.
void step_hessian(const Config& c, double speed, const std::array<int, 4>& sign, const double* x, const double* lambda,
                  double* h) {
  using Inner = ceres::Jet<double, kLocal>;
  using J2 = ceres::Jet<Inner, kLocal>;
  J2 local[kLocal], out[kPerStep];
  for (int v = 0; v < kLocal; ++v) {
    Inner value(x[v], v);
    local[v] = J2(value, v);
  }
  step_constraints(c, speed, sign, local, out);
  for (int i = 0; i < kLocal * kLocal; ++i) h[i] = 0.0;
  for (int r = 0; r < kPerStep; ++r)
    for (int i = 0; i < kLocal; ++i)
      for (int j = 0; j < kLocal; ++j) h[i * kLocal + j] += lambda[r] * out[r].v[i].v[j];
}

/// One NLP of the paper at one table speed. With `full` false it is the
/// start problem: the nominal step only, objective (w_next - w*)^2 plus a
/// 1e-6 regularisation toward `regularise` (fractions of the control ranges).
class PointNlp : public Ipopt::TNLP {
 public:
  PointNlp(const Config& config, double speed, double target, bool full, std::array<double, 2> regularise,
           std::array<double, 2> start_control)
      : config_(config), speed_(speed), target_(target), full_(full), regularise_(regularise) {
    steps_ = nlp_steps();
    if (!full_) steps_.resize(1);
    start_.assign(static_cast<std::size_t>(2 + 3 * steps_.size()), 0.0);
    start_[0] = start_control[0];
    start_[1] = start_control[1];
    // Speeds of each step simulated with the start controls, kept in bounds.
    const double top = speed_unit(config_.walker);
    for (std::size_t k = 0; k < steps_.size(); ++k) {
      const auto& s = steps_[k];
      const Disturbance& d = config_.disturbance;
      const Step<double> st = step(std::max(0.0, speed + s[3] * d.speed), start_control[1] + s[1] * d.push_off,
                                   start_control[0] + s[2] * d.step_angle, config_.walker.leg_length + s[0] * d.leg_length,
                                   config_.walker);
      const auto clip = [&](double x) { return std::isfinite(x) ? std::clamp(x, 0.0, top) : 0.5 * top; };
      start_[2 + 3 * k] = clip(st.speed_minus);
      start_[3 + 3 * k] = clip(st.speed_plus);
      start_[4 + 3 * k] = clip(st.speed_next);
    }
  }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g, Ipopt::Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = static_cast<Ipopt::Index>(start_.size());
    m = static_cast<Ipopt::Index>(kPerStep * steps_.size() + (full_ ? 1 : 0));
    nnz_jac_g = static_cast<Ipopt::Index>(kPerStep * kLocal * steps_.size() + (full_ ? 1 : 0));
    nnz_h_lag = static_cast<Ipopt::Index>(3 + 12 * steps_.size());  // exact Hessian, lower triangle
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    x_l[0] = 0.0;
    x_u[0] = config_.limits.step_angle_max;
    x_l[1] = 0.0;
    x_u[1] = config_.limits.push_off_max;
    for (Ipopt::Index i = 2; i < n; ++i) {
      x_l[i] = 0.0;
      x_u[i] = speed_unit(config_.walker);  // every speed in [0, sqrt(g/l)]
    }
    for (std::size_t k = 0; k < steps_.size(); ++k) {
      for (int e = 0; e < 3; ++e) g_l[kPerStep * k + e] = g_u[kPerStep * k + e] = 0.0;
      for (int e = 3; e < kPerStep; ++e) {
        g_l[kPerStep * k + e] = 0.0;
        g_u[kPerStep * k + e] = 2e19;  // Ipopt's +infinity
      }
    }
    if (full_) {  // Lyapunov decrease on the nominal step
      g_l[m - 1] = -2e19;
      g_u[m - 1] = 0.0;
    }
    return true;
  }

  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool, Ipopt::Number*, Ipopt::Number*,
                          Ipopt::Index, bool, Ipopt::Number*) override {
    if (init_x) std::copy(start_.begin(), start_.begin() + n, x);
    return true;
  }

  bool eval_f(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number& f) override {
    f = objective(x);
    return true;
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad) override {
    std::fill(grad, grad + n, 0.0);
    if (full_) {
      for (std::size_t k = 1; k < steps_.size(); ++k) grad[4 + 3 * k] = 2.0 * (x[4 + 3 * k] - target_);  // eq. 16
    } else {
      grad[4] = 2.0 * (x[4] - target_);
      const auto [phi_r, p_r] = regularisation_point();
      grad[0] = 2e-6 * (x[0] - phi_r) / (config_.limits.step_angle_max * config_.limits.step_angle_max);
      grad[1] = 2e-6 * (x[1] - p_r) / (config_.limits.push_off_max * config_.limits.push_off_max);
    }
    return true;
  }

  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    for (std::size_t k = 0; k < steps_.size(); ++k) {
      const double local[kLocal] = {x[0], x[1], x[2 + 3 * k], x[3 + 3 * k], x[4 + 3 * k]};
      step_constraints(config_, speed_, steps_[k], local, g + kPerStep * k);
    }
    if (full_) g[m - 1] = (x[4] - target_) * (x[4] - target_) - (speed_ - target_) * (speed_ - target_);
    return true;
  }

  bool eval_jac_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Index, Ipopt::Index* rows,
                  Ipopt::Index* cols, Ipopt::Number* values) override {
    Ipopt::Index e = 0;
    for (std::size_t k = 0; k < steps_.size(); ++k) {
      const Ipopt::Index vars[kLocal] = {0, 1, static_cast<Ipopt::Index>(2 + 3 * k),
                                         static_cast<Ipopt::Index>(3 + 3 * k), static_cast<Ipopt::Index>(4 + 3 * k)};
      if (values == nullptr) {
        for (int c = 0; c < kPerStep; ++c)
          for (int v = 0; v < kLocal; ++v, ++e) {
            rows[e] = static_cast<Ipopt::Index>(kPerStep * k + c);
            cols[e] = vars[v];
          }
      } else {
        const double local[kLocal] = {x[vars[0]], x[vars[1]], x[vars[2]], x[vars[3]], x[vars[4]]};
        step_jacobian(config_, speed_, steps_[k], local, values + e);
        e += kPerStep * kLocal;
      }
    }
    if (full_) {
      if (values == nullptr) {
        rows[e] = m - 1;
        cols[e] = 4;
      } else {
        values[e] = 2.0 * (x[4] - target_);
      }
    }
    return true;
  }

  bool eval_h(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number obj_factor, Ipopt::Index m,
              const Ipopt::Number* lambda, bool, Ipopt::Index, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    // Entries: (0,0) (1,0) (1,1), then per step k with a, b, c = its speeds:
    // (a,0) (a,1) (a,a) (b,0) (b,1) (b,a) (b,b) (c,0) (c,1) (c,a) (c,b) (c,c).
    if (values == nullptr) {
      rows[0] = 0; cols[0] = 0;
      rows[1] = 1; cols[1] = 0;
      rows[2] = 1; cols[2] = 1;
      Ipopt::Index e = 3;
      for (std::size_t k = 0; k < steps_.size(); ++k) {
        for (int r = 2; r < kLocal; ++r) {
          const auto row = static_cast<Ipopt::Index>(r + 3 * k);
          for (int cidx = 0; cidx <= r; ++cidx, ++e) {
            rows[e] = row;
            cols[e] = cidx < 2 ? cidx : static_cast<Ipopt::Index>(cidx + 3 * k);
          }
        }
      }
      return true;
    }
    values[0] = values[1] = values[2] = 0.0;
    Ipopt::Index e = 3;
    for (std::size_t k = 0; k < steps_.size(); ++k) {
      const double local[kLocal] = {x[0], x[1], x[2 + 3 * k], x[3 + 3 * k], x[4 + 3 * k]};
      double h[kLocal * kLocal];
      step_hessian(config_, speed_, steps_[k], local, lambda + kPerStep * k, h);
      values[0] += h[0];
      values[1] += h[1 * kLocal + 0];
      values[2] += h[1 * kLocal + 1];
      for (int r = 2; r < kLocal; ++r)
        for (int cidx = 0; cidx <= r; ++cidx) values[e++] = h[r * kLocal + cidx];
      // The objective and the Lyapunov constraint: squares of w_next.
      const double w_next_weight = (full_ ? (k >= 1 ? 2.0 * obj_factor : 2.0 * lambda[m - 1]) : 2.0 * obj_factor);
      values[e - 1] += w_next_weight;  // (c, c)
    }
    if (!full_) {  // the start problem's regularisation
      values[0] += obj_factor * 2e-6 / (config_.limits.step_angle_max * config_.limits.step_angle_max);
      values[2] += obj_factor * 2e-6 / (config_.limits.push_off_max * config_.limits.push_off_max);
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Ipopt::Index n, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*,
                         Ipopt::Number obj_value, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    solution_.assign(x, x + n);
    objective_ = obj_value;
  }

  Ipopt::SolverReturn status() const { return status_; }
  const std::vector<double>& solution() const { return solution_; }
  double final_objective() const { return objective_; }

 private:
  std::array<double, 2> regularisation_point() const {
    return {regularise_[0] * config_.limits.step_angle_max, regularise_[1] * config_.limits.push_off_max};
  }

  double objective(const double* x) const {
    if (full_) {
      double sum = 0.0;
      for (std::size_t k = 1; k < steps_.size(); ++k) sum += (x[4 + 3 * k] - target_) * (x[4 + 3 * k] - target_);
      return sum;  // eq. 16: the 16 corner steps, not the nominal one
    }
    const auto [phi_r, p_r] = regularisation_point();
    const double a = (x[0] - phi_r) / config_.limits.step_angle_max, b = (x[1] - p_r) / config_.limits.push_off_max;
    return (x[4] - target_) * (x[4] - target_) + 1e-6 * (a * a + b * b);
  }

  Config config_;
  double speed_, target_;
  bool full_;
  std::array<double, 2> regularise_;
  std::vector<std::array<int, 4>> steps_;
  std::vector<double> start_;
  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
  std::vector<double> solution_;
  double objective_ = 0.0;
};

std::string status_name(Ipopt::SolverReturn s) {
  switch (s) {
    case Ipopt::SUCCESS: return "success";
    case Ipopt::MAXITER_EXCEEDED: return "max_iterations";
    case Ipopt::CPUTIME_EXCEEDED: return "cpu_time";
    case Ipopt::STOP_AT_TINY_STEP: return "tiny_step";
    case Ipopt::STOP_AT_ACCEPTABLE_POINT: return "acceptable";
    case Ipopt::LOCAL_INFEASIBILITY: return "infeasible";
    case Ipopt::USER_REQUESTED_STOP: return "user_stop";
    case Ipopt::DIVERGING_ITERATES: return "diverging";
    case Ipopt::RESTORATION_FAILURE: return "restoration_failure";
    case Ipopt::ERROR_IN_STEP_COMPUTATION: return "step_error";
    case Ipopt::INVALID_NUMBER_DETECTED: return "invalid_number";
    case Ipopt::TOO_FEW_DEGREES_OF_FREEDOM: return "too_few_degrees_of_freedom";
    case Ipopt::INVALID_OPTION: return "invalid_option";
    case Ipopt::OUT_OF_MEMORY: return "out_of_memory";
    default: return "internal_error";
  }
}

Ipopt::SmartPtr<Ipopt::IpoptApplication> make_solver(const NlpOptions& options) {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetNumericValue("tol", options.tolerance);
  app->Options()->SetNumericValue("constr_viol_tol", options.tolerance);
  app->Options()->SetIntegerValue("max_iter", options.max_iterations);
  app->Options()->SetStringValue("hessian_approximation", "exact");
  app->Options()->SetStringValue("mu_strategy", "adaptive");
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");
  // The problem is tiny: the default 1000 % extra MUMPS workspace makes every
  // factorisation map and unmap megabytes.
  app->Options()->SetIntegerValue("mumps_mem_percent", 50);
  // "" skips reading an ipopt.opt file from the working directory, so a
  // stray file cannot change the baseline.
  if (app->Initialize("") != Ipopt::Solve_Succeeded) throw std::runtime_error("Ipopt failed to initialise");
  return app;
}

/// The start problem's residuals: (w_next - w*) on the undisturbed step and
/// the 1e-6 regularisation toward `regularise` (as 1e-3 x normalised offsets).
struct StartResiduals {
  Config config;
  double speed, target;
  std::array<double, 2> regularise;  ///< (phi, p)
  template <typename T>
  bool operator()(const T* x, T* r) const {  // x = (phi, p)
    const StepGeometry<T> g = step_geometry(x[0], T(config.walker.leg_length), config.walker);
    r[0] = swing_up_or_stall(speed_after_strike(swing_down(T(speed), g), x[1], g), g) - T(target);
    r[1] = 1e-3 * (x[0] - regularise[0]) / config.limits.step_angle_max;
    r[2] = 1e-3 * (x[1] - regularise[1]) / config.limits.push_off_max;
    return true;
  }
};

std::array<double, 2> start_control(const Config& config, double speed, double target, std::array<double, 2> regularise) {
  double x[2] = {regularise[0], regularise[1]};
  ceres::Problem problem;
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StartResiduals, 3, 2>(
                               new StartResiduals{config, speed, target, regularise}),
                           nullptr, x);
  problem.SetParameterLowerBound(x, 0, 0.0);
  problem.SetParameterUpperBound(x, 0, config.limits.step_angle_max);
  problem.SetParameterLowerBound(x, 1, 0.0);
  problem.SetParameterUpperBound(x, 1, config.limits.push_off_max);
  detail::solve_small(problem, 100, 1e-14);
  return {x[0], x[1]};
}

NlpPoint solve_with(Ipopt::IpoptApplication* app, const Config& config, double speed, double target,
                    const NlpOptions& options) {
  const auto start = Clock::now();
  NlpPoint point;
  point.speed = speed;
  for (const auto& regularise : options.starts) {
    ++point.attempts;
    // Stage 1: the undisturbed single-step problem, from the regularisation
    // target. Its bound-constrained least-squares form is solved with Ceres
    // (a tenth of an Ipopt solve); where that start would fall on the
    // nominal step, Ipopt solves it with the no-fall constraints.
    const std::array<double, 2> mid = {regularise[0] * config.limits.step_angle_max,
                                       regularise[1] * config.limits.push_off_max};
    std::array<double, 2> from = start_control(config, speed, target, mid);
    if (first_failure(step(speed, from[1], from[0], config.walker.leg_length, config.walker))) {
      Ipopt::SmartPtr<PointNlp> first = new PointNlp(config, speed, target, false, regularise, mid);
      app->OptimizeTNLP(Ipopt::GetRawPtr(first));
      if (Ipopt::IsValid(app->Statistics())) point.iterations += app->Statistics()->IterationCount();
      if (first->status() == Ipopt::SUCCESS) from = {first->solution()[0], first->solution()[1]};
      else from = mid;
    }
    // Stage 2: the robust problem from there.
    Ipopt::SmartPtr<PointNlp> full = new PointNlp(config, speed, target, true, regularise, from);
    app->OptimizeTNLP(Ipopt::GetRawPtr(full));
    if (Ipopt::IsValid(app->Statistics())) point.iterations += app->Statistics()->IterationCount();
    point.status = status_name(full->status());
    if (!full->solution().empty()) {
      point.control = {full->solution()[1], full->solution()[0]};
      point.objective = full->final_objective();
    }
    if (full->status() == Ipopt::SUCCESS) {
      point.solved = true;
      break;
    }
  }
  point.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return point;
}

/// A point as it crosses a pipe from a worker process.
struct WirePoint {
  double speed, push_off, step_angle, objective, seconds;
  int solved, attempts, iterations;
  char status[32];
};

WirePoint to_wire(const NlpPoint& p) {
  WirePoint w{p.speed, p.control.push_off, p.control.step_angle, p.objective, p.seconds, p.solved ? 1 : 0,
              p.attempts, p.iterations, {}};
  std::snprintf(w.status, sizeof w.status, "%s", p.status.c_str());
  return w;
}

NlpPoint from_wire(const WirePoint& w) {
  NlpPoint p;
  p.speed = w.speed;
  p.control = {w.push_off, w.step_angle};
  p.objective = w.objective;
  p.seconds = w.seconds;
  p.solved = w.solved != 0;
  p.attempts = w.attempts;
  p.iterations = w.iterations;
  p.status = std::string(w.status, strnlen(w.status, sizeof w.status));
  return p;
}

/// Solves every speed, spreading them over worker processes (point k goes to
/// worker k mod n). A worker that dies leaves its points to the parent.
std::vector<NlpPoint> solve_all(const Config& config, const std::vector<double>& speeds, double target,
                                const NlpOptions& options) {
  const Deadline limit(options.time_limit, "nlp");
  char stage[64];
  std::snprintf(stage, sizeof stage, "nlp: target %.3f rad/s, points solved", target);
  StageProgress progress(options.progress, stage, speeds.size());
  // A point not started before the deadline is not solved.
  const auto solve = [&](Ipopt::IpoptApplication* app, std::size_t k) {
    if (!limit.passed()) return solve_with(app, config, speeds[k], target, options);
    NlpPoint late;
    late.speed = speeds[k];
    late.status = "time limit";
    return late;
  };
  std::vector<std::optional<NlpPoint>> results(speeds.size());
  const int workers = std::min<int>(detail::resolve_threads(options.processes), static_cast<int>(speeds.size()));
  if (workers > 1) {
    std::vector<std::pair<pid_t, int>> children;  // pid, read end
    // Buffered output would otherwise be written again by the children.
    std::fflush(nullptr);
    std::cout.flush();
    std::cerr.flush();
    for (int w = 0; w < workers; ++w) {
      int fd[2];
      if (pipe(fd) != 0) break;
      const pid_t pid = fork();
      if (pid < 0) {
        close(fd[0]);
        close(fd[1]);
        break;
      }
      if (pid == 0) {  // worker
        close(fd[0]);
        Ipopt::SmartPtr<Ipopt::IpoptApplication> app = make_solver(options);
        for (std::size_t k = static_cast<std::size_t>(w); k < speeds.size(); k += static_cast<std::size_t>(workers)) {
          const WirePoint wire = to_wire(solve(Ipopt::GetRawPtr(app), k));
          const auto index = static_cast<std::uint64_t>(k);
          if (write(fd[1], &index, sizeof index) != sizeof index || write(fd[1], &wire, sizeof wire) != sizeof wire) _exit(1);
        }
        close(fd[1]);
        _exit(0);
      }
      close(fd[1]);
      children.emplace_back(pid, fd[0]);
    }
    for (const auto& [pid, fd] : children) {
      std::uint64_t index = 0;
      WirePoint wire{};
      while (read(fd, &index, sizeof index) == sizeof index && read(fd, &wire, sizeof wire) == sizeof wire) {
        if (index < results.size()) results[index] = from_wire(wire);
        progress.done();
      }
      close(fd);
      int status = 0;
      waitpid(pid, &status, 0);
    }
  }
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  for (std::size_t k = 0; k < speeds.size(); ++k) {
    if (results[k]) continue;
    if (!Ipopt::IsValid(app)) app = make_solver(options);
    results[k] = solve(Ipopt::GetRawPtr(app), k);
    progress.done();
  }
  std::vector<NlpPoint> out;
  for (auto& r : results) out.push_back(std::move(*r));
  return out;
}

}  // namespace

std::array<double, 7> step_constraint_values(const Config& config, double speed, const std::array<int, 4>& sign,
                                             const std::array<double, 5>& local) {
  std::array<double, 7> out;
  step_constraints(config, speed, sign, local.data(), out.data());
  return out;
}

std::array<std::array<double, 5>, 7> step_constraint_jacobian(const Config& config, double speed,
                                                              const std::array<int, 4>& sign,
                                                              const std::array<double, 5>& local) {
  double rows[kPerStep * kLocal];
  step_jacobian(config, speed, sign, local.data(), rows);
  std::array<std::array<double, 5>, 7> out;
  for (int r = 0; r < kPerStep; ++r)
    for (int v = 0; v < kLocal; ++v) out[static_cast<std::size_t>(r)][static_cast<std::size_t>(v)] = rows[r * kLocal + v];
  return out;
}

std::array<std::array<double, 5>, 5> step_constraint_hessian(const Config& config, double speed,
                                                             const std::array<int, 4>& sign,
                                                             const std::array<double, 5>& local,
                                                             const std::array<double, 7>& multipliers) {
  double h[kLocal * kLocal];
  step_hessian(config, speed, sign, local.data(), multipliers.data(), h);
  std::array<std::array<double, 5>, 5> out;
  for (int i = 0; i < kLocal; ++i)
    for (int j = 0; j < kLocal; ++j) out[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = h[i * kLocal + j];
  return out;
}

NlpPoint solve_point(const Config& config, double speed, double target, const NlpOptions& options) {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = make_solver(options);
  return solve_with(Ipopt::GetRawPtr(app), config, speed, target, options);
}

std::optional<ControllerTable> NlpTable::table() const {
  std::vector<double> w, p, phi;
  for (const NlpPoint& pt : points) {
    if (!pt.solved) continue;
    w.push_back(pt.speed);
    p.push_back(pt.control.push_off);
    phi.push_back(pt.control.step_angle);
  }
  if (w.size() < 2) return std::nullopt;
  return ControllerTable(w, p, phi, name);
}

NlpTable design_nlp(const Config& config, double target, int points, const NlpOptions& options) {
  if (points < 2) throw InputError("nlp: --points must be at least 2, got " + std::to_string(points));
  const auto start = Clock::now();
  NlpTable t;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s-nlp-w%.3f", config.name.c_str(), target);
  t.name = buf;
  t.target = target;
  t.points = solve_all(config, evenly_spaced(config.limits.speed_max, points), target, options);
  t.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return t;
}

nlohmann::json to_json(const NlpTable& t) {
  nlohmann::json points = nlohmann::json::array();
  for (const NlpPoint& p : t.points) {
    points.push_back({{"omega", p.speed},
                      {"p", p.control.push_off},
                      {"phi", p.control.step_angle},
                      {"status", p.status},
                      {"solved", p.solved},
                      {"attempts", p.attempts},
                      {"iterations", p.iterations},
                      {"objective", p.objective},
                      {"seconds", p.seconds}});
  }
  const auto table = t.table();
  return {{"name", t.name},
          {"target", t.target},
          {"table", table ? table_to_json(*table) : nlohmann::json()},
          {"seconds", t.seconds},
          {"points", points}};
}

// ------------------------------------------------------------ paper's check

namespace {

/// w_next of the closed-loop step at a search point, with a sign.
struct NextSpeed {
  const ControllerTable* table;
  const Walker* walker;
  double sign;
  template <typename T>
  T operator()(const std::array<T, 5>& x) const {
    const Step<T> s = closed_loop_step(*table, *walker, x[0], DisturbanceSample<T>{x[1], x[2], x[3], x[4]});
    return T(sign) * s.speed_next;
  }
};

}  // namespace

PaperCheck paper_check(const Config& config, const ControllerTable& table, double target, int samples,
                       std::uint64_t seed) {
  PaperCheck check;
  check.target = target;
  const Disturbance& d = config.disturbance;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(-M_PI / 2, M_PI / 2);
  std::vector<bool> may_increase;
  for (double w : table.speeds()) {
    const detail::SearchBox box{{w, 0.0, 0.0, 0.0, 0.0}, {0.0, d.leg_length, d.push_off, d.step_angle, d.speed}};
    PaperCheckPoint pt;
    pt.speed = w;
    pt.next_min = std::numeric_limits<double>::infinity();
    pt.next_max = -pt.next_min;
    double worst_v = -std::numeric_limits<double>::infinity();
    std::array<double, 5> z_min{}, z_max{};
    const auto consider = [&](const std::array<double, 5>& z) {
      const std::array<double, 5> x = box.point(z.data());
      const Step<double> s = closed_loop_step(table, config.walker, x[0], DisturbanceSample<double>{x[1], x[2], x[3], x[4]});
      if (first_failure(s)) {
        pt.falls = true;
        return;
      }
      if (s.speed_next < pt.next_min) {
        pt.next_min = s.speed_next;
        z_min = z;
      }
      if (s.speed_next > pt.next_max) {
        pt.next_max = s.speed_next;
        z_max = z;
      }
      worst_v = std::max(worst_v, (s.speed_next - target) * (s.speed_next - target));
    };
    // Corners of D, random samples, then a local search from the extremes.
    for (int corner = 0; corner < 16; ++corner) {
      std::array<double, 5> z{};
      for (int b = 0; b < 4; ++b) z[static_cast<std::size_t>(b) + 1] = (corner >> b & 1) ? M_PI / 2 : -M_PI / 2;
      consider(z);
    }
    for (int s = 0; s < samples; ++s) {
      std::array<double, 5> z{};
      for (std::size_t i = 1; i < 5; ++i) z[i] = angle(rng);
      consider(z);
    }
    if (!pt.falls && std::isfinite(pt.next_min)) {
      detail::minimise_in_box(box, NextSpeed{&table, &config.walker, 1.0}, z_min);
      detail::minimise_in_box(box, NextSpeed{&table, &config.walker, -1.0}, z_max);
      consider(z_min);
      consider(z_max);
    }
    pt.lyapunov_decrease = !pt.falls && worst_v < (w - target) * (w - target);
    check.falls = check.falls || pt.falls;
    may_increase.push_back(!pt.lyapunov_decrease);
    check.points.push_back(pt);
  }
  for (std::size_t k = 0; k < check.points.size(); ++k) {
    if (!may_increase[k]) continue;
    const double w = check.points[k].speed;
    if (!check.goal_set) check.goal_set = std::array<double, 2>{w, w};
    (*check.goal_set)[0] = std::min((*check.goal_set)[0], w);
    (*check.goal_set)[1] = std::max((*check.goal_set)[1], w);
  }
  return check;
}

nlohmann::json to_json(const std::vector<NlpTable>& tables, const std::string& config_label) {
  nlohmann::json controllers = nlohmann::json::array();
  double seconds = 0.0;
  for (const NlpTable& t : tables) {
    controllers.push_back(to_json(t));
    seconds += t.seconds;
  }
  return {{"config", config_label}, {"controllers", controllers}, {"seconds", seconds}};
}

nlohmann::json to_json(const PaperCheck& c) {
  nlohmann::json points = nlohmann::json::array();
  for (const PaperCheckPoint& p : c.points) {
    points.push_back({{"omega", p.speed}, {"next_min", p.next_min}, {"next_max", p.next_max}, {"falls", p.falls},
                      {"lyapunov_decrease", p.lyapunov_decrease}});
  }
  return {{"description", "the paper's sampling check at the table's grid points (not a proof)"},
          {"target", c.target},
          {"falls", c.falls},
          {"goal_set", c.goal_set ? nlohmann::json(*c.goal_set) : nlohmann::json()},
          {"points", points}};
}

}  // namespace ipwalk
