// How the cost grows: verify against table rows and cells, design against
// the engine's speed pieces and its step-angle grid. Run:
//   build/benchmarks/ipwalk_growth_bench
// Each point is one run (the larger ones take seconds); the README's
// cost-growth table comes from it.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <random>
#include <string>

#include "ipwalk/design.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/verify.hpp"
#include "shipped.hpp"

namespace {

using namespace ipwalk;
using bench::designed_table;
using bench::paper;

/// The designed table at `rows` evenly spaced speeds: exactly (smooth, the
/// same controller) or each command moved by up to 0.05 of D's actuation error
/// (jagged: every node its own piece).
ControllerTable resampled(int rows, bool jagged) {
  const Config& c = paper();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<double> w, p, phi;
  for (int k = 0; k < rows; ++k) {
    const double speed = c.limits.speed_max * k / (rows - 1);
    const Control<double> u = designed_table().at(speed);
    const double jp = jagged ? 0.05 * c.disturbance.push_off * unit(rng) : 0.0;
    const double ja = jagged ? 0.05 * c.disturbance.step_angle * unit(rng) : 0.0;
    w.push_back(speed);
    p.push_back(std::clamp(u.push_off + jp, 0.0, c.limits.push_off_max));
    phi.push_back(std::clamp(u.step_angle + ja, 0.0, c.limits.step_angle_max));
  }
  return ControllerTable(w, p, phi);
}

void BM_VerifyRows(benchmark::State& state) {
  const ControllerTable table = resampled(static_cast<int>(state.range(0)), state.range(1) != 0);
  for (auto _ : state) {
    const VerifyReport r = verify(paper(), table, paper().targets[1]);
    state.counters["certified"] = r.certified;
  }
  state.counters["rows"] = static_cast<double>(state.range(0));
}
BENCHMARK(BM_VerifyRows)
    ->ArgsProduct({{10, 100, 1000, 10000, 100000}, {0, 1}})
    ->ArgNames({"rows", "jagged"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

void BM_VerifyCells(benchmark::State& state) {
  VerifyOptions o;
  o.cells = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(verify(paper(), designed_table(), paper().targets[1], o));
}
BENCHMARK(BM_VerifyCells)->RangeMultiplier(2)->Range(125, 16000)->ArgName("cells")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

/// design + certify of the medium target under `c` (the engine's grids changed).
void design_medium(benchmark::State& state, const Config& c) {
  for (auto _ : state) {
    const DesignReport r = design(c, {c.targets[1]});
    state.counters["certified"] = r.controllers.front().certified();
  }
}

/// The engine's measured-speed cells over [0, speed_max] are speed_max / dw
/// x pieces per dw.
void BM_DesignSpeedCells(benchmark::State& state) {
  Config c = paper();
  c.engine.measured_pieces = static_cast<int>(state.range(0));
  design_medium(state, c);
  state.counters["speed_cells"] = c.limits.speed_max / c.disturbance.speed * c.engine.measured_pieces;
}
BENCHMARK(BM_DesignSpeedCells)->RangeMultiplier(2)->Range(8, 256)->ArgName("pieces_per_dw")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

void BM_DesignAngleGrid(benchmark::State& state) {
  Config c = paper();
  c.engine.step_angle_steps = static_cast<int>(state.range(0));
  design_medium(state, c);
}
BENCHMARK(BM_DesignAngleGrid)->RangeMultiplier(2)->Range(32, 1024)->ArgName("angles")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace
