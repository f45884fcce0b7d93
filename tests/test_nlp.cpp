#include "ipwalk/nlp.hpp"

#include <dlfcn.h>

#include <string>

#include <gtest/gtest.h>
#include <coin/IpUtils.hpp>
#include <coin/IpoptConfig.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

/// Eq. 16 computed independently of the NLP: the sum over the 16 corners of
/// D_max of (w_next - target)^2, the true speed w0 + dw clipped at 0.
double corner_objective(const Config& c, double measured, double target, const Control<double>& u) {
  const Disturbance& d = c.disturbance;
  double sum = 0.0;
  for (double sl : {-1.0, 1.0})
    for (double sp : {-1.0, 1.0})
      for (double sa : {-1.0, 1.0})
        for (double sw : {-1.0, 1.0}) {
          const StepGeometry<double> g =
              step_geometry(u.step_angle + sa * d.step_angle, c.walker.leg_length + sl * d.leg_length, c.walker);
          const double plus = speed_after_strike(swing_down(std::max(0.0, measured + sw * d.speed), g),
                                                 u.push_off + sp * d.push_off, g);
          const double next = swing_up_or_stall(plus, g);
          sum += (next - target) * (next - target);
        }
  return sum;
}

Config code_config() { return load_config(testing::source_path("grids/ranger-code.yaml")); }

TEST(Nlp, SeventeenStepsFiftyThreeVariables) {
  const auto steps = nlp_steps();
  ASSERT_EQ(steps.size(), 17u);
  EXPECT_EQ(steps[0], (std::array<int, 4>{0, 0, 0, 0}));
  EXPECT_EQ(2 + 3 * steps.size(), 53u);
  for (std::size_t k = 1; k < steps.size(); ++k)
    for (int s : steps[k]) EXPECT_EQ(std::abs(s), 1);
}

/// The test point of the derivative checks, and f evaluated at it with
/// coordinate v moved by -h and +h.
const std::array<double, 5> kPoint = {0.3, 6.0, 1.5, 1.6, 1.3};
template <typename F>
auto around(const F& f, std::size_t v, double h) {
  auto lo = kPoint, hi = kPoint;
  lo[v] -= h;
  hi[v] += h;
  return std::make_pair(f(lo), f(hi));
}

TEST(Nlp, JacobianMatchesCentralDifferences) {
  const Config c = code_config();
  const double h = 1e-6;
  for (const auto& sign : nlp_steps()) {
    const auto jac = step_constraint_jacobian(c, 1.1, sign, kPoint);
    for (std::size_t v = 0; v < 5; ++v) {
      const auto [b, a] = around([&](const std::array<double, 5>& x) { return step_constraint_values(c, 1.1, sign, x); }, v, h);
      for (std::size_t r = 0; r < 7; ++r) EXPECT_NEAR(jac[r][v], (a[r] - b[r]) / (2 * h), 1e-6) << "row " << r << " var " << v;
    }
  }
}

TEST(Nlp, HessianMatchesCentralDifferencesOfTheJacobian) {
  const Config c = code_config();
  const std::array<double, 7> lambda = {0.7, -1.3, 0.4, 2.0, -0.5, 1.1, 0.9};
  const double h = 1e-6;
  for (const auto& sign : nlp_steps()) {
    const auto hess = step_constraint_hessian(c, 1.1, sign, kPoint, lambda);
    for (std::size_t v = 0; v < 5; ++v) {
      const auto [b, a] = around([&](const std::array<double, 5>& x) { return step_constraint_jacobian(c, 1.1, sign, x); }, v, h);
      for (std::size_t u = 0; u < 5; ++u) {
        double fd = 0.0;
        for (std::size_t r = 0; r < 7; ++r) fd += lambda[r] * (a[r][u] - b[r][u]) / (2 * h);
        EXPECT_NEAR(hess[u][v], fd, 1e-5) << "entry " << u << "," << v;
        EXPECT_NEAR(hess[u][v], hess[v][u], 1e-12);
      }
    }
  }
}

TEST(Nlp, ConstraintsVanishOnTheModelsOwnStep) {
  const Config c = code_config();
  const Disturbance& d = c.disturbance;
  const double speed = 0.9, phi = 0.28, p = 5.0;
  for (const auto& s : nlp_steps()) {
    const Step<double> st = step(std::max(0.0, speed + s[3] * d.speed), p + s[1] * d.push_off, phi + s[2] * d.step_angle,
                                 c.walker.leg_length + s[0] * d.leg_length, c.walker);
    const auto g = step_constraint_values(c, speed, s, {phi, p, st.speed_minus, st.speed_plus, st.speed_next});
    for (int e = 0; e < 3; ++e) EXPECT_NEAR(g[e], 0.0, 1e-12);
    for (int m = 0; m < 4; ++m) EXPECT_NEAR(g[3 + m], st.margins[m], 1e-12);
  }
}

