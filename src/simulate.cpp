#include "ipwalk/simulate.hpp"

#include <algorithm>
#include <chrono>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/detail/simulate_lanes.hpp"

namespace ipwalk {
namespace {

struct RunResult {
  long long steps = 0;
  std::optional<FailureMode> fall;
  double final_speed = 0.0;
};

/// One run's random numbers, counter based: draw c of run r is
/// splitmix64(key_r + (c + 1) * golden) with key_r = splitmix64 of (seed, r),
/// so that every draw depends on (seed, run, counter) alone, whatever the
/// thread count, the vector width or the order the runs are done in.
/// Counter 0: the start speed; 1: dl; detail::kFirstStepDraw + k: the errors
/// of step k (the vector path draws the same bits).
class RunStream {
 public:
  RunStream(const Config& config, std::uint64_t seed, std::size_t run)
      : key_(detail::stream_seed(seed, run)), box_(config.disturbance) {
    start_speed_ = config.limits.speed_max * unit53(draw(0));          // uniform over [0, speed_max]
    d_.leg_length = box_.leg_length * (2.0 * unit53(draw(1)) - 1.0);  // dl once per run
  }
  std::uint64_t key() const { return key_; }
  double start_speed() const { return start_speed_; }
  double leg_length() const { return d_.leg_length; }

  /// The errors of step k: dl of the run, dp, dphi, dw uniform on D.
  const DisturbanceSample<double>& at_step(int k) {
    // Three uniform draws on [-1, 1) from one 64-bit word, 21 bits each (a
    // grid of 2^21 levels per error: finer than any effect a step could show).
    const std::uint64_t bits = draw(detail::kFirstStepDraw + static_cast<std::uint64_t>(k));
    constexpr std::uint64_t kMask = (1ULL << 21) - 1;
    const auto unit = [&](int shift) { return static_cast<double>((bits >> shift) & kMask) * 0x1.0p-20 - 1.0; };
    d_.push_off = box_.push_off * unit(0);
    d_.step_angle = box_.step_angle * unit(21);
    d_.speed = box_.speed * unit(42);
    return d_;
  }

