// Speed of the pieces the issues set targets for. Run:
//   build/benchmarks/ipwalk_bench --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>
#include <random>
#include <string>

#include "ipwalk/bounds.hpp"
#include "ipwalk/design.hpp"
#include "ipwalk/interval.hpp"
#include "ipwalk/limits.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/nlp.hpp"
#include "ipwalk/simulate.hpp"
#include "ipwalk/verify.hpp"
#include "shipped.hpp"

namespace {

using namespace ipwalk;
using bench::code;
using bench::designed_table;
using bench::paper;

void BM_StepDouble(benchmark::State& state) {
  const Walker w = paper().walker;
  double speed = 1.1, push = 5.0, angle = 0.3;
  for (auto _ : state) {
    const Step<double> s = step(speed, push, angle, w.leg_length, w);
    benchmark::DoNotOptimize(s);
    speed = 1.1 + 1e-9 * s.speed_next;  // keep a dependency so the call is not hoisted
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_StepDouble);

void BM_StepInterval(benchmark::State& state) {
  const Walker w = paper().walker;
  const Interval speed(1.0, 1.1), push(4.5, 5.5), angle(0.28, 0.32), leg(0.912, 1.008);
  for (auto _ : state) {
    benchmark::DoNotOptimize(step(speed, push, angle, leg, w));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_StepInterval);

void BM_EncloseStep(benchmark::State& state) {
  const Walker w = paper().walker;
  const StepBox box{Interval(1.0, 1.1), Interval(4.5, 5.5), Interval(0.28, 0.32), Interval(0.912, 1.008)};
  for (auto _ : state) benchmark::DoNotOptimize(enclose_step(box, w));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EncloseStep);

/// The Monte Carlo test, 10^3 steps a run; args: runs (10^3: the paper's
/// test, 10^4: issue 12's figure), threads, 1 = the vector path / 0 = the
/// scalar reference path. Items = closed-loop steps.
constexpr int kIssueRuns = 10000, kIssueSteps = 1000;
void BM_Simulate(benchmark::State& state) {
  const ControllerTable& table = designed_table();
  SimulateOptions options{static_cast<int>(state.range(0)), kIssueSteps, 1, static_cast<int>(state.range(1))};
  options.vectorise = state.range(2) != 0;
  long long steps = 0;
  for (auto _ : state) {
    const SimulationReport r = simulate(paper(), table, options);
    steps += r.steps;
    benchmark::DoNotOptimize(r);
  }
  state.SetItemsProcessed(steps);
}
BENCHMARK(BM_Simulate)
    ->ArgsProduct({{1000, kIssueRuns}, {1, 2}, {1, 0}})
    ->ArgNames({"runs", "threads", "vector"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// The reference of issue 12: a plain single-threaded C++ loop of the same
/// closed loop (closed_loop_step in double, the paper's protocol), random
/// numbers from one splitmix64 generator per run, no vectorisation.
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t operator()() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
};
long long plain_loop(const Config& c, const ControllerTable& table, int runs, int steps, std::uint64_t seed) {
  long long total = 0;
  for (int r = 0; r < runs; ++r) {
    SplitMix64 rng{seed * 0x2545F4914F6CDD1DULL + static_cast<std::uint64_t>(r)};
    const auto unit = [](std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; };
    double speed = c.limits.speed_max * unit(rng());
    DisturbanceSample<double> d{c.disturbance.leg_length * (2.0 * unit(rng()) - 1.0), 0.0, 0.0, 0.0};
    for (int k = 0; k < steps; ++k) {
      const std::uint64_t bits = rng();
      const auto u = [&](int shift) { return static_cast<double>((bits >> shift) & ((1ULL << 21) - 1)) * 0x1.0p-20 - 1.0; };
      d.push_off = c.disturbance.push_off * u(0);
      d.step_angle = c.disturbance.step_angle * u(21);
      d.speed = c.disturbance.speed * u(42);
      const Step<double> s = closed_loop_step(table, c.walker, speed, d);
      ++total;
      if (first_failure(s)) break;
      speed = s.speed_next;
    }
  }
  return total;
}

void BM_PlainLoop(benchmark::State& state) {
  const ControllerTable& table = designed_table();
  long long steps = 0;
  for (auto _ : state) steps += plain_loop(paper(), table, kIssueRuns, kIssueSteps, 1);
  state.SetItemsProcessed(steps);
}
BENCHMARK(BM_PlainLoop)->Unit(benchmark::kMillisecond)->UseRealTime();

/// Issue 12's ratio, both measured in the same iteration (the machine's load
/// then weighs on both alike): `simulate` (10^4 x 10^3, 2 threads, vector
/// path) against the plain loop. Counters in M steps/s; run with
/// --benchmark_repetitions=N for the spread.
void BM_SimulateOverPlainLoop(benchmark::State& state) {
  const ControllerTable& table = designed_table();
  const SimulateOptions options{kIssueRuns, kIssueSteps, 1, 2};
  using Clock = std::chrono::steady_clock;
  double simulate_seconds = 0.0, plain_seconds = 0.0;
  long long simulate_steps = 0, plain_steps = 0;
  for (auto _ : state) {
    auto t0 = Clock::now();
    simulate_steps += simulate(paper(), table, options).steps;
    auto t1 = Clock::now();
    plain_steps += plain_loop(paper(), table, kIssueRuns, kIssueSteps, 1);
    auto t2 = Clock::now();
    simulate_seconds += std::chrono::duration<double>(t1 - t0).count();
    plain_seconds += std::chrono::duration<double>(t2 - t1).count();
  }
  const double simulate_rate = static_cast<double>(simulate_steps) / simulate_seconds * 1e-6;
  const double plain_rate = static_cast<double>(plain_steps) / plain_seconds * 1e-6;
  state.counters["simulate_Msteps_s"] = simulate_rate;
  state.counters["plain_Msteps_s"] = plain_rate;
  state.counters["ratio"] = simulate_rate / plain_rate;
}
BENCHMARK(BM_SimulateOverPlainLoop)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_VerifyTable(benchmark::State& state) {
  const ControllerTable& table = designed_table();
  for (auto _ : state) benchmark::DoNotOptimize(verify(paper(), table, paper().targets[1]));
}
BENCHMARK(BM_VerifyTable)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The design engine's level sets for one goal (medium target, a goal 1.2 x
/// the narrowest): items = goals.
void BM_LevelSets(benchmark::State& state) {
  const Config& c = paper();
  const WindowModel model = design_model(c, design_resolution(c));
  const Synthesis s(model, {1.25, 1.65}, design_front_options(c, design_resolution(c), VerifyOptions{}).synthesis);
  for (auto _ : state) benchmark::DoNotOptimize(s.levels());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LevelSets)->Unit(benchmark::kMillisecond);

/// The proved lower bound on the goal width, one target.
void BM_WidthBound(benchmark::State& state) {
  const Config& c = paper();
  for (auto _ : state) benchmark::DoNotOptimize(width_lower_bound(c, c.targets[static_cast<std::size_t>(state.range(0))]));
}
BENCHMARK(BM_WidthBound)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

/// `ipwalk limits` for the three targets: proofs and certified controllers.
void BM_LimitsThree(benchmark::State& state) {
  const Config& c = state.range(0) == 0 ? paper() : code();
  for (auto _ : state) benchmark::DoNotOptimize(limits(c, {}));
}
BENCHMARK(BM_LimitsThree)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

/// Designing and certifying the paper's three controllers, end to end (with
/// the proved lower bounds `ipwalk design` reports beside them).
void BM_DesignThree(benchmark::State& state) {
  const Config& c = state.range(0) == 0 ? paper() : code();
  for (auto _ : state) benchmark::DoNotOptimize(design(c, {}));
}
BENCHMARK(BM_DesignThree)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace

namespace {

/// One grid point of the paper's NLP (both start stages, Ipopt), single process.
void BM_NlpPoint(benchmark::State& state) {
  const Config& c = code();
  int k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(solve_point(c, c.limits.speed_max * (k++ % 50) / 49.0, c.targets[1]));
  }
}
BENCHMARK(BM_NlpPoint)->Unit(benchmark::kMillisecond)->UseRealTime();

/// A 50-point NLP table (worker processes: one per core); items = grid points.
void BM_NlpTable(benchmark::State& state) {
  const Config& c = code();
  for (auto _ : state) benchmark::DoNotOptimize(design_nlp(c, c.targets[1], 50));
  state.SetItemsProcessed(50 * state.iterations());
}
BENCHMARK(BM_NlpTable)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

}  // namespace
