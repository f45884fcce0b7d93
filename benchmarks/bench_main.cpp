// Speed of the pieces the issues set targets for. Run:
//   build/benchmarks/ipwalk_bench --benchmark_min_time=1
#include <benchmark/benchmark.h>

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

namespace {

using namespace ipwalk;

const Config& paper() {
  static const Config c = load_config(std::string(IPWALK_SOURCE_DIR) + "/grids/ranger-paper.yaml");
  return c;
}
const Config& code() {
  static const Config c = load_config(std::string(IPWALK_SOURCE_DIR) + "/grids/ranger-code.yaml");
  return c;
}

/// A certified table for the medium target (designed once, reused).
const ControllerTable& designed_table() {
  static const ControllerTable t = *design(paper(), {paper().targets[1]}).controllers.front().table;
  return t;
}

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

/// The paper's Monte Carlo test: 10^3 runs x 10^3 steps; items = closed-loop steps.
void BM_Simulate(benchmark::State& state) {
  const ControllerTable& table = designed_table();
  const SimulateOptions options{1000, 1000, 1, static_cast<int>(state.range(0))};
  long long steps = 0;
  for (auto _ : state) {
    const SimulationReport r = simulate(paper(), table, options);
    steps += r.steps;
    benchmark::DoNotOptimize(r);
  }
  state.SetItemsProcessed(steps);
}
BENCHMARK(BM_Simulate)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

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
