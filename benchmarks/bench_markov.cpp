// Speed of ipwalk markov (issue 10: a 50-node table at 2000 bins under 5 s,
// the sparse solve under 0.2 s). Run:
//   build/benchmarks/ipwalk_markov_bench --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <string>

#include "ipwalk/detail/markov_chain.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/markov.hpp"
#include "ipwalk/nlp.hpp"
#include "shipped.hpp"

namespace {

using namespace ipwalk;
using bench::paper;

/// The paper's NLP table for the medium target: 50 nodes (solved once).
const ControllerTable& nlp_table() {
  static const ControllerTable t = *design_nlp(paper(), paper().targets[1], 50).table();
  return t;
}

MarkovOptions options(int bins) {
  MarkovOptions o;
  o.bins = bins;
  o.target = paper().targets[1];
  return o;
}

/// The whole command's work: chain, bounds, estimates, goal set (verify).
void BM_Markov(benchmark::State& state) {
  const MarkovOptions o = options(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(markov(paper(), nlp_table(), o));
}
BENCHMARK(BM_Markov)->Arg(500)->Arg(2000)->Unit(benchmark::kMillisecond)->Iterations(1);

/// The chain of one leg-length stratum.
void BM_MarkovChain(benchmark::State& state) {
  const MarkovOptions o = options(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(detail::build_chain(paper(), nlp_table(), o, detail::leg_strata(paper().disturbance, o.leg_pieces)[0]));
}
BENCHMARK(BM_MarkovChain)->Arg(2000)->Unit(benchmark::kMillisecond)->Iterations(1);

/// One sparse solve (I - Q) t = 1 with UMFPACK on the midpoint chain.
void BM_MarkovSparseSolve(benchmark::State& state) {
  static const detail::IntervalChain chain = detail::build_chain(paper(), nlp_table(), options(2000), detail::leg_strata(paper().disturbance, 6)[0]);
  const std::vector<char> none(static_cast<std::size_t>(chain.bins) + 2, 0);
  for (auto _ : state) benchmark::DoNotOptimize(detail::expected_steps_point(chain.estimate, none));
  state.counters["nonzeros"] = static_cast<double>(chain.estimate.nonZeros());
}
BENCHMARK(BM_MarkovSparseSolve)->Unit(benchmark::kMillisecond);

}  // namespace
