#include "ipwalk/verify.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/detail/search.hpp"
#include "ipwalk/closed_loop.hpp"
#include "ipwalk/engine.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {

std::string_view to_string(CellStatus status) {
  switch (status) {
    case CellStatus::safe: return "safe";
    case CellStatus::fails: return "fails";
    case CellStatus::unknown: return "unknown";
  }
  return "unknown";
}

namespace {

// ------------------------------------------------ counterexample search

using detail::SearchBox;

template <typename T>
Step<T> search_step(const ControllerTable& table, const Walker& walker, const std::array<T, 5>& x) {
  return closed_loop_step(table, walker, x[0], DisturbanceSample<T>{x[1], x[2], x[3], x[4]});
}

/// One failure margin of the closed-loop step at a search point.
struct Margin {
  const ControllerTable* table;
  const Walker* walker;
  std::size_t mode;
  template <typename T>
  T operator()(const std::array<T, 5>& x) const {
    return search_step(*table, *walker, x).margins[mode];
  }
};

Counterexample make_counterexample(const ControllerTable& table, const Walker& walker, const std::array<double, 5>& x,
                                   FailureMode mode, double margin) {
  const AppliedStep<double> a = applied_inputs(table, walker, x[0], DisturbanceSample<double>{x[1], x[2], x[3], x[4]});
  return {x[0], a.speed_measured, a.push_off, a.step_angle, a.leg_length, mode, margin};
}

}  // namespace

CellEnclosure enclose_cell(const Config& config, const ControllerTable& table, double lo, double hi,
                           const VerifyOptions& options) {
  return ClosedLoop(config, table, options.closed_loop).enclose(lo, hi);
}

std::optional<Counterexample> find_counterexample(const Config& config, const ControllerTable& table, double lo,
                                                  double hi, std::uint64_t seed, int samples) {
  const Disturbance& d = config.disturbance;
  const SearchBox box{{0.5 * (lo + hi), 0.0, 0.0, 0.0, 0.0},
                      {0.5 * (hi - lo), d.leg_length, d.push_off, d.step_angle, d.speed}};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(-M_PI / 2, M_PI / 2);

  // Best (lowest-margin) start per mode: corners of D at both cell ends and
  // the middle, then random points.
  std::array<std::array<double, 5>, kFailureModeCount> best_z{};
  std::array<double, kFailureModeCount> best_margin;
  best_margin.fill(std::numeric_limits<double>::infinity());
  std::optional<Counterexample> found;
  const auto consider = [&](const std::array<double, 5>& z) {
    const std::array<double, 5> x = box.point(z.data());
    const Step<double> s = search_step(table, config.walker, x);
    for (std::size_t m = 0; m < kFailureModeCount; ++m) {
      const double margin = s.margins[m];
      if (!(margin > 0.0) && (!found || margin < found->margin)) {
        found = make_counterexample(table, config.walker, x, kFailureModes[m], margin);
      }
      if (margin < best_margin[m]) {
        best_margin[m] = margin;
        best_z[m] = z;
      }
    }
  };
  for (double zs : {-M_PI / 2, 0.0, M_PI / 2}) {
    for (int corner = 0; corner < 16; ++corner) {
      std::array<double, 5> z{zs};
      for (int b = 0; b < 4; ++b) z[static_cast<std::size_t>(b) + 1] = (corner >> b & 1) ? M_PI / 2 : -M_PI / 2;
      consider(z);
    }
  }
  for (int s = 0; s < samples; ++s) {
    std::array<double, 5> z;
    for (double& zi : z) zi = angle(rng);
    consider(z);
  }
  if (found && replay_fails(config, table, *found)) return found;

  // Local minimisation of each margin from its best start.
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    std::array<double, 5> z = best_z[m];
    detail::minimise_in_box(box, Margin{&table, &config.walker, m}, z);
    const std::array<double, 5> x = box.point(z.data());
    const Step<double> s = search_step(table, config.walker, x);
    if (!(s.margins[m] > 0.0)) {
      Counterexample c = make_counterexample(table, config.walker, x, kFailureModes[m], s.margins[m]);
      if (replay_fails(config, table, c)) return c;
    }
  }
  return std::nullopt;
}

