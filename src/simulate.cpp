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

/// InputError unless the runs and steps lie within their bounds.
void require_sizes(const SimulateOptions& options) {
  if (options.runs < 0 || options.runs > SimulateOptions::kMaxRuns) {
    throw InputError("simulate: --runs " + std::to_string(options.runs) + " must lie in [0, " +
                     std::to_string(SimulateOptions::kMaxRuns) + "]");
  }
  if (options.steps < 0 || options.steps > SimulateOptions::kMaxSteps) {
    throw InputError("simulate: --steps " + std::to_string(options.steps) + " must lie in [0, " +
                     std::to_string(SimulateOptions::kMaxSteps) + "]");
  }
}

}  // namespace

SimulationReport simulate(const Config& config, const ControllerTable& table, const SimulateOptions& options) {
  require_sizes(options);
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
  // The steady state on the scalar path, a second pass: its time is in
  // `seconds` but not in `steps_per_second`.
  if (options.steady_from && *options.steady_from < options.steps && !report.timed_out) {
    report.steady = steady_speed(config, table, options, *options.steady_from);
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return report;
}

SteadySpeed steady_speed(const Config& config, const ControllerTable& table, const SimulateOptions& options,
                         int from_step) {
  if (!(from_step >= 0 && from_step < options.steps)) {
    throw InputError("simulate: the steady state's first step " + std::to_string(from_step) + " must lie in [0, " +
                     std::to_string(options.steps) + ")");
  }
  require_sizes(options);
  // Per run: its sum and a histogram of speeds, joined in run order, so the
  // answer does not depend on the thread count.
  constexpr int kBins = 4096;
  const double smax = config.limits.speed_max;
  struct Tally {
    double sum = 0.0;
    long long samples = 0;
    bool fell = false;
    std::vector<std::pair<int, int>> bins;  // (bin, count), sparse
  };
  std::vector<Tally> tallies(static_cast<std::size_t>(options.runs));
  detail::parallel_for(tallies.size(), options.threads, [&](std::size_t r) {
    RunStream stream(config, options.seed, r);
    double speed = stream.start_speed();
    Tally& t = tallies[r];
    std::vector<int> counts(kBins, 0);
    for (int k = 0; k < options.steps; ++k) {
      const Step<double> s = closed_loop_step(table, config.walker, speed, stream.at_step(k));
      if (first_failure(s)) {
        t.fell = true;
        break;
      }
      speed = s.speed_next;
      if (k + 1 < from_step) continue;
      t.sum += speed;
      ++t.samples;
      ++counts[static_cast<std::size_t>(std::clamp(static_cast<int>(speed / smax * kBins), 0, kBins - 1))];
    }
    for (int b = 0; b < kBins; ++b) {
      if (counts[static_cast<std::size_t>(b)] > 0) t.bins.emplace_back(b, counts[static_cast<std::size_t>(b)]);
    }
  });
  SteadySpeed out;
  out.runs = options.runs;
  out.steps = options.steps;
  out.from_step = from_step;
  std::vector<long long> counts(kBins, 0);
  double sum = 0.0;
  for (const Tally& t : tallies) {
    sum += t.sum;
    out.samples += t.samples;
    out.falls += t.fell ? 1 : 0;
    for (const auto& [b, n] : t.bins) counts[static_cast<std::size_t>(b)] += n;
  }
  if (out.samples == 0) return out;
  out.mean = sum / static_cast<double>(out.samples);
  // A quantile q: the middle of the first bin where the count reaches q.
  const auto quantile = [&](double q) {
    long long seen = 0;
    for (int b = 0; b < kBins; ++b) {
      seen += counts[static_cast<std::size_t>(b)];
      if (static_cast<double>(seen) >= q * static_cast<double>(out.samples)) return (b + 0.5) * smax / kBins;
    }
    return smax;
  };
  out.p05 = quantile(0.05);
  out.p95 = quantile(0.95);
  return out;
}

nlohmann::json to_json(const SteadySpeed& s) {
  return {{"method", "Monte Carlo (the paper's protocol: dl once per run, the other errors every step)"},
          {"runs", s.runs},
          {"steps", s.steps},
          {"from_step", s.from_step},
          {"samples", s.samples},
          {"mean", s.samples ? nlohmann::json(s.mean) : nlohmann::json()},
          {"p05", s.samples ? nlohmann::json(s.p05) : nlohmann::json()},
          {"p95", s.samples ? nlohmann::json(s.p95) : nlohmann::json()},
          {"falls", s.falls}};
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
  if (s.steady) j["steady_speed"] = to_json(*s.steady);
  return j;
}

}  // namespace ipwalk