 private:
  std::uint64_t draw(std::uint64_t counter) const { return detail::stream_seed(key_, counter); }
  /// [0, 1) from 53 random bits.
  static double unit53(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

  std::uint64_t key_;
  Disturbance box_;
  double start_speed_ = 0.0;
  DisturbanceSample<double> d_{0.0, 0.0, 0.0, 0.0};
};

/// Where a run is after a step; false once it has fallen.
bool advance(RunResult& r, double& speed, const Step<double>& s) {
  ++r.steps;
  if (const auto mode = first_failure(s)) {
    r.fall = mode;
    return false;
  }
  speed = s.speed_next;
  return true;
}

/// The scalar reference path: one run, closed_loop_step in double.
RunResult run_scalar(const Config& config, const ControllerTable& table, int steps, std::uint64_t seed,
                     std::size_t run) {
  RunStream stream(config, seed, run);
  double speed = stream.start_speed();
  RunResult r;
  for (int k = 0; k < steps; ++k) {
    if (!advance(r, speed, closed_loop_step(table, config.walker, speed, stream.at_step(k)))) return r;
  }
  r.final_speed = speed;
  return r;
}

/// The vector path: runs first .. first + count - 1 (count <= kLanes) side by
/// side (detail::run_lanes), from the same streams as run_scalar.
void run_block(const Config& config, const detail::LaneTable& table, int steps, std::uint64_t seed,
               std::size_t first, std::size_t count, RunResult* out) {
  std::array<detail::LaneRun, detail::kLanes> lanes{};
  for (std::size_t l = 0; l < count; ++l) {
    const RunStream stream(config, seed, first + l);
    lanes[l] = {stream.key(), stream.start_speed(), stream.leg_length()};
  }
  std::array<detail::LaneOutcome, detail::kLanes> outcomes{};
  detail::run_lanes(table, config.walker, config.disturbance, steps, lanes.data(), count, outcomes.data());
  for (std::size_t l = 0; l < count; ++l) {
    out[l].steps = outcomes[l].steps;
    if (outcomes[l].fall >= 0) out[l].fall = kFailureModes[static_cast<std::size_t>(outcomes[l].fall)];
    out[l].final_speed = outcomes[l].final_speed;
  }
}

}  // namespace

SimulationReport simulate(const Config& config, const ControllerTable& table, const SimulateOptions& options) {
  if (options.runs < 0 || options.runs > SimulateOptions::kMaxRuns) {
    throw InputError("simulate: --runs " + std::to_string(options.runs) + " must lie in [0, " +
                     std::to_string(SimulateOptions::kMaxRuns) + "]");
  }
  if (options.steps < 0 || options.steps > SimulateOptions::kMaxSteps) {
    throw InputError("simulate: --steps " + std::to_string(options.steps) + " must lie in [0, " +
                     std::to_string(SimulateOptions::kMaxSteps) + "]");
  }
  const auto start = std::chrono::steady_clock::now();
  const Deadline limit(options.time_limit, "simulate");
  std::vector<RunResult> runs(static_cast<std::size_t>(options.runs));
  std::vector<char> done(runs.size(), 0);  // a run not started before the deadline is not run
  StageProgress progress(options.progress, "simulate: runs", runs.size());
  if (options.vectorise && detail::vector_path_available()) {
    // Work item b: runs kLanes b ... kLanes (b + 1) - 1, written to their own slots.
    const detail::LaneTable lanes = detail::lane_table(table);
    const std::size_t blocks = (runs.size() + detail::kLanes - 1) / detail::kLanes;
    detail::parallel_for(blocks, options.threads, [&](std::size_t b) {
      if (limit.passed()) return;
      const std::size_t first = b * detail::kLanes, count = std::min(detail::kLanes, runs.size() - first);
      run_block(config, lanes, options.steps, options.seed, first, count, runs.data() + first);
      std::fill_n(done.begin() + static_cast<std::ptrdiff_t>(first), count, 1);
      progress.done(count);
    });
  } else {
    detail::parallel_for(runs.size(), options.threads, [&](std::size_t r) {
      if (limit.passed()) return;
      runs[r] = run_scalar(config, table, options.steps, options.seed, r);
      done[r] = 1;
      progress.done();
    });
  }
  SimulationReport report;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    if (!done[k]) {
      report.timed_out = true;
      continue;
    }
    const RunResult& r = runs[k];
    ++report.runs;
    report.steps += r.steps;
    if (r.fall) {
      ++report.falls;
      ++report.falls_by_mode[static_cast<std::size_t>(*r.fall)];
    } else {
      lo = std::min(lo, r.final_speed);
      hi = std::max(hi, r.final_speed);
    }
  }
  if (lo <= hi) report.final_speed = std::array<double, 2>{lo, hi};
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report.steps_per_second = report.seconds > 0 ? static_cast<double>(report.steps) / report.seconds : 0.0;
  return report;
}

namespace detail {

LaneTable lane_table(const ControllerTable& table) {
  return {table.speeds().data(), table.push_off().data(), table.step_angle().data(), table.size()};
}

#if defined(IPWALK_HAVE_VECTOR_PATH)
bool vector_path_available() { return __builtin_cpu_supports("avx2"); }
#else
bool vector_path_available() { return false; }
namespace {
[[noreturn]] void no_vector_path() {
  throw std::logic_error("simulate: this build has no vector path (x86-64 with AVX2 and SLEEF)");
}
}  // namespace
std::array<Step<double>, kLanes> closed_loop_step_lanes(const LaneTable&, const Walker&,
                                                       const std::array<double, kLanes>&,
                                                       const std::array<DisturbanceSample<double>, kLanes>&) {
  no_vector_path();
}
void run_lanes(const LaneTable&, const Walker&, const Disturbance&, int, const LaneRun*, std::size_t, LaneOutcome*) {
  no_vector_path();
}
#endif

}  // namespace detail

nlohmann::json to_json(const SimulationReport& s) {
  nlohmann::json by_mode;
  for (FailureMode m : kFailureModes) by_mode[std::string(to_string(m))] = s.falls_by_mode[static_cast<std::size_t>(m)];
  nlohmann::json j = {{"runs", s.runs},
                      {"steps", s.steps},
                      {"falls", s.falls},
                      {"falls_by_mode", by_mode},
                      {"final_speed", s.final_speed ? nlohmann::json(*s.final_speed) : nlohmann::json()},
                      {"seconds", s.seconds},
                      {"steps_per_second", s.steps_per_second}};
  if (s.timed_out) j["timed_out"] = true;
  return j;
}

}  // namespace ipwalk
