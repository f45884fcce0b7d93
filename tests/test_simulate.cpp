#include "ipwalk/simulate.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <random>

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/detail/simulate_lanes.hpp"

#include "fixtures.hpp"

namespace ipwalk {
namespace {

void expect_same_report(const SimulationReport& a, const SimulationReport& b) {
  EXPECT_EQ(a.runs, b.runs);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.falls, b.falls);
  EXPECT_EQ(a.falls_by_mode, b.falls_by_mode);
  EXPECT_EQ(a.final_speed, b.final_speed);  // bit for bit
}

TEST(Simulate, SameSeedSameResultWhateverTheThreads) {
  const Config c = testing::paper_config();
  const ControllerTable table = testing::constant_table(c, 6.0, 0.3);
  for (const bool vectorise : {true, false}) {
    SCOPED_TRACE(vectorise ? "vector path" : "scalar path");
    // 203 runs: the last block of 4 lanes is partly empty.
    SimulateOptions one{203, 300, 42, 1}, two{203, 300, 42, 2}, three{203, 300, 42, 3};
    one.vectorise = two.vectorise = three.vectorise = vectorise;
    const SimulationReport a = simulate(c, table, one);
    expect_same_report(a, simulate(c, table, two));
    expect_same_report(a, simulate(c, table, three));
    EXPECT_GT(a.falls, 0);
    EXPECT_LT(a.falls, a.runs);  // some runs fall, some survive: both kinds of lane are exercised
    SimulateOptions other = one;
    other.seed = 43;
    EXPECT_NE(simulate(c, table, other).final_speed, a.final_speed);  // another seed, another sample
  }
}

// The vector path runs the closed loop on a SIMD type: the table's segment
// by a branch-free search, its interpolation and the templated step map,
// whose +, -, *, /, sqrt are the IEEE operations of the scalar path; its cos
// and sin (SLEEF, within 1 ulp) may differ from the C library's by an ulp. So
// the lanes agree with closed_loop_step to a few ulps (amplified at most by
// the cancellation in 1 - cos phi), not bit for bit, and decide every failure
// mode alike except within that tolerance of a margin's zero. (Near a zero
// step angle the cancellation grows like 1 / phi: at phi = 0.001 an ulp of
// cos moves sqrt(drop) by about 1e-12; the tables here keep phi >= 0.05.)
constexpr double kLaneTolerance = 1e-12;

/// Random tables: evenly spaced nodes (ControllerTable's guessed segment) or
/// not (its binary search), 2 to 60 nodes, the speeds inside [0.2, 2.4] so
/// that measured speeds also fall below and above them.
ControllerTable random_table(std::mt19937_64& rng, bool even) {
  std::uniform_int_distribution<int> nodes(2, 60);
  std::uniform_real_distribution<double> push(0.0, 12.0), angle(0.05, 0.5), gap(0.2, 1.0);
  const int n = nodes(rng);
  std::vector<double> speeds, p, phi;
  double at = 0.2;
  for (int k = 0; k < n; ++k) {
    speeds.push_back(even ? 0.2 + 2.2 * k / (n - 1) : at);
    at += gap(rng);
    p.push_back(push(rng));
    phi.push_back(angle(rng));
  }
  if (!even && n > 1) {
    const double span = speeds.back() - 0.2;
    for (double& x : speeds) x = 0.2 + 2.2 * (x - 0.2) / span;
  }
  return ControllerTable(speeds, p, phi);
}

void expect_lane_agrees(const Step<double>& got, const Step<double>& ref) {
  ASSERT_NEAR(got.speed_minus, ref.speed_minus, kLaneTolerance);
  ASSERT_NEAR(got.speed_plus, ref.speed_plus, kLaneTolerance);
  ASSERT_EQ(std::isnan(got.speed_next), std::isnan(ref.speed_next));  // no swing-up: both NaN
  if (ref.margins[3] > 1e-6) {
    ASSERT_NEAR(got.speed_next, ref.speed_next, kLaneTolerance);
  }
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    ASSERT_NEAR(got.margins[m], ref.margins[m], kLaneTolerance) << "mode " << m;
    if (std::abs(ref.margins[m]) > kLaneTolerance) {
      ASSERT_EQ(got.margins[m] > 0.0, ref.margins[m] > 0.0);
    }
  }
}

bool same_bits(const Step<double>& a, const Step<double>& b) {
  const auto same = [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); };
  bool all = same(a.speed_minus, b.speed_minus) && same(a.speed_plus, b.speed_plus) && same(a.speed_next, b.speed_next);
  for (std::size_t m = 0; m < kFailureModeCount; ++m) all = all && same(a.margins[m], b.margins[m]);
  return all;
}