bool replay_fails(const Config& config, const ControllerTable& table, const Counterexample& c) {
  const Disturbance& d = config.disturbance;
  const Control<double> u = table.at(c.speed_measured);
  // Tolerance only for the subtraction that recovers an error from the
  // reported values; the failure itself is checked exactly.
  const auto within = [](double error, double half_width) { return std::abs(error) <= half_width * (1 + 1e-12) + 1e-15; };
  const bool inside = c.speed >= 0.0 && within(c.speed_measured - c.speed, d.speed) &&
                      within(c.push_off - u.push_off, d.push_off) && within(c.step_angle - u.step_angle, d.step_angle) &&
                      within(c.leg_length - config.walker.leg_length, d.leg_length);
  const Step<double> s = step(c.speed, c.push_off, c.step_angle, c.leg_length, config.walker);
  return inside && !(s.margins[static_cast<std::size_t>(c.mode)] > 0.0);
}

namespace {

/// The cells of the verifier: a grid of true speeds with each cell's enclosure.
struct Cells {
  std::vector<double> bounds;
  std::vector<CellEnclosure> enclosures;

  TransitionTable loop() const {
    TransitionTable t(CellGrid(bounds), 1);
    for (std::size_t i = 0; i < enclosures.size(); ++i) {
      const CellEnclosure& e = enclosures[i];
      t.set(static_cast<int>(i), 0, CellTransition{e.fall_free, e.next_lo, e.next_hi});
    }
    return t;
  }
};

using Instant = std::chrono::steady_clock::time_point;

/// The time limit has passed: what is left undone is unknown.
bool past(Instant deadline) { return std::chrono::steady_clock::now() > deadline; }

/// Splits into `parts` cells every cell at either edge of the goal span and
/// every cell of the span whose next speeds reach within `reach` of its
/// edges, and encloses the new ones: the goal set's edges, which cell
/// boundaries quantise and each cell's width blurs, come out finer.
Cells refine_edges(const Cells& cells, CellSpan span, double reach, int parts, const ClosedLoop& loop, int threads,
                   std::chrono::steady_clock::time_point deadline) {
  Cells out;
  std::vector<std::size_t> fresh;
  const int n = static_cast<int>(cells.enclosures.size());
  const double bottom = cells.bounds[static_cast<std::size_t>(span.first)];
  const double top = cells.bounds[static_cast<std::size_t>(span.second) + 1];
  out.bounds.push_back(cells.bounds.front());
  for (int c = 0; c < n; ++c) {
    const CellEnclosure& e = cells.enclosures[static_cast<std::size_t>(c)];
    const bool edge = std::abs(c - span.first) <= 1 || std::abs(c - span.second) <= 1;
    const bool defines = c >= span.first && c <= span.second && (e.next_lo < bottom + reach || e.next_hi > top - reach);
    const double lo = cells.bounds[static_cast<std::size_t>(c)], hi = cells.bounds[static_cast<std::size_t>(c) + 1];
    const int k = edge || defines ? parts : 1;
    for (int q = 0; q < k; ++q) {
      out.bounds.push_back(q + 1 == k ? hi : lo + (hi - lo) * (q + 1) / k);
      out.enclosures.push_back(e);
      if (k > 1) fresh.push_back(out.enclosures.size() - 1);
    }
  }
  detail::parallel_for(fresh.size(), threads, [&](std::size_t i) {
    const std::size_t c = fresh[i];
    // Past the deadline a part keeps its whole cell's enclosure (sound, coarser).
    if (!past(deadline)) out.enclosures[c] = loop.enclose(out.bounds[c], out.bounds[c + 1]);
  });
  return out;
}

/// Every cell of the uniform grid enclosed (one lane of the speed range per
/// thread), then the goal set's edges refined to a finer resolution. Cells
/// left past the deadline are unknown.
Cells enclose_cells(const Config& config, const ClosedLoop& closed_loop, double target, const VerifyOptions& options,
                    Instant deadline) {
  Cells cells;
  cells.bounds = CellGrid::uniform(0.0, config.limits.speed_max, options.cells).bounds();
  cells.enclosures.resize(static_cast<std::size_t>(options.cells));
  StageProgress enclosing(options.progress, "verify: enclosing cells", cells.enclosures.size());
  // Threads take cells far apart (one lane of the speed range each, in step),
  // not neighbours that need the same table pieces prepared at once.
  const std::size_t lanes = static_cast<std::size_t>(detail::resolve_threads(options.threads));
  const std::size_t lane_cells = (cells.enclosures.size() + lanes - 1) / lanes;
  detail::parallel_for(lanes * lane_cells, options.threads, [&](std::size_t item) {
    const std::size_t i = (item % lanes) * lane_cells + item / lanes;
    if (i >= cells.enclosures.size()) return;
    if (!past(deadline)) cells.enclosures[i] = closed_loop.enclose(cells.bounds[i], cells.bounds[i + 1]);  // else unknown
    enclosing.done();
  });
  for (int round = 0; round < options.edge_rounds && options.edge_parts > 1; ++round) {
    const auto span = smallest_invariant_span(cells.loop(), target);
    if (!span) break;
    // Cells whose images come within a cell of an edge may define it (half
    // a cell in later rounds).
    const double cell = config.limits.speed_max / options.cells;
    cells = refine_edges(cells, *span, cell / (round + 1), options.edge_parts, closed_loop, options.threads, deadline);
  }
  return cells;
}

/// Each cell's result from its enclosure: safe, or (after a counterexample
/// search, if asked and in time) fails or unknown; and eq. 17 proved or not.
std::vector<CellResult> classify_cells(const Config& config, const ControllerTable& table, double target,
                                       const Cells& cells, const VerifyOptions& options, Instant deadline,
                                       std::vector<std::optional<Counterexample>>& counterexamples) {
  const std::size_t n = cells.enclosures.size();
  std::vector<CellResult> results(n);
  counterexamples.assign(n, std::nullopt);
  StageProgress searching(options.progress, "verify: searching unproved cells", n);
  detail::parallel_for(n, options.threads, [&](std::size_t i) {
    const CellEnclosure& e = cells.enclosures[i];
    CellResult& cell = results[i];
    cell.lo = cells.bounds[i];
    cell.hi = cells.bounds[i + 1];
    cell.next_lo = e.next_lo;
    cell.next_hi = e.next_hi;
    if (e.fall_free) {
      cell.status = CellStatus::safe;
    } else {
      if (options.search && !past(deadline)) {
        counterexamples[i] =
            find_counterexample(config, table, cell.lo, cell.hi, detail::stream_seed(options.seed, i), options.samples);
      }
      cell.status = counterexamples[i] ? CellStatus::fails : CellStatus::unknown;
    }
    // Eq. 17, proved: every reachable |w_next - w*| below every |w - w*| of the cell.
    const double nearest = (target >= cell.lo && target <= cell.hi) ? 0.0
                                                                      : std::min(std::abs(cell.lo - target), std::abs(cell.hi - target));
    const double farthest_next = std::max(std::abs(e.next_lo - target), std::abs(e.next_hi - target));
    const bool next_known = !std::isnan(e.next_lo) && !std::isnan(e.next_hi);  // std::max drops a NaN
    cell.lyapunov_decrease = e.fall_free && next_known && farthest_next < nearest;
    searching.done();
  });
  return results;
}

/// The report's sets and figures from its classified cells: set iteration on
/// the single-control closed loop (the engine's own code) for the viable set,
/// the goal set and the steps to it; the shares of the speed range; eq. 17's
/// goal set; and the verdict.
void summarise(const Config& config, const TransitionTable& loop, VerifyReport& report) {
  const CellGrid& grid = loop.grid();
  const std::size_t n = report.cells.size();
  const std::vector<bool> viable = viable_cells(loop);
  report.viable_set = runs_of(grid, viable);
  std::vector<bool> goal(n, false);
  if (const auto span = smallest_invariant_span(loop, report.target)) {
    report.goal_set = Range{grid.lo(span->first), grid.hi(span->second)};
    for (int c = span->first; c <= span->second; ++c) goal[static_cast<std::size_t>(c)] = true;
  }
  const std::vector<int> steps = min_step_value(loop, goal);
  bool all_reach = report.goal_set.has_value();
  int max_steps = 0;
  double safe = 0.0, fails = 0.0;
  std::vector<bool> unproved(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    CellResult& cell = report.cells[i];
    cell.viable = viable[i];
    if (steps[i] >= 0) cell.steps_to_goal = steps[i];
    all_reach = all_reach && steps[i] >= 0;
    max_steps = std::max(max_steps, steps[i]);
    const double share = (cell.hi - cell.lo) / config.limits.speed_max;
    safe += cell.status == CellStatus::safe ? share : 0.0;
    fails += cell.status == CellStatus::fails ? share : 0.0;
    unproved[i] = !cell.lyapunov_decrease;
  }
  if (all_reach) report.max_steps_to_goal = max_steps;
  const auto lyap = runs_of(grid, unproved);
  if (!lyap.empty()) report.lyapunov_goal_set = Range{lyap.front()[0], lyap.back()[1]};
  const bool all_safe = std::all_of(report.cells.begin(), report.cells.end(),
                                    [](const CellResult& c) { return c.status == CellStatus::safe; });
  report.safe_fraction = all_safe ? 1.0 : std::min(safe, 1.0);
  report.fails_fraction = std::min(fails, 1.0 - report.safe_fraction);
  report.unknown_fraction = std::max(0.0, 1.0 - report.safe_fraction - report.fails_fraction);
  report.certified = all_safe && std::all_of(viable.begin(), viable.end(), [](bool v) { return v; });
}

}  // namespace

