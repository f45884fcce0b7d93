#include "ipwalk/verify.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/detail/search.hpp"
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

using R = OutwardRounding;

/// Measured-speed pieces of [lo, hi]: split at every table node inside, then
/// each segment into pieces no wider than `width` and narrow enough that the
/// controls change by at most a quarter of the actuation errors across a
/// piece (the hull of a piece is a box, and a box is loose where push-off and
/// step angle change together). At most `max_pieces` per segment.
std::vector<std::array<double, 2>> measured_pieces(const ControllerTable& table, const Disturbance& d, double lo,
                                                   double hi, double width, int max_pieces) {
  std::vector<double> cuts = {lo};
  for (double node : table.speeds())
    if (node > lo && node < hi) cuts.push_back(node);
  cuts.push_back(hi);
  std::vector<std::array<double, 2>> pieces;
  for (std::size_t s = 0; s + 1 < cuts.size(); ++s) {
    const double a = cuts[s], b = cuts[s + 1];
    const ControlHull h = table.hull(a, b);
    double n_real = (b - a) / width;
    if (d.push_off > 0.0) n_real = std::max(n_real, boost::numeric::width(h.push_off) / (0.25 * d.push_off));
    if (d.step_angle > 0.0) n_real = std::max(n_real, boost::numeric::width(h.step_angle) / (0.25 * d.step_angle));
    const int n = std::clamp(static_cast<int>(std::ceil(n_real)), 1, max_pieces);
    for (int k = 0; k < n; ++k) {
      pieces.push_back({k == 0 ? a : a + (b - a) * k / n, k == n - 1 ? b : a + (b - a) * (k + 1) / n});
    }
  }
  return pieces;
}

/// A measured-speed piece with its controls prepared for enclosures.
struct MeasuredPiece {
  double lo, hi;
  PreparedControls controls;
};

/// The measured-speed pieces covering [lo, hi], each with the hull of the
/// interpolated controls plus the actuation box, and the leg-length box.
std::vector<MeasuredPiece> prepare_measured(const Config& config, const ControllerTable& table, double lo, double hi,
                                            const VerifyOptions& options) {
  const Disturbance& d = config.disturbance;
  const double width = options.measured_piece > 0.0 ? options.measured_piece
                       : d.speed > 0.0              ? d.speed / 4.0
                                                    : std::numeric_limits<double>::infinity();
  const Interval leg = Interval(config.walker.leg_length) + Interval(-d.leg_length, d.leg_length);
  std::vector<MeasuredPiece> out;
  for (const auto& [y0, y1] : measured_pieces(table, d, lo, hi, width, options.max_pieces)) {
    const ControlHull u = table.hull(y0, y1);
    out.push_back({y0, y1,
                   prepare_controls(u.push_off + Interval(-d.push_off, d.push_off),
                                    u.step_angle + Interval(-d.step_angle, d.step_angle), leg, config.walker,
                                    options.enclosure)});
  }
  return out;
}

/// One true-speed cell [lo, hi] from pieces that cover its measured window.
/// Pieces inside the window are used as prepared; the (at most two) that
/// stick out of it are clipped to it, so no control is considered that a
/// measurement of this cell cannot produce.
CellEnclosure enclose_cell_once(const Config& config, const ControllerTable& table,
                                const std::vector<MeasuredPiece>& pieces, double lo, double hi,
                                const VerifyOptions& options) {
  const double dw = config.disturbance.speed;
  const double window_lo = R::down(lo - dw), window_hi = R::up(hi + dw);
  // The first piece that reaches into the window.
  auto it = std::lower_bound(pieces.begin(), pieces.end(), window_lo,
                             [](const MeasuredPiece& p, double y) { return p.hi < y; });
  StepEnclosure all;
  for (; it != pieces.end() && it->lo <= window_hi; ++it) {
    const double y0 = std::max(it->lo, window_lo), y1 = std::min(it->hi, window_hi);
    // True speeds consistent with a measurement in [y0, y1] and the cell.
    const double w0 = std::max({lo, 0.0, R::down(y0 - dw)});
    const double w1 = std::min(hi, R::up(y1 + dw));
    if (w0 > w1) continue;
    if (y0 == it->lo && y1 == it->hi) {
      all.merge(enclose_step(Interval(w0, w1), it->controls, config.walker, options.enclosure));
    } else {
      for (const MeasuredPiece& clipped : prepare_measured(config, table, y0, y1, options))
        all.merge(enclose_step(Interval(w0, w1), clipped.controls, config.walker, options.enclosure));
    }
  }
  return {all.fall_free(), all.falls(), all.next_lo, all.next_hi};
}

CellEnclosure enclose_cell_bisecting(const Config& config, const ControllerTable& table,
                                     const std::vector<MeasuredPiece>& pieces, double lo, double hi,
                                     const VerifyOptions& options, int depth_left) {
  const CellEnclosure e = enclose_cell_once(config, table, pieces, lo, hi, options);
  if (e.fall_free || e.falls_somewhere || depth_left <= 0) return e;
  const double mid = 0.5 * (lo + hi);
  const CellEnclosure a = enclose_cell_bisecting(config, table, pieces, lo, mid, options, depth_left - 1);
  const CellEnclosure b = enclose_cell_bisecting(config, table, pieces, mid, hi, options, depth_left - 1);
  return {a.fall_free && b.fall_free, a.falls_somewhere || b.falls_somewhere, std::min(a.next_lo, b.next_lo),
          std::max(a.next_hi, b.next_hi)};
}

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
  const double dw = config.disturbance.speed;
  const auto pieces = prepare_measured(config, table, R::down(lo - dw), R::up(hi + dw), options);
  return enclose_cell_bisecting(config, table, pieces, lo, hi, options, options.cell_bisections);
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