TEST(SimulateLanes, ClosedLoopStepAgreesWithTheScalarOne) {
  if (!detail::vector_path_available()) GTEST_SKIP() << "no AVX2 on this CPU (or build)";
  const Config c = testing::paper_config();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> speed(0.0, 2.8), unit(-1.0, 1.0);
  int identical = 0, total = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const ControllerTable table = random_table(rng, trial % 2 == 0);
    const detail::LaneTable lanes = detail::lane_table(table);
    for (int draw = 0; draw < 25; ++draw) {
      std::array<double, detail::kLanes> w;
      std::array<DisturbanceSample<double>, detail::kLanes> d;
      for (std::size_t l = 0; l < detail::kLanes; ++l) {
        w[l] = speed(rng);
        d[l] = {0.05 * unit(rng), unit(rng), 0.03 * unit(rng), 0.3 * unit(rng)};
      }
      if (draw == 0) w[0] = table.speeds()[table.size() / 2] - d[0].speed;  // measured about at a node
      const std::array<Step<double>, detail::kLanes> got = detail::closed_loop_step_lanes(lanes, c.walker, w, d);
      for (std::size_t l = 0; l < detail::kLanes; ++l) {
        const Step<double> ref = closed_loop_step(table, c.walker, w[l], d[l]);
        expect_lane_agrees(got[l], ref);
        if (::testing::Test::HasFatalFailure()) return;
        identical += same_bits(got[l], ref);
        ++total;
      }
    }
  }
  // Most lanes are bit for bit the scalar step (the two cos/sin mostly round alike).
  EXPECT_GT(identical, total / 4) << identical << " of " << total << " bit for bit";
  std::cout << identical << " of " << total << " lanes bit for bit the scalar closed_loop_step\n";
}

// Step for step along closed-loop trajectories, on the same random numbers:
// the lanes against closed_loop_step in double, each path following its own
// trajectory: the lanes must fall at the same step in the same mode and stay
// within a tiny tolerance of the scalar speed.
TEST(SimulateLanes, ClosedLoopTrajectoriesAgreeStepForStep) {
  if (!detail::vector_path_available()) GTEST_SKIP() << "no AVX2 on this CPU (or build)";
  const Config c = testing::paper_config();
  const ControllerTable tables[] = {testing::constant_table(c, 6.0, 0.3),
                                    testing::deadbeat_table(c, c.targets[1], 0.25, 40)};
  const Disturbance& box = c.disturbance;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), start(0.0, c.limits.speed_max);
  int falls = 0, survivors = 0;
  for (const ControllerTable& table : tables) {
    const detail::LaneTable lanes = detail::lane_table(table);
    for (int block = 0; block < 50; ++block) {
      std::array<double, detail::kLanes> scalar_speed, lane_speed, dl;
      std::array<bool, detail::kLanes> walking;
      for (std::size_t l = 0; l < detail::kLanes; ++l) {
        scalar_speed[l] = lane_speed[l] = start(rng);
        dl[l] = box.leg_length * unit(rng);
        walking[l] = true;
      }
      for (int k = 0; k < 400; ++k) {
        std::array<DisturbanceSample<double>, detail::kLanes> d;
        for (std::size_t l = 0; l < detail::kLanes; ++l) {
          d[l] = {dl[l], box.push_off * unit(rng), box.step_angle * unit(rng), box.speed * unit(rng)};
        }
        const std::array<Step<double>, detail::kLanes> got = detail::closed_loop_step_lanes(lanes, c.walker, lane_speed, d);
        for (std::size_t l = 0; l < detail::kLanes; ++l) {
          if (!walking[l]) continue;
          const Step<double> ref = closed_loop_step(table, c.walker, scalar_speed[l], d[l]);
          ASSERT_EQ(first_failure(got[l]), first_failure(ref)) << "block " << block << " lane " << l << " step " << k;
          if (first_failure(ref)) {
            walking[l] = false;
            ++falls;
            continue;
          }
          ASSERT_NEAR(got[l].speed_next, ref.speed_next, kLaneTolerance) << "step " << k;
          lane_speed[l] = got[l].speed_next;
          scalar_speed[l] = ref.speed_next;
        }
      }
      for (std::size_t l = 0; l < detail::kLanes; ++l) survivors += walking[l];
    }
  }
  EXPECT_GT(falls, 0);
  EXPECT_GT(survivors, 0);
}

