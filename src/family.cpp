#include "ipwalk/family.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <set>

#include "ipwalk/io.hpp"

namespace ipwalk {
namespace {

using Clock = std::chrono::steady_clock;

/// The union of every member's nodes, sorted and distinct.
std::vector<double> common_grid(const std::vector<DesignedController>& controllers) {
  std::set<double> nodes;
  for (const DesignedController& c : controllers) {
    if (c.table) nodes.insert(c.table->speeds().begin(), c.table->speeds().end());
  }
  return {nodes.begin(), nodes.end()};
}

}  // namespace

double sampling_error(const ControllerTable& table, double speed, const Control<double>& value) {
  const Control<Interval> exact = table.at(Interval(speed));
  return std::max({std::abs(value.push_off - exact.push_off.lower()), std::abs(value.push_off - exact.push_off.upper()),
                   std::abs(value.step_angle - exact.step_angle.lower()),
                   std::abs(value.step_angle - exact.step_angle.upper())});
}

std::pair<ControllerTable, double> resample(const ControllerTable& table, const std::vector<double>& grid,
                                            const std::string& source) {
  std::vector<double> p(grid.size()), phi(grid.size());
  double error = 0.0;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const Control<double> u = table.at(grid[i]);
    p[i] = u.push_off;
    phi[i] = u.step_angle;
    error = std::max(error, sampling_error(table, grid[i], u));
  }
  return {ControllerTable(grid, std::move(p), std::move(phi), source), error};
}

bool holds_nodes(const std::vector<double>& grid, const ControllerTable& table) {
  return std::all_of(table.speeds().begin(), table.speeds().end(),
                     [&](double s) { return std::binary_search(grid.begin(), grid.end(), s); });
}

std::vector<double> parse_target_range(const std::string& text, const Config& config) {
  const std::optional<LinearRange> r = parse_linear_range(text);
  if (!r) {
    throw InputError("family: --targets '" + text + "' is not of the form LO:HI:N with finite numbers (e.g. 0.3:2.2:16)");
  }
  const double smax = config.limits.speed_max;
  if (!(r->count >= 2 && r->count <= 256 && r->count == std::floor(r->count))) {
    throw InputError("family: --targets '" + text + "': N must be a whole number from 2 to 256");
  }
  if (!(r->lo >= 0.0 && r->hi <= smax && r->lo < r->hi)) {
    throw InputError("family: --targets '" + text + "': need 0 <= LO < HI <= speed_max = " + std::to_string(smax));
  }
  return r->values();
}

std::optional<int> worst_steps_from(const Range& from, const std::vector<CellResult>& cells,
                                    const std::vector<std::optional<int>>& steps) {
  std::optional<int> worst;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const CellResult& c = cells[i];
    // Cells meeting `from` in more than a point (or holding it, if a point): together they cover it.
    const bool meets = (c.lo < from[1] && c.hi > from[0]) || (from[0] == from[1] && c.lo <= from[0] && c.hi >= from[0]);
    if (!meets) continue;
    if (!steps[i]) return std::nullopt;
    worst = std::max(worst.value_or(0), *steps[i]);
  }
  return worst;
}

std::optional<int> switching_steps(const Range& from, const VerifyReport& under) {
  if (!under.certified || !under.goal_set) return std::nullopt;
  std::vector<std::optional<int>> steps;
  for (const CellResult& c : under.cells) steps.push_back(c.steps_to_goal);
  return worst_steps_from(from, under.cells, steps);
}

SwitchingMatrix switching_matrix(const std::vector<VerifyReport>& certificates) {
  const std::size_t n = certificates.size();
  SwitchingMatrix m(n, std::vector<std::optional<int>>(n));
  for (std::size_t i = 0; i < n; ++i) {
    if (!certificates[i].goal_set) continue;
    for (std::size_t j = 0; j < n; ++j) m[i][j] = switching_steps(*certificates[i].goal_set, certificates[j]);
  }
  return m;
}