TEST(Nlp, SolvedPointIsFeasibleAtEveryCornerAndMinimisesEq16) {
  const Config c = code_config();
  const double speed = 0.8, target = c.targets[1];
  const NlpPoint pt = solve_point(c, speed, target);
  ASSERT_TRUE(pt.solved) << pt.status;
  EXPECT_GE(pt.control.push_off, 0.0);
  EXPECT_LE(pt.control.push_off, c.limits.push_off_max);
  EXPECT_GE(pt.control.step_angle, 0.0);
  EXPECT_LE(pt.control.step_angle, c.limits.step_angle_max);
  // Replay the 17 steps in double precision: no corner falls beyond Ipopt's tolerance.
  const Disturbance& d = c.disturbance;
  for (const auto& s : nlp_steps()) {
    const Step<double> st = step(std::max(0.0, speed + s[3] * d.speed), pt.control.push_off + s[1] * d.push_off,
                                 pt.control.step_angle + s[2] * d.step_angle, c.walker.leg_length + s[0] * d.leg_length,
                                 c.walker);
    for (double m : st.margins) EXPECT_GT(m, -1e-5);
  }
  // The nominal step decreases the Lyapunov function (eq. 15).
  const Step<double> nominal = step(speed, pt.control.push_off, pt.control.step_angle, c.walker.leg_length, c.walker);
  EXPECT_LE(std::abs(nominal.speed_next - target), std::abs(speed - target) + 1e-6);
  // The objective Ipopt reports is eq. 16, as computed independently.
  EXPECT_NEAR(pt.objective, corner_objective(c, speed, target, pt.control), 1e-5);
  // And it is a local minimum: nearby feasible-looking controls do no better by much.
  EXPECT_LT(pt.objective, corner_objective(c, speed, target, {pt.control.push_off * 0.7, pt.control.step_angle}) + 1e-9);
}

// Ipopt 3.11 reads getrusage about 5,000 times a solve, half of a solve's
// time here; nlp.cpp's cheaper CpuTime/SysTime must be the ones libipopt
// binds to (the program's own definitions, exported from the executable),
// and the CPU clock must still advance.
TEST(Nlp, IpoptTimesItselfWithIpwalksClock) {
#if IPOPT_VERSION_MAJOR == 3 && IPOPT_VERSION_MINOR < 14
  for (const char* symbol : {"_ZN5Ipopt7CpuTimeEv", "_ZN5Ipopt7SysTimeEv"}) {
    void* bound = dlsym(RTLD_DEFAULT, symbol);  // what libipopt's calls resolve to
    ASSERT_NE(bound, nullptr) << symbol;
    Dl_info where{};
    ASSERT_NE(dladdr(bound, &where), 0) << symbol;
    EXPECT_EQ(std::string(where.dli_fname).find("libipopt"), std::string::npos) << symbol << " is " << where.dli_fname << "'s";
  }
  const double start = Ipopt::CpuTime();
  while (Ipopt::CpuTime() == start) {
  }
  EXPECT_GT(Ipopt::CpuTime(), start);
#else
  GTEST_SKIP() << "Ipopt " << IPOPT_VERSION << " has the timing_statistics option";
#endif
}

TEST(Nlp, MumpsSkipsItsSaveSizeThroughIpwalksHook) {
#ifdef IPWALK_MUMPS_SAVE_SIZE_HOOK
  const char* symbol = "__dmumps_save_restore_MOD_dmumps_compute_memory_save";
  void* bound = dlsym(RTLD_DEFAULT, symbol);  // what libdmumps's calls resolve to
  ASSERT_NE(bound, nullptr) << symbol;
  Dl_info where{};
  ASSERT_NE(dladdr(bound, &where), 0) << symbol;
  EXPECT_EQ(std::string(where.dli_fname).find("mumps"), std::string::npos) << symbol << " is " << where.dli_fname << "'s";
  // And the solver still solves through it: a point of the robust problem.
  const Config c = code_config();
  EXPECT_TRUE(solve_point(c, 1.0, c.targets[1]).solved);
#else
  GTEST_SKIP() << "no MUMPS 5.3-5.x header found: MUMPS computes its save size";
#endif
}

TEST(Nlp, TablesDoNotDependOnTheProcessCount) {
  const Config c = code_config();
  NlpOptions one, two;
  one.processes = 1;
  two.processes = 2;
  const NlpTable a = design_nlp(c, c.targets[0], 6, one), b = design_nlp(c, c.targets[0], 6, two);
  ASSERT_EQ(a.points.size(), 6u);
  for (std::size_t k = 0; k < a.points.size(); ++k) {
    EXPECT_EQ(a.points[k].control.push_off, b.points[k].control.push_off);
    EXPECT_EQ(a.points[k].control.step_angle, b.points[k].control.step_angle);
    EXPECT_EQ(a.points[k].status, b.points[k].status);
    EXPECT_TRUE(a.points[k].solved) << a.points[k].status;
  }
  ASSERT_TRUE(a.table().has_value());
  EXPECT_EQ(a.table()->size(), 6u);
  const nlohmann::json j = to_json(a);
  EXPECT_EQ(j["points"].size(), 6u);
  for (const char* key : {"omega", "p", "phi", "status", "objective", "seconds"}) EXPECT_TRUE(j["points"][0].contains(key));
}

TEST(PaperCheck, FindsTheFallsOfAConstantTableAndReportsAGoalSet) {
  const Config c = testing::paper_config();
  const PaperCheck bad = paper_check(c, testing::constant_table(c, 6.0, 0.3), c.targets[1], 300);
  EXPECT_TRUE(bad.falls);
  // A safe table with a node at the target: there V cannot decrease, so the
  // paper's goal set is reported around it.
  const Config easy = testing::conservative_config();
  const double target = easy.limits.speed_max * 20 / 39;  // node 20 of 40
  const ControllerTable good = testing::deadbeat_table(easy, target, 0.25, 40);
  const PaperCheck ok = paper_check(easy, good, target, 300);
  EXPECT_FALSE(ok.falls);
  ASSERT_TRUE(ok.goal_set.has_value());
  EXPECT_LE((*ok.goal_set)[0], target);
  EXPECT_GE((*ok.goal_set)[1], target);
  EXPECT_LT((*ok.goal_set)[1] - (*ok.goal_set)[0], 0.2);
  for (const PaperCheckPoint& p : ok.points) EXPECT_LE(p.next_min, p.next_max);
}

}  // namespace
}  // namespace ipwalk