// The whole Monte Carlo test on both paths, on the same random numbers: the
// same steps and falls (by mode), the same final speeds within the tolerance.
TEST(Simulate, VectorAndScalarPathsAgree) {
  if (!detail::vector_path_available()) GTEST_SKIP() << "no AVX2 on this CPU (or build)";
  const Config c = testing::paper_config();
  for (const ControllerTable& table :
       {testing::constant_table(c, 6.0, 0.3), testing::deadbeat_table(c, c.targets[1], 0.25, 40)}) {
    SimulateOptions vector{501, 1000, 3, 2}, scalar = vector;
    scalar.vectorise = false;
    const SimulationReport v = simulate(c, table, vector), s = simulate(c, table, scalar);
    EXPECT_EQ(v.steps, s.steps);
    EXPECT_EQ(v.falls, s.falls);
    EXPECT_EQ(v.falls_by_mode, s.falls_by_mode);
    ASSERT_EQ(v.final_speed.has_value(), s.final_speed.has_value());
    if (v.final_speed) {
      EXPECT_NEAR((*v.final_speed)[0], (*s.final_speed)[0], kLaneTolerance);
      EXPECT_NEAR((*v.final_speed)[1], (*s.final_speed)[1], kLaneTolerance);
    }
  }
}

TEST(Simulate, ConstantControlFallsByHeelStrike) {
  const Config c = testing::paper_config();
  const SimulationReport r = simulate(c, testing::constant_table(c, 6.0, 0.3), {1000, 1000, 1, 0});
  EXPECT_GT(r.falls, 0);
  EXPECT_EQ(r.falls, r.falls_by_mode[static_cast<std::size_t>(FailureMode::heel_strike)]);
  EXPECT_LT(r.steps, 1000LL * 1000LL);
  EXPECT_EQ(r.runs, 1000);
}

TEST(Simulate, SafeTableNeverFallsAndSettlesAtTheTarget) {
  const Config c = testing::conservative_config();
  const double target = c.targets[1];
  const SimulationReport r = simulate(c, testing::deadbeat_table(c, target, 0.25, 40), {300, 500, 7, 0});
  EXPECT_EQ(r.falls, 0);
  EXPECT_EQ(r.steps, 300LL * 500LL);
  ASSERT_TRUE(r.final_speed.has_value());
  EXPECT_NEAR((*r.final_speed)[0], target, 0.05);
  EXPECT_NEAR((*r.final_speed)[1], target, 0.05);
}

TEST(Simulate, ClosedLoopUsesTheMeasuredSpeedForTheControls) {
  const Config c = testing::paper_config();
  const ControllerTable table({0.0, 2.0}, {0.0, 10.0}, {0.2, 0.4});
  const DisturbanceSample<double> d{0.01, 0.1, -0.01, 0.05};
  const AppliedStep<double> a = applied_inputs(table, c.walker, 1.0, d);
  EXPECT_DOUBLE_EQ(a.speed_measured, 1.05);
  EXPECT_DOUBLE_EQ(a.push_off, 5.25 + 0.1);
  EXPECT_DOUBLE_EQ(a.step_angle, 0.305 - 0.01);
  EXPECT_DOUBLE_EQ(a.leg_length, c.walker.leg_length + 0.01);
  const Step<double> direct = step(1.0, a.push_off, a.step_angle, a.leg_length, c.walker);
  EXPECT_EQ(closed_loop_step(table, c.walker, 1.0, d).speed_next, direct.speed_next);
}

// Issue 7, item 5: a thread that cannot be created used to end in
// std::terminate while the pool unwound. In a child process whose address
// space leaves no room for thread stacks, the loop must still do every item.
TEST(ParallelFor, SurvivesThreadsThatCannotBeCreated) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "an address-space limit and ASan's shadow memory do not mix";
#else
  EXPECT_EQ(detail::resolve_threads(10000), detail::kMaxThreads);
  EXPECT_EQ(detail::resolve_threads(3), 3);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    long pages = 0;
    std::ifstream("/proc/self/statm") >> pages;
    const rlim_t room = static_cast<rlim_t>(pages) * static_cast<rlim_t>(sysconf(_SC_PAGESIZE)) + (24u << 20);
    const rlimit limit{room, room};
    if (setrlimit(RLIMIT_AS, &limit) != 0) _exit(3);
    std::vector<int> done(5000, 0);
    detail::parallel_for(done.size(), 200, [&](std::size_t i) { done[i] = 1; });
    _exit(std::count(done.begin(), done.end(), 1) == 5000 ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  EXPECT_EQ(WEXITSTATUS(status), 0);
#endif
}

}  // namespace
}  // namespace ipwalk