namespace {

/// InputError unless the verifier's cell count lies in [1, kMaxCells].
void require_cells(int cells) {
  if (cells < 1 || cells > kMaxCells) {
    throw InputError("verify: --cells " + std::to_string(cells) + " must lie in [1, " + std::to_string(kMaxCells) + "]");
  }
}

}  // namespace

Config with_input_rounding(const Config& config, const ControllerTable& table) {
  if (table.arithmetic() == Arithmetic::binary64) return config;
  // |float(y) - y| <= 2^-24 |y| (+ the float underflow) for |y| <= speed_max + dw.
  Config c = config;
  const double dw = config.disturbance.speed, largest = OutwardRounding::up(config.limits.speed_max + dw);
  const double rounding = OutwardRounding::up(0x1p-24 * largest) + static_cast<double>(std::numeric_limits<float>::denorm_min());
  c.disturbance.speed = OutwardRounding::up(dw + rounding);
  return c;
}

VerifyReport verify(const Config& config, const ControllerTable& table, double target, const VerifyOptions& options) {
  require_subnormals();
  require_cells(options.cells);
  if (!(target >= 0.0 && target <= config.limits.speed_max)) {
    throw InputError("verify: --target " + std::to_string(target) + " is outside [0, speed_max = " +
                     std::to_string(config.limits.speed_max) + "]");
  }
  const auto start = std::chrono::steady_clock::now();
  const Deadline limit(options.time_limit, "verify");
  const auto deadline = std::min(limit.when(), options.deadline);
  ClosedLoopOptions loop_options = options.closed_loop;
  loop_options.threads = options.threads;
  loop_options.deadline = deadline;
  const Config checked = with_input_rounding(config, table);
  const ClosedLoop closed_loop(checked, table, loop_options);
  const Cells cells = enclose_cells(checked, closed_loop, target, options, deadline);
  VerifyReport report;
  report.target = target;
  report.disturbance = checked.disturbance;
  report.arithmetic = table.arithmetic();
  std::vector<std::optional<Counterexample>> counterexamples;
  report.cells = classify_cells(checked, table, target, cells, options, deadline, counterexamples);
  for (std::optional<Counterexample>& c : counterexamples) {
    if (c) report.counterexamples.push_back(std::move(*c));
  }
  summarise(checked, cells.loop(), report);
  report.timed_out = past(deadline) && !report.certified;  // a certificate left nothing unknown
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

bool proved_fall_free(const Config& config, const ControllerTable& table, const VerifyOptions& options) {
  require_subnormals();
  const int n = options.cells > 0 ? options.cells : config.verify_cells;
  require_cells(n);
  const Config checked = with_input_rounding(config, table);
  ClosedLoopOptions loop_options = options.closed_loop;
  loop_options.threads = 1;
  loop_options.deadline = options.deadline;
  const ClosedLoop closed_loop(checked, table, loop_options);
  const std::vector<double> bounds = CellGrid::uniform(0.0, config.limits.speed_max, n).bounds();
  // From both ends in: at a scale too large, the speeds near 0 and near
  // speed_max fail first, and the first failure decides.
  for (int k = 0; k < n; ++k) {
    const std::size_t i = static_cast<std::size_t>(k % 2 == 0 ? k / 2 : n - 1 - k / 2);
    const CellEnclosure e = closed_loop.enclose(bounds[i], bounds[i + 1]);
    if (!e.fall_free || !(e.next_lo >= 0.0 && e.next_hi <= config.limits.speed_max)) return false;
  }
  return true;
}

double fall_free_scale(const Config& config, const ControllerTable& table, const VerifyOptions& options,
                       double scale_max, int halvings, double first) {
  const auto holds = [&](double s) { return proved_fall_free(scaled(config, s), table, options); };
  first = std::clamp(first, 1.0, scale_max);
  double proved = 1.0, open = scale_max;
  if (holds(first)) {
    proved = first;
    if (proved == scale_max || holds(scale_max)) return scale_max;
  } else {
    if (first == 1.0 || !holds(1.0)) return 0.0;
    open = first;
  }
  for (int i = 0; i < halvings; ++i) {
    const double mid = 0.5 * (proved + open);
    (holds(mid) ? proved : open) = mid;
  }
  return proved;
}

nlohmann::json to_json(const VerifyReport& r) {
  nlohmann::json cells = nlohmann::json::array();
  for (const CellResult& c : r.cells) {
    // null: no fall-free step, or none bounded (an undecided cell)
    const bool bounded = c.next_lo <= c.next_hi && std::isfinite(c.next_lo) && std::isfinite(c.next_hi);
    nlohmann::json next = bounded ? nlohmann::json::array({c.next_lo, c.next_hi}) : nlohmann::json();
    cells.push_back({{"lo", c.lo},
                     {"hi", c.hi},
                     {"status", to_string(c.status)},
                     {"next", next},
                     {"viable", c.viable},
                     {"lyapunov_decrease", c.lyapunov_decrease},
                     {"steps_to_goal", c.steps_to_goal ? nlohmann::json(*c.steps_to_goal) : nlohmann::json()}});
  }
  nlohmann::json counterexamples = nlohmann::json::array();
  for (const Counterexample& c : r.counterexamples) {
    counterexamples.push_back({{"omega", c.speed},
                               {"omega_measured", c.speed_measured},
                               {"p", c.push_off},
                               {"phi", c.step_angle},
                               {"l", c.leg_length},
                               {"mode", to_string(c.mode)},
                               {"margin", c.margin}});
  }
  const auto range = [](const std::optional<Range>& x) { return x ? nlohmann::json(*x) : nlohmann::json(); };
  return {{"certified", r.certified},
          {"target", r.target},
          {"disturbance", to_json(r.disturbance)},
          {"arithmetic", to_string(r.arithmetic)},
          {"safe_fraction", r.safe_fraction},
          {"fails_fraction", r.fails_fraction},
          {"unknown_fraction", r.unknown_fraction},
          {"viable_set", r.viable_set},
          {"goal_set", range(r.goal_set)},
          {"max_steps_to_goal", r.max_steps_to_goal ? nlohmann::json(*r.max_steps_to_goal) : nlohmann::json()},
          {"paper_check", {{"description", "eq. 17: (w_next - w*)^2 < (w - w*)^2 proved outside this hull of cells"},
                           {"lyapunov_goal_set", range(r.lyapunov_goal_set)}}},
          {"counterexamples", counterexamples},
          {"cells", cells},
          {"timed_out", r.timed_out},
          {"seconds", r.seconds}};
}

}  // namespace ipwalk