VerifyReport verify(const Config& config, const ControllerTable& table, double target, const VerifyOptions& options) {
  if (options.cells < 1) throw InputError("verify: --cells must be at least 1");
  if (!(target >= 0.0 && target <= config.limits.speed_max)) {
    throw InputError("verify: --target " + std::to_string(target) + " is outside [0, speed_max = " +
                     std::to_string(config.limits.speed_max) + "]");
  }
  const auto start = std::chrono::steady_clock::now();
  const CellGrid grid = CellGrid::uniform(0.0, config.limits.speed_max, options.cells);
  const auto n = static_cast<std::size_t>(grid.size());
  VerifyReport report;
  report.target = target;
  report.disturbance = config.disturbance;
  report.cells.resize(n);
  std::vector<std::optional<Counterexample>> counterexamples(n);
  TransitionTable loop(grid, 1);
  // One partition of the measured speeds for all cells: every cell's window
  // [lo - dw, hi + dw] is covered by the pieces that reach into it, and each
  // piece's controls are prepared once.
  const double dw = config.disturbance.speed;
  const auto pieces = prepare_measured(config, table, R::down(-dw), R::up(config.limits.speed_max + dw), options);
  detail::parallel_for(n, options.threads, [&](std::size_t i) {
    const int c = static_cast<int>(i);
    CellResult& cell = report.cells[i];
    cell.lo = grid.lo(c);
    cell.hi = grid.hi(c);
    const CellEnclosure e = enclose_cell_bisecting(config, table, pieces, cell.lo, cell.hi, options, options.cell_bisections);
    cell.next_lo = e.next_lo;
    cell.next_hi = e.next_hi;
    if (e.fall_free) {
      cell.status = CellStatus::safe;
    } else {
      if (options.search) {
        counterexamples[i] =
            find_counterexample(config, table, cell.lo, cell.hi, detail::stream_seed(options.seed, i), options.samples);
      }
      cell.status = counterexamples[i] ? CellStatus::fails : CellStatus::unknown;
    }
    loop.set(c, 0, CellTransition{e.fall_free, e.next_lo, e.next_hi});
    // Eq. 17, proved: every reachable |w_next - w*| below every |w - w*| of the cell.
    const double nearest = (target >= cell.lo && target <= cell.hi) ? 0.0
                                                                      : std::min(std::abs(cell.lo - target), std::abs(cell.hi - target));
    const double farthest_next = std::max(std::abs(e.next_lo - target), std::abs(e.next_hi - target));
    cell.lyapunov_decrease = e.fall_free && farthest_next < nearest;
  });

  // Set iteration on the single-control closed loop (the engine's own code).
  const std::vector<bool> viable = viable_cells(loop);
  report.viable_set = runs_of(grid, viable);
  report.goal_set.reset();
  std::vector<bool> goal(n, false);
  if (const auto span = smallest_invariant_span(loop, target)) {
    report.goal_set = Range{grid.lo(span->first), grid.hi(span->second)};
    for (int c = span->first; c <= span->second; ++c) goal[static_cast<std::size_t>(c)] = true;
  }
  const std::vector<int> steps = min_step_value(loop, goal);
  bool all_reach = report.goal_set.has_value();
  int max_steps = 0;
  std::size_t safe = 0, fails = 0;
  std::vector<bool> unproved(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    CellResult& cell = report.cells[i];
    cell.viable = viable[i];
    if (steps[i] >= 0) cell.steps_to_goal = steps[i];
    all_reach = all_reach && steps[i] >= 0;
    max_steps = std::max(max_steps, steps[i]);
    safe += cell.status == CellStatus::safe;
    fails += cell.status == CellStatus::fails;
    unproved[i] = !cell.lyapunov_decrease;
    if (counterexamples[i]) report.counterexamples.push_back(*counterexamples[i]);
  }
  if (all_reach) report.max_steps_to_goal = max_steps;
  const auto lyap = runs_of(grid, unproved);
  if (!lyap.empty()) report.lyapunov_goal_set = Range{lyap.front()[0], lyap.back()[1]};
  report.safe_fraction = static_cast<double>(safe) / static_cast<double>(n);
  report.fails_fraction = static_cast<double>(fails) / static_cast<double>(n);
  report.unknown_fraction = 1.0 - report.safe_fraction - report.fails_fraction;
  report.certified = safe == n && std::all_of(viable.begin(), viable.end(), [](bool v) { return v; });
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

nlohmann::json to_json(const VerifyReport& r) {
  nlohmann::json cells = nlohmann::json::array();
  for (const CellResult& c : r.cells) {
    nlohmann::json next = c.next_lo <= c.next_hi ? nlohmann::json::array({c.next_lo, c.next_hi}) : nlohmann::json();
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
          {"seconds", r.seconds}};
}

}  // namespace ipwalk
