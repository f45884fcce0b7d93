#include "ipwalk/robustness.hpp"

#include <chrono>
#include <limits>
#include <cmath>

#include "ipwalk/design.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {

std::vector<double> parse_scales(const std::string& text) {
  const std::optional<LinearRange> r = parse_linear_range(text);
  if (!r || !(r->lo > 0.0) || !(r->hi >= r->lo) || !(r->count >= 1.0) || r->count != std::floor(r->count) ||
      r->count > 1000) {
    throw InputError("robustness: --scales must be LO:HI:N with 0 < LO <= HI and N >= 1, got '" + text + "'");
  }
  return r->values();
}

namespace {

std::optional<ControllerTable> certified_at(const Config& config, double target, double scale) {
  DesignOptions o;
  o.max_steps = std::nullopt;  // any finite number of worst-case steps
  o.bound = std::nullopt;
  const DesignReport r = design(scaled(config, scale), {target}, o);
  const DesignedController& d = r.controllers.front();
  return d.certified() ? d.table : std::nullopt;
}

}  // namespace

CertifiedScale largest_certified_scale(const Config& config, double target, double scale_max, int steps) {
  CertifiedScale best{target, 0.0, std::nullopt};
  double lo = 0.0, hi = scale_max;
  if (auto t = certified_at(config, target, hi)) return {target, hi, t};
  for (int k = 0; k < steps; ++k) {
    const double mid = 0.5 * (lo + hi);
    if (auto t = certified_at(config, target, mid)) {
      lo = mid;
      best = {target, mid, t};
    } else {
      hi = mid;
    }
  }
  return best;
}

RobustnessReport robustness(const Config& config, const std::vector<std::pair<std::string, ControllerTable>>& tables,
                            const RobustnessOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const Deadline limit(options.time_limit, "robustness");
  StageProgress progress(options.progress, "robustness: points and targets",
                         tables.size() * options.scales.size() + options.targets.size());
  RobustnessReport r;
  for (const auto& [name, table] : tables) {
    RobustnessCurve curve{name, {}};
    for (double s : options.scales) {
      MarkovOptions m = options.markov;
      m.scale = s;
      m.time_limit = limit.seconds_left();
      const MarkovReport x = markov(config, table, m);
      curve.points.push_back({s, x.mean_steps_to_fall, x.fall_within_horizon_mean, x.fall_per_step_steady});
      progress.done();
    }
    r.tables.push_back(std::move(curve));
  }
  for (double t : options.targets) {
    if (limit.passed()) {
      r.largest_certified_scale.push_back({t, std::numeric_limits<double>::quiet_NaN(), std::nullopt});
    } else {
      r.largest_certified_scale.push_back(largest_certified_scale(config, t, options.scale_max, options.bisection_steps));
    }
    progress.done();
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

nlohmann::json to_json(const RobustnessReport& r) {
  nlohmann::json tables = nlohmann::json::array(), scales = nlohmann::json::array();
  for (const RobustnessCurve& c : r.tables) {
    nlohmann::json points = nlohmann::json::array();
    for (const RobustnessPoint& p : c.points)
      points.push_back({{"scale", p.scale},
                        {"summary", summary_json(p.mean_steps_to_fall, p.fall_within_1000_steps, p.fall_per_step_steady)}});
    tables.push_back({{"table", c.table}, {"points", points}});
  }
  for (const CertifiedScale& s : r.largest_certified_scale) scales.push_back({{"target", s.target}, {"scale", s.scale}});
  return {{"tables", tables}, {"largest_certified_scale", scales}, {"seconds", r.seconds}};
}

}  // namespace ipwalk