std::vector<SwitchPlan> switch_plans(const SwitchingMatrix& steps) {
  const std::size_t n = steps.size();
  constexpr long kNever = std::numeric_limits<int>::max();
  std::vector<std::vector<long>> d(n, std::vector<long>(n, kNever));
  std::vector<std::vector<int>> via(n, std::vector<int>(n, -1));  // the next member on the route
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      if (steps[i][j]) {
        d[i][j] = *steps[i][j];
        via[i][j] = static_cast<int>(j);
      }
    }
  }
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j)
        if (d[i][k] != kNever && d[k][j] != kNever && d[i][k] + d[k][j] < d[i][j]) {
          d[i][j] = d[i][k] + d[k][j];
          via[i][j] = via[i][k];
        }
  std::vector<SwitchPlan> plans;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j || d[i][j] == kNever || (steps[i][j] && *steps[i][j] <= d[i][j])) continue;
      SwitchPlan p{static_cast<int>(i), static_cast<int>(j), {static_cast<int>(i)}, static_cast<int>(d[i][j]), steps[i][j]};
      for (int at = static_cast<int>(i); at != static_cast<int>(j);) p.route.push_back(at = via[static_cast<std::size_t>(at)][j]);
      plans.push_back(std::move(p));
    }
  }
  return plans;
}

bool Family::complete() const {
  const bool members_ok = std::all_of(members.begin(), members.end(), [](const FamilyMember& m) { return m.design.certified(); });
  const bool matrix_ok = std::all_of(steps.begin(), steps.end(), [](const std::vector<std::optional<int>>& row) {
    return std::all_of(row.begin(), row.end(), [](const std::optional<int>& s) { return s.has_value(); });
  });
  return !members.empty() && members_ok && matrix_ok;
}

Family design_family(const Config& config, std::vector<double> targets, const FamilyOptions& options) {
  const auto start = Clock::now();
  targets = checked_targets(config, targets, "family");
  std::sort(targets.begin(), targets.end());
  targets.erase(std::unique(targets.begin(), targets.end()), targets.end());
  if (targets.size() < 2) throw InputError("family: needs at least 2 distinct targets");
  if (!(options.widening > 0.0 && options.widening < 1e-3)) {
    throw InputError("family: the widening must lie in (0, 1e-3), got " + std::to_string(options.widening));
  }
  Family f;
  f.config = config;
  Config widened = config;
  widened.disturbance.push_off += options.widening;
  widened.disturbance.step_angle += options.widening;
  f.designed_under = widened.disturbance;
  DesignReport report = design(widened, targets, options.design);
  f.speeds = common_grid(report.controllers);
  if (f.speeds.size() < 2) f.speeds = {0.0, config.limits.speed_max};  // no member has a table
  double largest = 0.0;
  for (const DesignedController& c : report.controllers) {
    if (!c.table) continue;
    for (double v : c.table->push_off()) largest = std::max(largest, std::abs(v));
    for (double v : c.table->step_angle()) largest = std::max(largest, std::abs(v));
  }
  const double rounding = interpolation_rounding(largest);
  VerifyOptions direct = options.design.verify;
  if (direct.cells <= 0) direct.cells = config.verify_cells;
  for (DesignedController& c : report.controllers) {
    if (!c.table) {  // no table at all: an empty column, never certified
      c.certificate = VerifyReport{};
      const std::vector<double> zeros(f.speeds.size(), 0.0);
      f.members.push_back({c, ControllerTable(f.speeds, zeros, zeros, "family " + c.name)});
      continue;
    }
    auto [sampled, error] = resample(*c.table, f.speeds, "family " + c.name);
    if (!holds_nodes(f.speeds, *c.table) || error + rounding > options.widening) {
      // The argument does not apply: the member becomes its sampled table, proved as it is.
      c.table = sampled;
      c.certificate = verify(widened, sampled, c.target, direct);
      // Its margin beyond D proved again, of the table it now is.
      if (c.fall_free_scale) {
        const double most = std::max(options.design.fall_free_scale_max, c.safe_scale);
        c.fall_free_scale = c.certificate.certified
                                ? std::optional<double>(fall_free_scale(config, sampled, direct, most, 5, c.safe_scale))
                                : std::nullopt;
      }
      // What was proved of the table it no longer is.
      c.float_table.reset();
      c.float_certificate.reset();
      c.float_fall_free_scale.reset();
      error = 0.0;
    }
    f.resampling_error = std::max(f.resampling_error, error + rounding);
    f.members.push_back({std::move(c), std::move(sampled)});
  }
  std::vector<VerifyReport> certificates;
  for (const FamilyMember& m : f.members) certificates.push_back(m.design.certificate);
  f.steps = switching_matrix(certificates);
  f.plans = switch_plans(f.steps);
  f.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return f;
}

}  // namespace ipwalk
